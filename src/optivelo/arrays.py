"""Array types shared by the package."""

import numpy as np
from numpy.typing import NDArray

__all__ = ["FloatArray"]

FloatArray = NDArray[np.float64]
"""An array of float64 values (quantities in SI units, as their names say)."""
