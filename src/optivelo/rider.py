"""The rider: mass and maximal power ``N(v)`` (paper, assumption 3)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InputError

__all__ = ["Rider"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Rider:
    """Rider and bicycle as one particle.

    Parameters
    ----------
    mass_kg : float
        Mass of rider plus bicycle ``m`` [kg].
    max_power_w : float or callable
        Maximal power output ``N(v)`` [W]: a constant, or a function of the
        speed [m/s] on arrays (measured on an ergometer, as in the paper).

    Examples
    --------
    >>> rider = Rider.from_weight(750.0, 906.0)
    >>> round(rider.mass_kg, 2)
    76.45
    """

    mass_kg: float
    max_power_w: float | Callable[[FloatArray], ArrayLike]

    def __post_init__(self) -> None:
        if not np.isfinite(self.mass_kg) or self.mass_kg <= 0.0:
            raise InputError("rider.mass_kg", f"must be a positive mass in kg, got {self.mass_kg!r}")
        if not callable(self.max_power_w) and not (np.isfinite(self.max_power_w) and self.max_power_w > 0.0):
            raise InputError("rider.max_power_w", f"must be a positive power in W, got {self.max_power_w!r}")

    @classmethod
    def from_weight(cls, weight_n: float, max_power_w: float, gravity_mps2: float = 9.81) -> Rider:
        """A rider given the weight ``m g`` [N] (the paper gives ``mg = 750 N``)."""
        if not np.isfinite(weight_n) or weight_n <= 0.0:
            raise InputError("rider.weight_n", f"must be a positive weight in N, got {weight_n!r}")
        return cls(mass_kg=weight_n / gravity_mps2, max_power_w=max_power_w)

    def max_power_at(self, speed_mps: float) -> float:
        """Maximal power ``N(v)`` at one speed [W], without array overhead."""
        if callable(self.max_power_w):
            return float(np.asarray(self.max_power_w(np.array(speed_mps)), dtype=float))
        return float(self.max_power_w)

    def max_power(self, speed_mps: ArrayLike) -> FloatArray:
        """Maximal power ``N(v)`` at the given speeds [W]."""
        v = np.asarray(speed_mps, dtype=float)
        if callable(self.max_power_w):
            return np.broadcast_to(np.asarray(self.max_power_w(v), dtype=float), v.shape).copy()
        return np.full(v.shape, float(self.max_power_w))
