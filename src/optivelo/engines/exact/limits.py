r"""Speed limits in the exact engine: coast (and brake) into a limit zone, ride at the limit, power out.

A speed limit ``v <= v_max(x)`` (paper, Discussion, eq. 29) binds where the cruise
speed ``V(x)`` of the multiplier at hand exceeds it: a *limit zone*
``[z_0, w_0]`` with ``V > v_max`` inside and ``V = v_max`` at both ends. As in
energy-efficient train control (Howlett and Pudney 1995; Albrecht et al. 2016),
the optimal ride around a zone

1. leaves the cruise arc at ``a`` coasting, the brakes coming on at full force
   ``B_max`` (``Rider.max_brake_force_n``) wherever the adjoint ``p > 0``
   (:mod:`optivelo.engines.exact.brakes`), and reaches the limit at the *entry* ``z``;
2. rides at the limit from ``z`` to the *exit* ``w`` (the "limit" phase): the
   thrust ``T = R(x, v_max) + m v_max v_max'`` of eq. (8) holds it, by the power
   ``eta = v_max T / N(v_max)`` where ``T >= 0`` and by the brake force
   ``B = -T`` where ``T < 0``;
3. returns to the cruise arc at full power from ``w`` until the speed meets
   ``V`` at ``b``.

Optimality
----------
Without brakes Miele's comparison (paper, Appendix) proves it. For the
multiplier ``lambda`` every admissible path from A to B costs
``J* = E + lambda t = \int phi* dx + psi* dv`` and, by Green's theorem, the path
below another costs ``\iint omega* dx dv`` more, ``omega* = lambda / v^2 - dR/dv``
(A14-A16), positive below ``V`` and negative above. Take the highest admissible
path ``Q`` below ``min(V, v_max)``: the cruise, then coasting (the steepest fall
without brakes) into the limit, the limit, full power (the steepest rise) back to
``V``. Any admissible path ``P`` lies below ``Q`` on the coasting arc (a path above
the coasting curve through ``(z, v_max(z))`` stays above it and breaks the limit
at ``z``), on the limit and on the full-power arc (no path rises faster); so
``P`` is above ``Q`` only where ``Q = V``, where ``omega* < 0``, and below ``Q``
only below ``V``, where ``omega* > 0``: either way ``J*(P) >= J*(Q)``. With the
time (or energy) constraint met by the choice of ``lambda``, ``Q`` is optimal.

With brakes the brake work enters ``J*`` and the comparison no longer settles
the approach; Pontryagin's principle does. Off the limit the Hamiltonian of
:mod:`optivelo.engines.exact.steep` with the brake term ``-p B / (m v)`` gives coasting where
``sigma > 0`` and ``p < 0`` and full braking where ``p > 0``; ``p`` is continuous
from ``a``, where ``p = -m v`` (the cruise arc). At a junction with the state
constraint the adjoint may jump, so nothing fixes ``p`` at ``z``: the one
condition is that the approach *reaches* the limit there, ``v(z) = v_max(z)``,
which fixes ``a`` (root-finding on ``a``). On the full-power arc ``p`` is
likewise free after the jump at ``w``. Braking on the limit right from ``z``
(the zone begins on a descent, as on Fig. 3 past 10 km) costs the rider nothing
that a slower ride below the limit would save: the rider does no work there
either way, and the limit is the fastest such ride. Brakes that would follow
power on the limit are another matter (see Scope).

Ramps
-----
A limit given as steps on a grid is a short PCHIP ramp between two samples,
steeper in its middle than any approach can follow. The limit is *holdable*
where ``-B_max <= T <= N(v_max) / v_max``: where neither more brake force than
``B_max`` (0 without brakes) nor more than full power is needed. The entry ``z`` is the
first point from which the limit is holdable through the zone (the approach
touches the ramp there; before it the ramp falls faster than the approach); the
exit ``w`` is the first point where holding needs full power, from which full
power stays below the rising ramp. Where the approach arrives coasting at a
ramp a rider with brakes could hold with part of ``B_max``, the ride joins the
ramp there and brakes partly over the sub-metre rest of the ramp.

Scope
-----
Limit zones on the cruise span (a coasting descent whose free coast would exceed a
limit is ridden under it by :mod:`optivelo.engines.exact.descents`), away from the
start and finish arcs and from steep sections (steep sections wholly inside a zone do not matter: the cruise
is not ridden there); the limit holdable through each zone but for its ramps;
and no brakes after power on the limit. Where a descent inside a zone needs
the brakes after the limit was held with power, the optimal ride leaves the
limit coasting before the descent and lets gravity bring it back (the
collocation engine finds ``limit, coast, limit`` and less energy); the junction
conditions of that excursion are not constructed. Zones that leave the scope
raise :class:`~optivelo.errors.NotAdmissibleError` (or, where it depends on the
multiplier, :class:`~optivelo.engines.exact.steep.MissedError`), so that method "auto"
hands them to collocation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.engines.exact.brakes import BrakeArc, BrakedFinish, StalledError, brake_arc, coast_and_brake
from optivelo.engines.exact.roots import brentq
from optivelo.engines.exact.steep import MissedError
from optivelo.errors import NotAdmissibleError
from optivelo.model.fields import Field
from optivelo.model.problem import Problem
from optivelo.ride.simulate import ABSOLUTE_TOLERANCE, RELATIVE_TOLERANCE, state_rate
from optivelo.units import format_speed

if TYPE_CHECKING:  # scipy.integrate takes a while to load: solve_ivp is imported where it integrates
    from scipy.integrate import OdeSolution

__all__ = ["LimitRide", "LimitZones", "Zone", "hold_controls", "hold_controls_at", "ride_on_limit", "speed_limit"]


_SUBDIVISIONS = 16
"""Points per grid interval at which a zone's holdability is sampled [-]."""
_FORCE_SLACK_N = 1e-6
"""A limit that needs this much more than the rider has still counts as holdable [N]."""
_SPEED_SLACK_MPS = 1e-7
"""An approach or a full-power arc this far above the limit counts as on it [m/s]."""
_FIRST_STEP_M = 4.0
"""First step back from the zone in the search for the point that leaves the cruise [m]; the steps double."""
_GUESS_STEP_M = 0.5
"""First step either side of the last multiplier's point [m]; the steps double."""
_SWITCH_STEP_M = 1e-4
"""First step either side of the last switch in the search that lands the approach on the limit [m]; it doubles."""
_WHERE = "before the speed limit"
"""How errors of the approach arcs name them."""


