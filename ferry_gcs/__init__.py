"""ferry_gcs: a MAVLink ground station that learns data-ferry tours between flights.

With gymnasium already imported, importing ferry_gcs registers the lab's Gymnasium env
``ferry/DataFerry-v0`` (``ferry_gcs.experiments.gym_env``), so
``gymnasium.make("ferry_gcs:ferry/DataFerry-v0")`` works from a bare interpreter.
"""

import importlib
import sys

__version__ = "0.1.0"
__all__ = ["GYM_ENV_ID", "__version__", "register_gym_env"]

GYM_ENV_ID = "ferry/DataFerry-v0"


def register_gym_env() -> None:
    """Register ``ferry/DataFerry-v0`` with gymnasium (once; the env module loads on make)."""
    # import_module returns the loaded module when gymnasium is imported already.
    gymnasium = importlib.import_module("gymnasium")
    if GYM_ENV_ID not in gymnasium.registry:
        gymnasium.register(id=GYM_ENV_ID, entry_point="ferry_gcs.experiments.gym_env:DataFerryEnv")


if "gymnasium" in sys.modules:  # never import gymnasium here: ≈ 1 s at every CLI start
    register_gym_env()
