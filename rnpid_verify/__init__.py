"""rnpid-verify: verify, simulate and report on robust nonlinear PID (RN-PID) anti-windup
controllers for robot manipulators with an uncertain Jacobian."""

__version__ = "0.1.0"
