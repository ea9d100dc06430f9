"""The project's exceptions: maths returns a status, misuse raises one of these."""


class RnpidError(Exception):
    """Base class of every error raised on purpose by rnpid-verify."""


class ConfigError(RnpidError, ValueError):
    """A configuration is malformed; the message names the key path and what was expected."""

    def __init__(self, message: str, path: str = ""):
        self.path = path
        super().__init__(f"{path}: {message}" if path else message)


class ExpressionError(ConfigError):
    """A user-supplied formula is outside the accepted grammar or its limits."""


class ModelError(RnpidError):
    """A model cannot be built from a configuration that passed validation."""


class SchedulerUnreachable(RnpidError):
    """A Dask scheduler address is malformed, or the scheduler there did not answer in time;
    the message is one line naming the address."""


class CertificateError(RnpidError, ValueError):
    """A certificate's JSON does not match the certificate's records; the message names the
    field path (``conditions.2.status: ...``) and what was expected."""

    def __init__(self, message: str, path: str = ""):
        self.path = path
        super().__init__(f"{path}: {message}" if path else message)
