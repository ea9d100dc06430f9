"""rnpid-verify: verify, simulate and report on robust nonlinear PID (RN-PID) anti-windup
controllers for robot manipulators with an uncertain Jacobian.

The Python API (:mod:`rnpid_verify.api`) is available from here: ``load_config``,
``Config``, ``certify``, ``run``, ``with_simulations``, ``with_design``, ``with_maps``,
``with_audit``, ``report``, ``Certificate``, ``RunResult``, ``ConfigError`` and
``CertificateError``. They load on
first use, so that importing the package (and ``rnpid-verify --help``) needs no NumPy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__version__ = "0.1.0"

# name -> the module that defines it; imported when the name is first looked up
_LAZY = {"load_config": "config", "Config": "config", "Certificate": "certificate",
         "RunResult": "api",
         "run": "api", "certify": "api", "with_simulations": "api", "with_design": "api",
         "with_maps": "api", "with_audit": "api", "report": "api", "ConfigError": "errors",
         "CertificateError": "errors"}

__all__ = ["__version__", "load_config", "Config", "Certificate", "RunResult", "run", "certify",
           "with_simulations", "with_design", "with_maps", "with_audit", "report",
           "ConfigError", "CertificateError"]

if TYPE_CHECKING:
    from .api import (
        RunResult,
        certify,
        report,
        run,
        with_audit,
        with_design,
        with_maps,
        with_simulations,
    )
    from .certificate import Certificate
    from .config import Config, load_config
    from .errors import CertificateError, ConfigError


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
