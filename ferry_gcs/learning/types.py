"""Array aliases shared by the learning package."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["FloatArray"]

FloatArray = npt.NDArray[np.float64]
"""A float64 numpy array; shapes are given in each docstring."""
