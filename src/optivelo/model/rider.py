"""The rider: mass, maximal power ``N(v)`` (paper, assumption 3) and, optionally, critical power and W'.

The critical-power rider can hold power up to the critical power ``CP``
indefinitely; above it they draw on a finite store of work ``W'``, which
recovers below ``CP`` (Skiba et al. 2015, see :meth:`Rider.w_prime_balance`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.bounds import MASS_KG, POWER_W, SPEED_MPS, WEIGHT_N, WORK_J
from optivelo.errors import InputError
from optivelo.model.pchip import PiecewiseCubic, pchip_coefficients

__all__ = ["PowerTable", "Rider"]


@dataclass(frozen=True, eq=False)
class PowerTable:
    """Maximal power ``N(v)`` measured at a few speeds (e.g. on an ergometer, as in the paper).

    Interpolated monotonically (PCHIP) between the speeds, so it never
    overshoots the measurements, and held at the end values beyond them.

    Parameters
    ----------
    speed_mps : ndarray
        Speeds [m/s], at least two, strictly increasing, at least 0.
    power_w : ndarray
        ``N`` at those speeds [W], positive.

    Examples
    --------
    >>> table = PowerTable.from_samples([5.0, 10.0, 15.0], [700.0, 900.0, 800.0])
    >>> table(np.array([0.0, 10.0, 20.0])).tolist()
    [700.0, 900.0, 800.0]
    """

    speed_mps: FloatArray
    power_w: FloatArray

    @classmethod
    def from_samples(cls, speed_mps: ArrayLike, power_w: ArrayLike, key: str = "rider.max_power_w") -> PowerTable:
        """Check and build a table; :class:`~optivelo.errors.InputError` names ``key`` for bad samples."""
        try:
            v = np.asarray(speed_mps, dtype=float)
            p = np.asarray(power_w, dtype=float)
        except (TypeError, ValueError):
            raise InputError(key, f"needs numbers, got speeds {speed_mps!r} and powers {power_w!r}") from None
        if v.ndim != 1 or v.shape != p.shape or v.size < 2:
            raise InputError(key, f"needs as many powers as speeds, at least two; got {v.size} speeds, {p.size} powers")
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(p))) or v[0] < 0.0 or np.any(np.diff(v) <= 0.0):
            raise InputError(key, f"needs finite speeds from 0 m/s up, strictly increasing; got {v.tolist()}")
        if v[-1] > SPEED_MPS.high or np.any(p <= 0.0) or np.any(p > POWER_W.high):
            raise InputError(
                key,
                f"needs positive powers, at most {POWER_W.high:g} W, at speeds up to {SPEED_MPS.high:g} m/s; "
                f"got speeds {v.tolist()} and powers {p.tolist()}",
            )
        return cls(v, p)

    @cached_property
    def cubic(self) -> PiecewiseCubic:
        """The PCHIP through the table (:func:`~optivelo.model.pchip.pchip_coefficients`), ``v`` [m/s] to ``N`` [W]."""
        return PiecewiseCubic(self.speed_mps, pchip_coefficients(self.speed_mps, self.power_w))

    def __call__(self, speed_mps: FloatArray) -> FloatArray:
        """``N(v)`` [W] at the speeds [m/s]."""
        v = np.clip(np.asarray(speed_mps, dtype=float), self.speed_mps[0], self.speed_mps[-1])
        return self.cubic.value(v)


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
    critical_power_w : float, optional
        Critical power ``CP`` [W], below a constant ``max_power_w``; given together
        with ``w_prime_j``.
    w_prime_j : float, optional
        The work ``W'_0`` the rider can do above ``CP`` when fresh [J].
    brake_deceleration_mps2 : float, optional
        The hardest braking the rider uses [m/s^2], the brake force being at
        most ``m`` times it; ``None`` (the paper's model) for a ride without
        brakes. About 3 m/s^2 is firm braking on a dry road.
    lateral_acceleration_mps2 : float, optional
        The highest lateral acceleration ``v^2 / r`` the rider corners at [m/s^2];
        with it, a course with positions gets speed limits in its corners
        (:func:`optivelo.io.corners.with_corner_limits`). About 4 m/s^2 on a dry road.
    w_prime_start_j : float, optional
        The balance of W' at A [J], from 0 to ``w_prime_j``; ``W'_0`` (fresh) by
        default. What a standing start's launch leaves for the rest of the ride
        (:func:`~optivelo.engines.launch.solve_from_standing`): the rider still
        recovers towards ``W'_0``, at Skiba's rate for ``W'_0``, which a rider
        with a smaller ``w_prime_j`` would not.

    Examples
    --------
    >>> rider = Rider.from_weight(750.0, 906.0)
    >>> round(rider.mass_kg, 2)
    76.45
    """

    mass_kg: float
    max_power_w: float | Callable[[FloatArray], ArrayLike]
    critical_power_w: float | None = None
    w_prime_j: float | None = None
    brake_deceleration_mps2: float | None = None
    lateral_acceleration_mps2: float | None = None
    w_prime_start_j: float | None = None

    def __post_init__(self) -> None:
        MASS_KG.check("rider.mass_kg", self.mass_kg)
        if not callable(self.max_power_w):
            POWER_W.check("rider.max_power_w", self.max_power_w)
        self._check_critical_power()
        braking = self.brake_deceleration_mps2
        if braking is not None and (isinstance(braking, bool) or not np.isfinite(braking) or not 0.0 < braking <= 10.0):
            raise InputError(
                "rider.brake_deceleration_mps2",
                f"must be a deceleration above 0 and at most 10 m/s^2 (firm braking is about 3), got {braking!r}",
            )

        grip = self.lateral_acceleration_mps2
        if grip is not None and (isinstance(grip, bool) or not np.isfinite(grip) or not 0.0 < grip <= 15.0):
            raise InputError(
                "rider.lateral_acceleration_mps2",
                f"must be an acceleration above 0 and at most 15 m/s^2 (a road rider corners at about 4), got {grip!r}",
            )

    @property
    def has_brakes(self) -> bool:
        """Whether the rider may brake (``brake_deceleration_mps2`` given)."""
        return self.brake_deceleration_mps2 is not None

    @property
    def max_brake_force_n(self) -> float:
        """The greatest brake force ``m a_brake`` [N]; 0 without brakes."""
        return self.mass_kg * (self.brake_deceleration_mps2 or 0.0)

    def _check_critical_power(self) -> None:
        """Check that ``CP`` and ``W'`` come together, are positive, and that ``CP`` is below ``N``."""
        cp, w0 = self.critical_power_w, self.w_prime_j
        if cp is None and w0 is None:
            return
        if cp is None or w0 is None:
            missing, given = ("critical_power_w", "w_prime_j") if cp is None else ("w_prime_j", "critical_power_w")
            value = getattr(self, given)
            raise InputError(f"rider.{missing}", f"is required with rider.{given} = {value!r} (a critical-power rider)")
        for name, value, bound in (("critical_power_w", cp, POWER_W), ("w_prime_j", w0, WORK_J)):
            if isinstance(value, bool):
                raise InputError(f"rider.{name}", f"must be a number, got {value!r}")
            bound.check(f"rider.{name}", value)
        if not callable(self.max_power_w) and cp >= self.max_power_w:
            raise InputError(
                "rider.critical_power_w", f"must be below rider.max_power_w = {self.max_power_w:g} W, got {cp!r}"
            )
        start = self.w_prime_start_j
        if start is not None and (isinstance(start, bool) or not np.isfinite(start) or not 0.0 <= start <= w0):
            raise InputError("rider.w_prime_start_j", f"must be a balance from 0 to rider.w_prime_j = {w0:g} J, "
                             f"got {start!r}")  # fmt: skip

    @property
    def has_w_prime(self) -> bool:
        """Whether the rider has a critical power and a W' budget."""
        return self.critical_power_w is not None and self.w_prime_j is not None

    @property
    def w_prime_at_start_j(self) -> float:
        """The balance of W' at A [J]: ``w_prime_start_j``, or ``W'_0`` (fresh)."""
        if self.w_prime_j is None:
            raise InputError("rider.w_prime_j", "is required for a W' balance, with rider.critical_power_w")
        return self.w_prime_j if self.w_prime_start_j is None else self.w_prime_start_j

    @classmethod
    def from_weight(cls, weight_n: float, max_power_w: float, gravity_mps2: float = 9.81) -> Rider:
        """A rider given the weight ``m g`` [N] (the paper gives ``mg = 750 N``)."""
        WEIGHT_N.check("rider.weight_n", weight_n)
        return cls(mass_kg=weight_n / gravity_mps2, max_power_w=max_power_w)

    def max_power_at(self, speed_mps: float) -> float:
        """Maximal power ``N(v)`` at one speed [W], without array overhead."""
        if callable(self.max_power_w):
            return float(np.asarray(self.max_power_w(np.array(speed_mps)), dtype=float))
        return float(self.max_power_w)

    def max_power_slope_at(self, speed_mps: float, step_mps: float = 1e-4) -> float:
        """``dN/dv`` at one speed [W s/m]: zero for a constant, a central difference otherwise."""
        if not callable(self.max_power_w):
            return 0.0
        return (self.max_power_at(speed_mps + step_mps) - self.max_power_at(speed_mps - step_mps)) / (2.0 * step_mps)

    def max_power(self, speed_mps: ArrayLike) -> FloatArray:
        """Maximal power ``N(v)`` at the given speeds [W]."""
        v = np.asarray(speed_mps, dtype=float)
        if callable(self.max_power_w):
            return np.broadcast_to(np.asarray(self.max_power_w(v), dtype=float), v.shape).copy()
        return np.full(v.shape, float(self.max_power_w))

    def w_prime_balance(self, time_s: ArrayLike, power_w: ArrayLike, start_j: float | None = None) -> FloatArray:
        r"""The balance of W' along a ride [J] (Skiba et al. 2015, differential form).

        .. math::

           \frac{dW'_{bal}}{dt} = \begin{cases} -(P - CP) & P \ge CP \\
               (W'_0 - W'_{bal}) (CP - P) / W'_0 & P < CP \end{cases},
           \qquad W'_{bal}(t_0) = W'_0 \text{ (or as given)}

        integrated exactly for a power linear in time between the samples: the
        part above ``CP`` by the trapezoidal rule, the part below by the
        exponential solution :math:`W'_0 - W'_{bal} \propto \exp(-\int (CP - P) dt / W'_0)`.

        Parameters
        ----------
        time_s : array_like
            Times of the samples [s], increasing.
        power_w : array_like
            Power at those times [W].
        start_j : float, optional
            ``W'_bal`` at the first sample [J]; the balance at A by default
            (:attr:`w_prime_at_start_j`: ``W'_0``, fresh, unless ``w_prime_start_j`` is given).

        Returns
        -------
        ndarray
            ``W'_bal`` at the samples [J].

        Raises
        ------
        InputError
            If the rider has no critical power and W'.

        Examples
        --------
        >>> rider = Rider(75.0, 900.0, critical_power_w=300.0, w_prime_j=20_000.0)
        >>> rider.w_prime_balance([0.0, 100.0, 200.0], [400.0, 400.0, 300.0]).round(1).tolist()
        [20000.0, 10000.0, 5000.0]
        """
        if self.critical_power_w is None or self.w_prime_j is None:
            raise InputError("rider.critical_power_w", "is required for a W' balance, with rider.w_prime_j")
        w0 = self.w_prime_j
        t = np.asarray(time_s, dtype=float)
        above = (np.asarray(power_w, dtype=float) - self.critical_power_w).tolist()
        balance = [self.w_prime_at_start_j if start_j is None else start_j]
        parts: tuple[float, ...]
        for u0, u1, dt in zip(above[:-1], above[1:], np.diff(t).tolist(), strict=True):
            if u0 * u1 < 0.0:  # P crosses CP at the fraction u0 / (u0 - u1) of the step
                share = u0 / (u0 - u1)
                parts = (0.5 * u0 * share * dt, 0.5 * u1 * (1.0 - share) * dt)
            else:
                parts = (0.5 * (u0 + u1) * dt,)
            value = balance[-1]
            for excess in parts:  # the integral of P - CP over a part where it keeps its sign [J]
                value = value - excess if excess >= 0.0 else w0 - (w0 - value) * math.exp(excess / w0)
            balance.append(value)
        return np.array(balance)
