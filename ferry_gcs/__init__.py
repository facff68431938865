"""ferry_gcs: a MAVLink ground station that learns data-ferry tours between flights."""

__version__ = "0.1.0"
__all__ = ["__version__"]
