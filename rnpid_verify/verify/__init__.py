"""Workspace suprema and the checks of Theorem 1: a sound-or-silent verification engine."""
