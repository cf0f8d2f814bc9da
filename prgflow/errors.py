"""One exception base class for the package, with a subclass per layer.

Every message says what was wrong and what to do about it; the CLI prints the
message (no traceback) and exits with status 2.
"""


class PRGFlowError(Exception):
    """Base class of every error this package raises on purpose."""


class InputError(PRGFlowError):
    """Bad user input: wrong shape, dtype, value range, NaN, too small."""


class DataError(PRGFlowError):
    """An image source or log that cannot be read (missing, empty, corrupt)."""


class ConfigError(PRGFlowError):
    """A configuration file or option that does not make sense."""


class CheckpointError(PRGFlowError):
    """A checkpoint or weight file that is missing, corrupt or mismatched."""


class RegistryError(PRGFlowError):
    """An unknown name was asked of a registry."""


class DeployError(PRGFlowError):
    """Export, quantisation or a runtime that failed (missing converter, parity lost)."""
