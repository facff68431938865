"""Generated MAVLink 2 module for ferry.xml (see ferry_dialect/generate.py)."""
