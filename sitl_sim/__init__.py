"""sitl_sim: the paper's aircraft, radio and sensor field (``core``) and its MAVLink face
(``vehicle``)."""

__version__ = "0.1.0"
__all__ = ["SimError", "SimInputError", "__version__"]


class SimError(Exception):
    """Root of every error sitl_sim raises on purpose (bad world file, bad CLI input)."""


class SimInputError(SimError):
    """Bad input (file, field, flag): exit 2 with one line ``FILE: path.to.field: problem``."""