def speed_limit(problem: Problem) -> Field:
    """The course's speed limit ``v_max(x)`` [m/s] (a problem with one)."""
    limit = problem.course.speed_limit_mps
    assert limit is not None
    return limit


def ride_on_limit(problem: Problem, start_m: float, end_m: float) -> tuple[OdeSolution, FloatArray]:
    """``(t, E, W_D, W_F)`` along the limit from ``start_m`` to ``end_m`` [m] by DOP853 (eqs. 10, 11), and its steps.

    Raises
    ------
    RuntimeError
        Where the integration fails.
    """
    from scipy.integrate import solve_ivp  # here: scipy.integrate takes a while to load

    limit = speed_limit(problem)

    def rates(x: float, y: FloatArray) -> list[float]:
        v = limit.at(x)
        drag, rolling, weight = problem.point_forces(x, v)
        thrust = drag + rolling + weight + problem.rider.mass_kg * v * limit.derivative_at(x)
        return [1.0 / v, max(thrust, 0.0), drag, rolling]

    result = solve_ivp(
        rates, (start_m, end_m), np.zeros(4), method="DOP853", dense_output=True, rtol=RELATIVE_TOLERANCE,
        atol=ABSOLUTE_TOLERANCE[1:],
    )  # fmt: skip
    if result.status < 0:
        raise RuntimeError(f"integration along the speed limit failed: {result.message}")
    return result.sol, np.asarray(result.sol.ts, dtype=float)


