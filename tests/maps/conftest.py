"""The map tests use the session fixtures ``certified_config`` and ``certified_context`` of
tests/conftest.py (the certified two-link example and its workspace constants)."""
