"""The multiplier of Miele's method: the root of ``t_B(lambda) = t_B`` (eq. 27) or ``E_B(lambda) = E_B``.

From a first guess (the cruise condition at the speed the target suggests) the
multiplier is found by secant steps on ``log value`` against ``log lambda`` (three or
four candidates on smooth courses). Where a candidate is out of range or the steps
do not settle, the multiplier is bracketed on its logarithm, expanding from the guess,
classifying each candidate as too slow, too fast or out of range (its cruise arc not
admissible), then found by Brent's method to full precision. Targets beyond bounds that hold for
every admissible ride are refused at once, with the limit in the message.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property

import numpy as np

from optivelo.engines.exact.family import MieleFamily
from optivelo.engines.exact.paths import CandidatePath, OutOfRangeError
from optivelo.engines.exact.roots import brentq
from optivelo.errors import InfeasibleError, NotAdmissibleError
from optivelo.model.problem import CourseInputs
from optivelo.ride.arcs import SPEED_CAP_MPS
from optivelo.ride.domain import admissible_domain, check_slowest_time
from optivelo.units import format_duration, format_energy, format_speed

__all__ = ["MultiplierSearch"]

_MULTIPLIER_RESOLUTION = 1e-7
"""Bisection on the logarithm of the multiplier stops at this width when no root is bracketed [-]."""


_SECANT_STEPS = 12
"""Most secant steps on the multiplier before the bracketing search takes over [-]."""
_SECANT_RESIDUAL = 1e-11
"""The secant steps stop where ``log(value / target)`` is this small [-] (the plans are checked to 1e-6)."""
_SLOPE_STEP = 1e-6
"""A secant step in ``log lambda`` longer than this gives the slope the next search (same memory) starts from [-]."""
_SECANT_STEP = 1e-12
"""... or where their step in ``log lambda`` is this small (Brent's tolerance) [-]."""


class MultiplierSearch:
    """The search for the multiplier of one problem over the paths of Miele's family."""

    def __init__(self, family: MieleFamily) -> None:
        self.family = family
        self.problem = family.problem
        self.grid = family.grid
        self.inputs = family.inputs

    # -- the multiplier ------------------------------------------------------------------
    def multiplier_bounds(self) -> tuple[float, float]:
        """Multipliers [W] whose cruise speeds span the floor to the speed cap everywhere."""
        problem = self.problem
        inputs, shape = self._speed_inputs
        floor = np.full(shape, problem.boundary.floor_mps)
        cap = np.full(shape, SPEED_CAP_MPS)
        low = floor**2 * problem.resistance_speed_derivative(inputs, floor)
        high = cap**2 * problem.resistance_speed_derivative(inputs, cap)
        return max(float(low.min()) * 0.5, 1e-6), float(high.max()) * 2.0

    def solve(self) -> CandidatePath:
        """The path whose time (Problem 1) or energy (Problem 2) meets the target."""
        objective = self.problem.objective
        target = objective.target
        by_time = objective.kind == "min-energy"

        def value(path: CandidatePath) -> float:
            return path.time_s if by_time else path.energy_j

        def needs_more(path: CandidatePath) -> bool:
            """Whether the root lies at a larger multiplier (faster cruise)."""
            return value(path) > target if by_time else value(path) < target

        self.check_bounds()
        lowest, highest = np.log(self.multiplier_bounds())
        quick = self._secant(value, target, by_time, lowest, highest)
        if quick is not None:
            return quick
        outcome: dict[str, CandidatePath | OutOfRangeError | None] = dict.fromkeys(("low", "high", "slow", "fast"))

        def above(log_multiplier: float) -> bool:
            """Classify a multiplier: True if the root lies above it; records what was found."""
            try:
                path = self.family.path(float(np.exp(log_multiplier)))
            except OutOfRangeError as out:
                if out.side == "fast" and outcome["fast"] is None and by_time:
                    self.check_fastest()
                outcome[out.side] = out
                return out.side == "slow"
            outcome["low" if needs_more(path) else "high"] = path
            return needs_more(path)

        lo, hi = self._bracket(above, lowest, highest)
        while hi - lo > _MULTIPLIER_RESOLUTION:
            low, high = outcome["low"], outcome["high"]
            if (
                isinstance(low, CandidatePath)
                and isinstance(high, CandidatePath)
                and low.multiplier_w <= high.multiplier_w
            ):
                return self._root(low, high, value, target)
            middle = 0.5 * (lo + hi)
            if above(middle):
                lo = middle
            else:
                hi = middle
        raise self._no_root(outcome, by_time)

    def _secant(
        self, value: Callable[[CandidatePath], float], target: float, by_time: bool, lowest: float, highest: float
    ) -> CandidatePath | None:
        """The root by secant steps on ``log value`` against ``log lambda`` from the first guess, or ``None``.

        The first step takes the slope of a cruise against drag alone, ``t ~ lambda^(-1/3)``
        (``lambda = 2 d V^3``) or ``E ~ lambda^(2/3)``, on the share of the time (or of the
        energy, by its work against drag) that the first path spends on its cruise
        (:func:`_cruise_share`); then the secant's. ``None`` (the
        bracket and Brent's method take over) as soon as a candidate is out of range, leaves
        the bounds, or the slope has the wrong sign or the steps do not settle.
        """
        x = float(np.clip(np.log(self.multiplier_guess()), lowest, highest))
        slope = -1.0 / 3.0 if by_time else 2.0 / 3.0
        try:
            path = self.family.path(float(np.exp(x)))
        except OutOfRangeError:
            return None
        residual = float(np.log(value(path) / target))
        memory = self.family.memory
        slope = memory.slope if memory.slope is not None else slope * _cruise_share(path, by_time)
        for _ in range(_SECANT_STEPS):
            if abs(residual) <= _SECANT_RESIDUAL:
                return path
            step = -residual / slope
            if not lowest <= x + step <= highest:
                return None
            try:
                following = self.family.path(float(np.exp(x + step)))
            except OutOfRangeError:
                return None
            new_residual = float(np.log(value(following) / target))
            if abs(step) <= _SECANT_STEP or abs(new_residual) <= _SECANT_RESIDUAL:
                return following
            if new_residual == residual:
                return None
            slope = (new_residual - residual) / step
            if (slope < 0.0) != by_time:
                return None
            if abs(step) > _SLOPE_STEP:  # a slope from a step this long is no noise: the next search's first
                memory.slope = slope
            x, residual, path = x + step, new_residual, following
        return None

    def check_bounds(self) -> None:
        """Raise at once for targets beyond bounds that hold for every admissible ride.

        No ride faster than the floor everywhere takes longer than ``L / v_min``; and
        since the drag grows with the speed, no ride without brakes spends less than
        the work against drag and rolling resistance at the floor speed plus the
        climb and the kinetic energy gained (eq. 12).
        """
        problem = self.problem
        objective = problem.objective
        floor = problem.boundary.floor_mps
        if objective.kind == "min-energy":
            check_slowest_time(problem)
            return
        from scipy.integrate import simpson  # here: scipy.integrate takes a while to load
        speed = np.full(self.grid.shape, floor)
        drag, rolling, _ = problem.forces(self.inputs, speed)
        m = problem.rider.mass_kg
        least = float(
            simpson(drag + rolling, x=self.grid)
            + m * problem.gravity_mps2 * (self.inputs.elevation_m[-1] - self.inputs.elevation_m[0])
            + 0.5 * m * (problem.boundary.end_speed_mps**2 - problem.boundary.start_speed_mps**2)
        )
        if objective.target < least:
            raise InfeasibleError(
                f"objective.energy_j = {objective.target:g} J ({format_energy(objective.target)}) is less than the "
                f"least energy needed to finish: at least {least:.1f} J ({format_energy(least)}), the work against "
                f"drag and rolling resistance at the floor speed plus the climb and the kinetic energy gained",
                limit=least,
            )

    def check_fastest(self) -> None:
        """Raise at once if the target time is shorter than the fastest possible ride (the upper border)."""
        objective = self.problem.objective
        fastest = admissible_domain(self.problem).fastest_time_s()
        if objective.target < fastest:
            raise InfeasibleError(
                f"objective.time_s = {objective.target:g} s ({format_duration(objective.target)}) is shorter than "
                f"the fastest possible ride of this course, {fastest:.3f} s ({format_duration(fastest)})",
                limit=fastest,
            )

    def _bracket(self, above: Callable[[float], bool], lowest: float, highest: float) -> tuple[float, float]:
        """Log-multipliers ``lo < hi`` with the root between, expanding from a first guess."""
        guess = float(np.clip(np.log(self.multiplier_guess()), lowest, highest))
        step = np.log(1.25)
        if above(guess):
            lo, hi = guess, min(guess + step, highest)
            while hi < highest and above(hi):
                lo, step = hi, 2.0 * step
                hi = min(hi + step, highest)
        else:
            lo, hi = max(guess - step, lowest), guess
            while lo > lowest and not above(lo):
                hi, step = lo, 2.0 * step
                lo = max(lo - step, lowest)
        return lo, hi

    def multiplier_guess(self) -> float:
        """A first multiplier [W]: the last one found (the family's memory), else the cruise the target suggests."""
        if self.family.memory.multiplier_w is not None:
            return self.family.memory.multiplier_w
        problem = self.problem
        objective = problem.objective
        length = problem.course.length_m
        if objective.kind == "min-energy":
            speed = length / objective.target
        else:
            climb = (
                problem.rider.mass_kg
                * problem.gravity_mps2
                * (self.inputs.elevation_m[-1] - self.inputs.elevation_m[0])
            )
            drag_per_metre = max(objective.target - climb, 1.0) / length - float(self.inputs.rolling_force_n.mean())
            d = float(self.inputs.drag_coefficient_kg_per_m.mean())
            speed = float(np.sqrt(max(drag_per_metre, 1e-3) / d)) + float(self.inputs.wind_tail_mps.mean())
        speed = max(speed, 1.01 * problem.boundary.floor_mps)
        inputs, shape = self._speed_inputs
        v = np.full(shape, speed)
        guesses = v**2 * problem.resistance_speed_derivative(inputs, v)
        return float(guesses.flat[0] if guesses.size == 1 else np.median(guesses))  # a uniform problem: one point

    @cached_property
    def _speed_inputs(self) -> tuple[CourseInputs, tuple[int, ...]]:
        """The inputs ``dR/dv`` depends on, and their shape: the grid's, or its first point's on a uniform problem."""
        if not self.problem.is_uniform:  # d, F_1 and the wind vary: dR/dv at every node
            return self.inputs, self.grid.shape
        return self.family.first_inputs, (1,)

    def _root(
        self, low: CandidatePath, high: CandidatePath, value: Callable[[CandidatePath], float], target: float
    ) -> CandidatePath:
        paths: dict[float, CandidatePath] = {low.multiplier_w: low, high.multiplier_w: high}

        def residual(log_multiplier: float) -> float:
            multiplier = float(np.exp(log_multiplier))
            if multiplier not in paths:
                paths[multiplier] = self.family.path(multiplier)
            return value(paths[multiplier]) - target

        root = brentq(residual, np.log(low.multiplier_w), np.log(high.multiplier_w), xtol=1e-12, rtol=1e-12)
        multiplier = float(np.exp(root))
        return paths.get(multiplier) or self.family.path(multiplier)

    def _no_root(self, outcome: dict[str, CandidatePath | OutOfRangeError | None], by_time: bool) -> Exception:
        low, high = outcome["low"], outcome["high"]
        slow, fast = outcome["slow"], outcome["fast"]
        assert low is None or isinstance(low, CandidatePath)
        assert high is None or isinstance(high, CandidatePath)
        assert slow is None or isinstance(slow, OutOfRangeError)
        assert fast is None or isinstance(fast, OutOfRangeError)
        objective = self.problem.objective
        name = "objective.time_s" if by_time else "objective.energy_j"
        shown = format_duration(objective.target) if by_time else format_energy(objective.target)
        if low is None and high is None:
            admissible_domain(self.problem).fastest_time_s()  # raises if v_B cannot be reached at all
            reasons = "; ".join(o.reason for o in (slow, fast) if o is not None)
            failure = fast or slow
            return NotAdmissibleError(
                f"no cruise speed is admissible on this course: {reasons}",
                failure.distance_m if failure is not None else None,
            )
        if high is None:  # the root lies beyond the fastest admissible cruise
            assert low is not None
            if by_time:
                return NotAdmissibleError(
                    f"{name} = {objective.target:g} s ({shown}) needs a ride the exact construction does not "
                    f"cover: {fast.reason if fast else 'no reason recorded'}. The fastest ride this engine plans "
                    f"takes {low.time_s:.3f} s ({format_duration(low.time_s)})",
                    fast.distance_m if fast else None,
                )
            return InfeasibleError(
                f"{name} = {objective.target:g} J ({shown}) is more than the fastest admissible ride can spend: "
                f"{low.energy_j:.1f} J ({format_energy(low.energy_j)}) at a cruise of "
                f"{format_speed(low.top_cruise_speed_mps)}; {fast.reason if fast else ''}",
                limit=low.energy_j,
            )
        # the root lies below the slowest admissible cruise
        reason = slow.reason if slow else "no reason recorded"
        if by_time:
            return InfeasibleError(
                f"{name} = {objective.target:g} s ({shown}) is longer than the slowest admissible ride takes, "
                f"{high.time_s:.3f} s ({format_duration(high.time_s)}): {reason}",
                limit=high.time_s,
            )
        return InfeasibleError(
            f"{name} = {objective.target:g} J ({shown}) is less than the least energy needed to finish, "
            f"{high.energy_j:.1f} J ({format_energy(high.energy_j)}) (slower: {reason})",
            limit=high.energy_j,
        )



_LEAST_SHARE = 0.5
"""The cruise's share of the first secant slope is taken as at least this [-]."""


def _cruise_share(path: CandidatePath, by_time: bool) -> float:
    """The share of the path's time (``by_time``) or energy that its cruise pieces' drag accounts for [-].

    The switching points move with the multiplier, but the time and energy do not
    change to first order with them (the arcs meet the cruise at its speed), so
    ``d log t / d log lambda`` is the cruise's ``-1/3`` on its share of the time, and
    ``d log E / d log lambda`` the ``2/3`` of the work against drag on the cruise (a
    cruise against drag alone: ``D = d V^2``, ``V ~ lambda^(1/3)``) on the energy.
    Clipped to ``[_LEAST_SHARE, 1]``: a first step, the secant corrects it.
    """
    row = 1 if by_time else 3
    cruise = sum(float(end.end[row]) for end in path.ends if end.kind == "cruise")
    whole = path.time_s if by_time else path.energy_j
    return float(np.clip(cruise / whole, _LEAST_SHARE, 1.0)) if whole > 0.0 else 1.0
