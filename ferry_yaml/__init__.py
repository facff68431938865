"""Checked YAML for ferry's two file kinds (missions, read by ferry_gcs; worlds, read by sitl_sim).

A neutral package: both sides import it, neither owns it, so the two loaders share one set of
checks and report problems the same way (``FILE: dotted.path: problem``). Nothing here knows what
a mission or a world is.
"""

from ferry_yaml.fields import (
    FieldError,
    check_keys,
    describe,
    read_yaml_mapping,
    to_bool,
    to_int,
    to_number,
    to_string,
    to_vector,
    yaml_text,
)

__all__ = [
    "FieldError",
    "check_keys",
    "describe",
    "read_yaml_mapping",
    "to_bool",
    "to_int",
    "to_number",
    "to_string",
    "to_vector",
    "yaml_text",
]