def hold_controls(problem: Problem, distance_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Thrust [N], power setting [-] and brake force [N] that hold ``v = v_max(x)`` (eq. 8).

    ``T = R(x, v_max) + m v_max v_max'``; ``eta = v_max max(T, 0) / N(v_max)``
    (above 1 where the limit cannot be held) and ``B = max(-T, 0)``.
    """
    x = np.asarray(distance_m, dtype=float)
    limit = speed_limit(problem)
    v = limit(x)
    thrust = problem.resistance_n(problem.inputs(x), v) + problem.rider.mass_kg * v * limit.derivative(x)
    setting = v * np.maximum(thrust, 0.0) / problem.rider.max_power(v)
    return thrust, setting, np.maximum(-thrust, 0.0)


def hold_controls_at(problem: Problem, distance_m: float) -> tuple[float, float]:
    """Power setting [-] and brake force [N] that hold the limit at one distance [m] (see :func:`hold_controls`)."""
    limit = speed_limit(problem)
    v = limit.at(distance_m)
    thrust = sum(problem.point_forces(distance_m, v)) + problem.rider.mass_kg * v * limit.derivative_at(distance_m)
    return v * max(thrust, 0.0) / problem.rider.max_power_at(v), max(-thrust, 0.0)


class LimitEngine(Protocol):
    """What :class:`LimitZones` needs of the exact engine."""

    problem: Problem
    grid: FloatArray

    def cruise_at(self, distance_m: float, multiplier: float) -> float:
        """``V(x)`` [m/s] for a multiplier [W]."""
        ...


@dataclass(frozen=True)
class Zone:
    """Where the cruise speed exceeds the limit, and where the ride is on it.

    Attributes
    ----------
    cross_in_m, cross_out_m : float
        ``z_0`` and ``w_0``: where ``V`` rises above and falls back below ``v_max`` [m].
    entry_m, exit_m : float
        ``z`` and ``w``: the stretch the ride holds the limit [m].
    """

    cross_in_m: float
    cross_out_m: float
    entry_m: float
    exit_m: float


@dataclass(frozen=True)
class LimitRide:
    """The ride around one limit zone: approach, limit phase, full-power return.

    Attributes
    ----------
    zone : Zone
        The zone and its entry and exit.
    approach : BrakedFinish or None
        Coasting (and braking) arcs from the cruise to ``z``; ``None`` where the
        ride joins the limit from the cruise directly.
    on_limit : OdeSolution
        ``(t, E, W_D, W_F)`` along the limit from ``z``.
    limit_steps_m : ndarray
        The integrator's steps along the limit [m].
    recovery : OdeSolution or None
        ``(v, t, E, W_D, W_F)`` at full power from ``w``; ``None`` where the ride
        rejoins the cruise at ``w`` directly.
    recovery_steps_m : ndarray
        Its steps [m].
    end_m : float
        Where the ride is back on the cruise arc [m].
    recovery_setting : float
        The power setting from ``w``: 1 (full power back up to the cruise) or 0
        (coasting back down to it, after a descent into the limit:
        :mod:`~optivelo.engines.exact.descents`).
    """

    zone: Zone
    approach: BrakedFinish | None
    on_limit: OdeSolution
    limit_steps_m: FloatArray
    recovery: OdeSolution | None
    recovery_steps_m: FloatArray
    end_m: float
    recovery_setting: float = 1.0

    @property
    def start_m(self) -> float:
        """Where the ride leaves the cruise arc [m]."""
        return self.approach.exit_m if self.approach is not None else self.zone.entry_m

    def limit_state(self, problem: Problem, distance_m: FloatArray) -> FloatArray:
        """``(v, t, E, W_D, W_F)`` on the limit, counted from ``z``."""
        return np.vstack([speed_limit(problem)(distance_m), np.asarray(self.on_limit(distance_m), dtype=float)])

    def recovery_state(self, distance_m: FloatArray) -> FloatArray:
        """``(v, t, E, W_D, W_F)`` on the full-power arc, counted from ``w``."""
        assert self.recovery is not None
        return np.asarray(self.recovery(distance_m), dtype=float)


class LimitZones:
    """The rides around the limit zones of candidate paths, one engine's worth.

    Parameters
    ----------
    engine : LimitEngine
        The exact engine (problem, grid and cruise speed).

    Attributes
    ----------
    guesses : dict
        Where the approach left the cruise for the last multiplier, by the
        zone's rounded ``z_0`` [m]: the search for the next starts there.
    """

    def __init__(self, engine: LimitEngine) -> None:
        self.engine = engine
        self.problem = engine.problem
        self.guesses: dict[int, float] = {}
        self._held: dict[tuple[float, float], tuple[OdeSolution, FloatArray]] = {}

    def spans(self, cruise: FloatArray, multiplier: float) -> list[tuple[float, float]]:
        """``(z_0, w_0)`` of every run of grid nodes where the cruise speed exceeds the limit [m]."""
        limit = self.problem.course.speed_limit_mps
        if limit is None:
            return []
        grid = self.engine.grid
        over = cruise > limit(grid)
        spans = []
        i = 0
        while i < over.size:
            if not over[i]:
                i += 1
                continue
            j = i
            while j + 1 < over.size and over[j + 1]:
                j += 1
            if i == 0 or j == over.size - 1:
                raise MissedError("fast", "the cruise speed exceeds the speed limit at the start or the finish")
            spans.append(
                (self._crossing(grid[i - 1], grid[i], multiplier), self._crossing(grid[j], grid[j + 1], multiplier))
            )
            i = j + 1
        return spans

    def _crossing(self, a: float, b: float, multiplier: float) -> float:
        """Where ``V = v_max`` between two grid nodes [m]."""
        limit = speed_limit(self.problem)

        def gap(x: float) -> float:
            return self.engine.cruise_at(x, multiplier) - limit.at(x)

        return float(brentq(gap, float(a), float(b), xtol=1e-10, rtol=4 * np.finfo(float).eps))

    # -- the zone's geometry (the same for every multiplier but for z_0 and w_0) ------------------------------
    def zone(self, cross_in_m: float, cross_out_m: float) -> Zone:
        """The entry ``z`` and exit ``w`` of the limit phase in ``[z_0, w_0]``.

        Raises
        ------
        NotAdmissibleError
            Where the limit cannot be held inside the zone (more brake force than
            the rider has, or more than full power) other than on its ramps.
        """
        grid = self.engine.grid
        inner = grid[(grid > cross_in_m) & (grid < cross_out_m)]
        knots = np.concatenate(([cross_in_m], inner, [cross_out_m]))
        fractions = np.arange(_SUBDIVISIONS) / _SUBDIVISIONS
        x = np.append((knots[:-1, None] + np.diff(knots)[:, None] * fractions).ravel(), cross_out_m)
        low, high = self._margins(x)
        entry = cross_in_m if low[0] >= 0.0 else self._last_root(x, low, self._low_margin, rising=True)
        exit_ = cross_out_m if high[-1] >= 0.0 else self._last_root(x, high, self._high_margin, rising=False)
        held = (x >= entry) & (x <= exit_)
        if entry >= exit_:
            raise NotAdmissibleError(
                f"the speed limit zone at {cross_in_m:.0f}-{cross_out_m:.0f} m is shorter than its ramps: the exact "
                "construction does not cover it",
                cross_in_m,
            )
        # a ramp may be steeper than the rider can follow, a descent not
        slope = speed_limit(self.problem).derivative(x)
        low = np.where(held | ((x < entry) & (slope >= 0.0)), low, np.inf)
        high = np.where(held | ((x > exit_) & (slope <= 0.0)), high, np.inf)
        self._check_held(x, low, high)
        self._check_no_brakes_after_power(x[held], low[held] - self.problem.rider.max_brake_force_n)
        return Zone(cross_in_m, cross_out_m, entry, exit_)

    def _low_margin(self, x: ArrayLike) -> FloatArray:
        """``T + B_max`` [N]: how much more the limit could fall before it cannot be held."""
        return hold_controls(self.problem, x)[0] + self.problem.rider.max_brake_force_n

    def _high_margin(self, x: ArrayLike) -> FloatArray:
        """``N(v_max) / v_max - T`` [N]: thrust to spare at full power on the limit."""
        v = speed_limit(self.problem)(x)
        return self.problem.rider.max_power(v) / v - hold_controls(self.problem, x)[0]

    def _margins(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        return self._low_margin(x), self._high_margin(x)

    def _last_root(
        self, x: FloatArray, margin: FloatArray, function: Callable[[ArrayLike], FloatArray], rising: bool
    ) -> float:
        """The end (``rising``) of the ramp's first run of negative margin, or the start of the last run [m]."""
        negative = margin < 0.0
        if np.all(negative):
            raise NotAdmissibleError(
                f"the speed limit cannot be held anywhere in the zone at {x[0]:.0f}-{x[-1]:.0f} m: the exact "
                "construction does not cover it",
                float(x[0]),
            )
        if rising:
            k = int(np.argmin(negative))  # first holdable sample after the entry ramp
            a, b = x[k - 1], x[k]
        else:
            k = negative.size - 1 - int(np.argmin(negative[::-1]))  # last holdable sample before the exit ramp
            a, b = x[k], x[k + 1]

        def scalar(s: float) -> float:
            return float(function(np.array([s]))[0])

        return float(brentq(scalar, float(a), float(b), xtol=1e-10, rtol=4 * np.finfo(float).eps))

    def _check_held(self, x: FloatArray, low: FloatArray, high: FloatArray) -> None:
        """Raise where the limit phase would need more brake force than the rider has, or more than full power."""
        if low.min() < -_FORCE_SLACK_N:
            i = int(np.argmin(low))
            brake = self.problem.rider.max_brake_force_n
            have = f"the rider's {brake:.1f} N" if brake > 0.0 else "none (rider.brake_deceleration_mps2 not given)"
            speed = format_speed(float(speed_limit(self.problem).at(x[i])))
            raise NotAdmissibleError(
                f"holding the speed limit course.speed_limit_mps = {speed} at {x[i]:.0f} m needs a brake force of "
                f"{brake - low[i]:.1f} N, more than the rider has ({have}): the exact construction does not cover "
                "such a zone",
                float(x[i]),
            )
        if high.min() < -_FORCE_SLACK_N:
            i = int(np.argmin(high))
            raise NotAdmissibleError(
                f"holding the speed limit at {x[i]:.0f} m needs more than full power (eta > 1): the limit is not "
                "active throughout the zone, which the exact construction does not cover",
                float(x[i]),
            )

    def _check_no_brakes_after_power(self, x: FloatArray, thrust: FloatArray) -> None:
        """Raise where holding the limit needs the brakes after holding it with power.

        There the optimal ride leaves the limit coasting before the descent and
        lets gravity bring it back to the limit (as around a steep descent,
        :mod:`optivelo.engines.exact.steep`); the junction conditions of that excursion on the
        limit are not part of the construction.
        """
        powered = np.flatnonzero(thrust > _FORCE_SLACK_N)
        if powered.size and np.any(thrust[powered[0] :] < -_FORCE_SLACK_N):
            i = powered[0] + int(np.argmax(thrust[powered[0] :] < -_FORCE_SLACK_N))
            raise NotAdmissibleError(
                f"holding the speed limit at {x[i]:.0f} m needs the brakes after holding it with power: the optimal "
                "ride coasts below the limit before the descent, which the exact construction does not cover",
                float(x[i]),
            )

    # -- the ride around a zone ------------------------------------------------------------------------------
    def ride(self, multiplier: float, zone: Zone, earliest_m: float, latest_m: float) -> LimitRide:
        """Approach, limit phase and full-power return around ``zone``, leaving the cruise after ``earliest_m``.

        Raises
        ------
        MissedError
            If the approach would leave the cruise before ``earliest_m``, or the
            full-power arc does not meet the cruise before ``latest_m`` [m].
        """
        approach = None
        if zone.entry_m > zone.cross_in_m:
            approach = self.approach(multiplier, zone, earliest_m)
        on_limit, limit_steps = self._on_limit(zone)
        recovery, steps, end = None, np.empty(0), zone.exit_m
        if zone.exit_m < zone.cross_out_m:
            recovery, steps, end = self._recovery(multiplier, zone, latest_m)
        return LimitRide(zone, approach, on_limit, limit_steps, recovery, steps, end)

    def approach(self, multiplier: float, zone: Zone, earliest_m: float) -> BrakedFinish:
        """The approach from the cruise that reaches the limit exactly at ``z``: ``a`` by Brent's method.

        ``v(z) - v_max(z)`` is positive for ``a = z_0`` (the ramp falls faster than
        any approach) and falls as ``a`` moves back; the search steps back from
        ``z_0`` (or out from the last multiplier's ``a``) in doubling steps.
        """
        z0 = zone.cross_in_m
        key = round(z0)

        def residual(a: float) -> float:
            return self._residual(multiplier, zone, a)

        values = {z0: 1.0}
        for a in self._candidates(z0, earliest_m, self.guesses.get(key)):
            values[a] = residual(a)
            ordered = sorted(values)
            k = ordered.index(a)
            for left, right in ((k - 1, k), (k, k + 1)):
                if left < 0 or right >= len(ordered):
                    continue
                lo, hi = ordered[left], ordered[right]
                if np.sign(values[lo]) != np.sign(values[hi]):
                    root = float(brentq(residual, lo, hi, xtol=1e-7, rtol=4 * np.finfo(float).eps))
                    self.guesses[key] = root
                    return self._landed(multiplier, zone, self._shoot(multiplier, zone, root))
        raise MissedError(
            "fast",
            f"coasting{' and braking' if self.problem.rider.has_brakes else ''} from the cruise after "
            f"{earliest_m:.0f} m does not slow the rider to the speed limit at {zone.entry_m:.0f} m",
        )

    def _landed(self, multiplier: float, zone: Zone, approach: BrakedFinish) -> BrakedFinish:
        """The approach with its last switch moved so that it meets the limit at ``z`` to rounding.

        ``v(z)`` moves with the point where ``p`` crosses 0 (the brakes come on or
        off), which the integration of the adjoint places only to about 1e-4 m; the
        switch is moved by as much so that ``v(z) = v_max(z)``.
        """
        if not approach.arcs:  # the root is the entry itself: the cruise above the limit before it
            raise MissedError("fast", f"the approach to the speed limit at {zone.entry_m:.0f} m has no length")
        if len(approach.arcs) == 1:
            return approach
        *lead, last = approach.arcs
        previous = lead[-1]
        target = speed_limit(self.problem).at(zone.entry_m)

        def final(switch_m: float) -> tuple[BrakeArc, FloatArray]:
            start = np.asarray(previous.solution(switch_m), dtype=float)
            arc, y, _ = brake_arc(
                self.problem, multiplier, switch_m, zone.entry_m, start, last.brake_force_n, False, _WHERE
            )
            return arc, y

        def residual(switch_m: float) -> float:
            return float(final(switch_m)[1][0]) - target

        lo = hi = last.start_m
        step = _SWITCH_STEP_M
        while np.sign(residual(lo)) == np.sign(residual(hi)):
            if step > last.end_m - last.start_m:
                raise MissedError("fast", f"the approach to the speed limit at {zone.entry_m:.0f} m misses it")
            lo, hi = max(last.start_m - step, previous.start_m), min(last.start_m + step, zone.entry_m)
            step *= 2.0
        switch = float(brentq(residual, lo, hi, xtol=1e-12, rtol=4 * np.finfo(float).eps))
        arc, y = final(switch)
        moved = BrakeArc(previous.start_m, switch, previous.brake_force_n, previous.solution, previous.steps_m)
        return BrakedFinish((*lead[:-1], moved, arc), float(y[0]) - target)

    def _candidates(self, z0: float, earliest_m: float, guess: float | None) -> list[float]:
        """Points ``a`` [m] to try: out from ``guess`` before ``z_0``, else back from ``z_0``; last ``earliest_m``."""
        points: list[float] = []
        if guess is not None and earliest_m <= guess < z0:
            points.append(guess)
            step = _GUESS_STEP_M
            while guess - step > earliest_m or guess + step < z0:
                points.extend(p for p in (guess - step, guess + step) if earliest_m <= p < z0)
                step *= 2.0
        else:
            step = _FIRST_STEP_M
            while z0 - step > earliest_m:
                points.append(z0 - step)
                step *= 2.0
        return [*points, earliest_m]

    def _residual(self, multiplier: float, zone: Zone, exit_m: float) -> float:
        """``v(z) - v_max(z)`` [m/s] of the approach from ``exit_m`` [m]; a stall scores lower the earlier it is."""
        try:
            return self._shoot(multiplier, zone, exit_m).residual_mps
        except StalledError as stalled:
            return -speed_limit(self.problem).at(zone.entry_m) - (zone.entry_m - stalled.distance_m) / 1.0

    def _shoot(self, multiplier: float, zone: Zone, exit_m: float) -> BrakedFinish:
        """Coast from the cruise arc at ``exit_m`` [m], braking where ``p > 0`` (with brakes), to ``z``."""
        target = speed_limit(self.problem).at(zone.entry_m)
        cruise = self.engine.cruise_at
        return coast_and_brake(
            self.problem, multiplier, lambda x: cruise(x, multiplier), exit_m, zone.entry_m, target, _WHERE
        )

    def _on_limit(self, zone: Zone) -> tuple[OdeSolution, FloatArray]:
        """``(t, E, W_D, W_F)`` along the limit from ``z`` to ``w`` (eqs. 10, 11), by quadrature of the held state.

        The held state depends on ``z`` and ``w`` alone, not on the multiplier: each
        stretch is integrated once per problem (a step limit's is the same for every multiplier).
        """
        key = (zone.entry_m, zone.exit_m)
        if key not in self._held:
            self._held[key] = ride_on_limit(self.problem, zone.entry_m, zone.exit_m)
        return self._held[key]

    def _recovery(self, multiplier: float, zone: Zone, latest_m: float) -> tuple[OdeSolution, FloatArray, float]:
        """Full power from ``w`` until the speed meets the cruise ``V`` [m] (before ``latest_m``)."""
        from scipy.integrate import solve_ivp  # here: scipy.integrate takes a while to load

        problem = self.problem
        limit = speed_limit(problem)

        def rate(x: float, s: FloatArray) -> list[float]:
            return state_rate(problem, x, s, problem.rider.max_power_at(float(s[0])))

        def meets(x: float, s: FloatArray) -> float:
            return float(s[0]) - self.engine.cruise_at(x, multiplier)

        def above(x: float, s: FloatArray) -> float:
            return float(s[0]) - limit.at(x) - _SPEED_SLACK_MPS

        meets.terminal = True  # type: ignore[attr-defined]
        meets.direction = 1.0  # type: ignore[attr-defined]
        above.terminal = True  # type: ignore[attr-defined]
        above.direction = 1.0  # type: ignore[attr-defined]
        start = np.array([limit.at(zone.exit_m), 0.0, 0.0, 0.0, 0.0])
        result = solve_ivp(
            rate,
            (zone.exit_m, latest_m),
            start,
            method="DOP853",
            dense_output=True,
            events=[meets, above],
            rtol=RELATIVE_TOLERANCE,
            atol=ABSOLUTE_TOLERANCE,
        )
        if result.status < 0:  # the rider runs out of speed or the step collapses: no ride of this form
            raise MissedError("slow", f"full power after the speed limit at {zone.exit_m:.0f} m: {result.message}")
        hits_meet, hits_above = result.t_events
        if hits_above.size and (not hits_meet.size or hits_above[0] < hits_meet[0]):
            raise NotAdmissibleError(
                f"full power after the speed limit at {zone.exit_m:.0f} m runs into the limit again at "
                f"{float(hits_above[0]):.0f} m: the exact construction does not cover such a zone",
                float(hits_above[0]),
            )
        if not hits_meet.size:
            raise MissedError(
                "fast", f"full power after the speed limit at {zone.exit_m:.0f} m never regains the cruise"
            )
        return result.sol, np.asarray(result.sol.ts, dtype=float), float(hits_meet[0])
