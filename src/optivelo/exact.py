"""The exact engine: Miele's method as in the paper (Maroński 1994, Appendix).

The optimal ride is a boundary arc out of A (full power when ``v_A`` is below
the cruise speed, coasting when above), the singular cruise arc
``v^2 dR/dv = lambda`` (eqs. 19, 26), and a boundary arc into B. For each
``lambda`` the switching points are where the boundary arcs meet the cruise arc;
``lambda`` itself follows from the isoperimetric constraint, ``t_B(lambda) = t_B``
for Problem 1 (eq. 27) or ``E_B(lambda) = E_B`` for Problem 2, solved by a
bracketed root-finder to full precision.

Where the cruise arc leaves the admissible controls (it would need
``eta > 1`` on a climb or ``eta < 0`` on a descent), the paper's construction
does not apply and the engine says so rather than return a plan.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import cumulative_simpson, simpson
from scipy.optimize import brentq

from .arcs import SPEED_CAP_MPS, BoundaryArc
from .cruise import cruise_speed, cruise_speed_slope
from .domain import admissible_domain
from .errors import InfeasibleError, NotAdmissibleError
from .plan import Phase, Plan
from .problem import Problem
from .simulate import PowerProgram, ProgramSegment
from .units import format_duration, format_energy, format_speed
from .verify import verify_plan

__all__ = ["solve_exact"]

FloatArray = NDArray[np.float64]
Side = Literal["fast", "slow"]

_SETTING_SLACK = 1e-9
"""Power settings within this of [0, 1] count as admissible and are clipped [-]."""
_NODE_GAP_M = 1e-6
"""Grid nodes closer than this to a switching point are dropped [m]."""


class _OutOfRangeError(Exception):
    """The cruise arc for this multiplier is not admissible, on the fast or the slow side."""

    def __init__(self, side: Side, reason: str, distance_m: float | None = None) -> None:
        self.side = side
        self.reason = reason
        self.distance_m = distance_m
        super().__init__(reason)


@dataclass(frozen=True)
class _Path:
    """The candidate ride for one multiplier."""

    multiplier_w: float
    start_arc: BoundaryArc | None
    end_arc: BoundaryArc | None
    cruise_distance_m: FloatArray
    cruise_speed_mps: FloatArray
    cruise_setting: FloatArray
    time_s: float
    energy_j: float

    @property
    def entry_m(self) -> float:
        return float(self.cruise_distance_m[0])

    @property
    def exit_m(self) -> float:
        return float(self.cruise_distance_m[-1])


class _Miele:
    """Miele's construction for one problem: boundary arcs computed once, paths per multiplier."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.grid = problem.course.distance_m
        self.inputs = problem.inputs(self.grid)
        self._arcs: dict[tuple[bool, float], BoundaryArc] = {}
        self._grid_speeds: dict[tuple[bool, float], tuple[float, FloatArray]] = {}
        self._cruise_points: dict[tuple[float, float], float] = {}
        self.evaluations = 0

    # -- boundary arcs ------------------------------------------------------------------
    def arc(self, forward: bool, setting: float) -> BoundaryArc:
        """The boundary arc from A (forward) or B at ``eta = setting``, integrated lazily."""
        key = (forward, setting)
        if key not in self._arcs:
            self._arcs[key] = BoundaryArc(self.problem, forward, setting)
        return self._arcs[key]

    def arc_on_grid(self, arc: BoundaryArc) -> FloatArray:
        """The arc's speed at the grid nodes it has reached [m/s]; NaN at the others."""
        key = (arc.forward, arc.power_setting)
        cached = self._grid_speeds.get(key)
        if cached is None or cached[0] != arc.stop_m:
            covered = arc.covers(self.grid)
            speed = np.full(self.grid.shape, np.nan)
            speed[covered] = arc.state(self.grid[covered])[0]
            cached = (arc.stop_m, speed)
            self._grid_speeds[key] = cached
        return cached[1]

    # -- the cruise arc -----------------------------------------------------------------
    def cruise_on_grid(self, multiplier: float) -> FloatArray:
        """The cruise speed at the grid nodes [m/s] (one root if d and the wind are uniform)."""
        if self.problem.is_uniform:
            return np.full(self.grid.shape, self.cruise_at(float(self.grid[0]), multiplier))
        return cruise_speed(self.problem, self.inputs, multiplier)

    def cruise_at(self, distance_m: float, multiplier: float) -> float:
        """The cruise speed at one distance [m/s]."""
        key = (self.grid[0] if self.problem.is_uniform else distance_m, multiplier)
        if key not in self._cruise_points:
            inputs = self.problem.inputs(np.array([key[0]]))
            self._cruise_points[key] = float(cruise_speed(self.problem, inputs, multiplier)[0])
        return self._cruise_points[key]

    def setting_on_cruise(self, x: FloatArray, v: FloatArray, multiplier: float) -> tuple[FloatArray, FloatArray]:
        """Power [W] and power setting [-] that hold the cruise arc (eq. 8 solved for eta)."""
        problem = self.problem
        inputs = problem.inputs(x)
        slope = cruise_speed_slope(problem, x, v, multiplier)
        power = v * (problem.resistance_n(inputs, v) + problem.rider.mass_kg * v * slope)
        return power, power / problem.rider.max_power(v)

    # -- switching points -----------------------------------------------------------------
    def switch(self, forward: bool, cruise: FloatArray, multiplier: float) -> tuple[BoundaryArc | None, float]:
        """The boundary arc from A (or into B) and where it meets the cruise arc [m]."""
        boundary = self.problem.boundary
        index = 0 if forward else -1
        speed = boundary.start_speed_mps if forward else boundary.end_speed_mps
        end = float(self.grid[index])
        if abs(speed - cruise[index]) <= 1e-12 * speed:
            return None, end
        setting = 1.0 if speed < cruise[index] else 0.0
        if not forward:
            setting = 1.0 - setting
        arc = self.arc(forward, setting)
        while True:
            gap = self.arc_on_grid(arc) - cruise
            changed = ~np.isnan(gap) & (np.sign(gap) != np.sign(gap[index]))
            if not forward:
                changed = changed[::-1]
            if np.any(changed):
                break
            if not arc.extend():
                side: Side = "fast" if (setting == 1.0) == forward else "slow"
                where = "from the start" if forward else "into the finish"
                kind = "full power" if setting == 1.0 else "coasting"
                cruise_text = format_speed(float(cruise[index]))
                raise _OutOfRangeError(side, f"{kind} {where} never meets the cruise speed {cruise_text}")
        i = int(np.argmax(changed))
        i = i if forward else self.grid.size - 1 - i
        a, b = (self.grid[i - 1], self.grid[i]) if forward else (self.grid[i], self.grid[i + 1])

        def difference(s: float) -> float:
            return float(arc.speed(s)[0]) - self.cruise_at(s, multiplier)

        return arc, float(brentq(difference, float(a), float(b), xtol=1e-10, rtol=4 * np.finfo(float).eps))

    # -- one candidate path -----------------------------------------------------------------
    def path(self, multiplier: float) -> _Path:
        """The ride of Miele's family for this multiplier, or :class:`_OutOfRangeError`."""
        self.evaluations += 1
        problem = self.problem
        cruise = self.cruise_on_grid(multiplier)
        floor = problem.boundary.floor_mps
        if np.any(cruise < floor):
            i = int(np.argmax(cruise < floor))
            floor_text = format_speed(floor)
            raise _OutOfRangeError("slow", f"the cruise speed falls below the floor {floor_text}", float(self.grid[i]))
        start_arc, entry = self.switch(True, cruise, multiplier)
        end_arc, exit_ = self.switch(False, cruise, multiplier)
        if entry >= exit_:
            side: Side = "fast" if start_arc is not None and start_arc.power_setting == 1.0 else "slow"
            raise _OutOfRangeError(side, "the arcs out of the start and into the finish meet before any cruise")
        inner = (self.grid > entry + _NODE_GAP_M) & (self.grid < exit_ - _NODE_GAP_M)
        x = np.concatenate(([entry], self.grid[inner], [exit_]))
        v = np.concatenate(([self.cruise_at(entry, multiplier)], cruise[inner], [self.cruise_at(exit_, multiplier)]))
        _, setting = self.setting_on_cruise(x, v, multiplier)
        self._check_setting(x, setting)
        time_s, energy_j = self._totals(start_arc, end_arc, x, v)
        return _Path(multiplier, start_arc, end_arc, x, v, np.clip(setting, 0.0, 1.0), time_s, energy_j)

    def _check_setting(self, x: FloatArray, setting: FloatArray) -> None:
        grade = self.problem.course.grade(x)
        if setting.max() > 1.0 + _SETTING_SLACK:
            i = int(np.argmax(setting))
            raise _OutOfRangeError(
                "fast",
                f"holding the cruise speed at {x[i]:.0f} m (grade {100 * grade[i]:.1f} %) needs "
                f"eta = {setting[i]:.3f} > 1, more than the rider's maximal power",
                float(x[i]),
            )
        if setting.min() < -_SETTING_SLACK:
            i = int(np.argmin(setting))
            raise _OutOfRangeError(
                "slow",
                f"holding the cruise speed at {x[i]:.0f} m (grade {100 * grade[i]:.1f} %) needs "
                f"eta = {setting[i]:.3f} < 0, i.e. braking",
                float(x[i]),
            )

    def _totals(
        self, start_arc: BoundaryArc | None, end_arc: BoundaryArc | None, x: FloatArray, v: FloatArray
    ) -> tuple[float, float]:
        problem = self.problem
        inputs = problem.inputs(x)
        drag, rolling, _ = problem.forces(inputs, v)
        m = problem.rider.mass_kg
        time_s = float(simpson(1.0 / v, x=x))
        energy_j = float(
            simpson(drag + rolling, x=x)
            + m * problem.gravity_mps2 * (inputs.elevation_m[-1] - inputs.elevation_m[0])
            + 0.5 * m * (v[-1] ** 2 - v[0] ** 2)
        )
        if start_arc is not None:
            state = start_arc.state(x[0])[:, 0]
            time_s += state[1]
            energy_j += state[2]
        if end_arc is not None:
            state = end_arc.state(x[-1])[:, 0]
            time_s -= state[1]
            energy_j -= state[2]
        return time_s, energy_j

    # -- the multiplier ------------------------------------------------------------------
    def multiplier_bounds(self) -> tuple[float, float]:
        """Multipliers [W] whose cruise speeds span the floor to the speed cap everywhere."""
        problem = self.problem
        floor = np.full(self.grid.shape, problem.boundary.floor_mps)
        cap = np.full(self.grid.shape, SPEED_CAP_MPS)
        low = floor**2 * problem.resistance_speed_derivative(self.inputs, floor)
        high = cap**2 * problem.resistance_speed_derivative(self.inputs, cap)
        return max(float(low.min()) * 0.5, 1e-6), float(high.max()) * 2.0

    def solve(self) -> _Path:
        """The path whose time (Problem 1) or energy (Problem 2) meets the target."""
        objective = self.problem.objective
        target = objective.target
        by_time = objective.kind == "min-energy"

        def value(path: _Path) -> float:
            return path.time_s if by_time else path.energy_j

        def needs_more(path: _Path) -> bool:
            """Whether the root lies at a larger multiplier (faster cruise)."""
            return value(path) > target if by_time else value(path) < target

        lowest, highest = np.log(self.multiplier_bounds())
        outcome: dict[str, _Path | _OutOfRangeError | None] = {"low": None, "high": None, "slow": None, "fast": None}

        def above(log_multiplier: float) -> bool:
            """Classify a multiplier: True if the root lies above it; records what was found."""
            try:
                path = self.path(float(np.exp(log_multiplier)))
            except _OutOfRangeError as out:
                outcome[out.side] = out
                return out.side == "slow"
            outcome["low" if needs_more(path) else "high"] = path
            return needs_more(path)

        lo, hi = self._bracket(above, lowest, highest)
        while hi - lo > 1e-13 * max(1.0, abs(hi)):
            low, high = outcome["low"], outcome["high"]
            if isinstance(low, _Path) and isinstance(high, _Path) and low.multiplier_w <= high.multiplier_w:
                return self._root(low, high, value, target)
            middle = 0.5 * (lo + hi)
            if above(middle):
                lo = middle
            else:
                hi = middle
        raise self._no_root(outcome, by_time)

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
        """A first multiplier [W]: the cruise condition at the speed the target suggests."""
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
        v = np.full(self.grid.shape, speed)
        return float(np.median(v**2 * problem.resistance_speed_derivative(self.inputs, v)))

    def _root(self, low: _Path, high: _Path, value: Callable[[_Path], float], target: float) -> _Path:
        paths: dict[float, _Path] = {low.multiplier_w: low, high.multiplier_w: high}

        def residual(log_multiplier: float) -> float:
            multiplier = float(np.exp(log_multiplier))
            if multiplier not in paths:
                paths[multiplier] = self.path(multiplier)
            return value(paths[multiplier]) - target

        root = brentq(
            residual, np.log(low.multiplier_w), np.log(high.multiplier_w), xtol=1e-15, rtol=4 * np.finfo(float).eps
        )
        multiplier = float(np.exp(root))
        return paths.get(multiplier) or self.path(multiplier)

    def _no_root(self, outcome: dict[str, _Path | _OutOfRangeError | None], by_time: bool) -> Exception:
        low, high = outcome["low"], outcome["high"]
        slow, fast = outcome["slow"], outcome["fast"]
        assert low is None or isinstance(low, _Path)
        assert high is None or isinstance(high, _Path)
        assert slow is None or isinstance(slow, _OutOfRangeError)
        assert fast is None or isinstance(fast, _OutOfRangeError)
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
                fastest = admissible_domain(self.problem).fastest_time_s()
                if objective.target < fastest:
                    return InfeasibleError(
                        f"{name} = {objective.target:g} s ({shown}) is shorter than the fastest possible ride "
                        f"of this course, {fastest:.3f} s ({format_duration(fastest)})",
                        limit=fastest,
                    )
                return NotAdmissibleError(
                    f"{name} = {objective.target:g} s ({shown}) needs a cruise the paper's construction cannot hold: "
                    f"{fast.reason if fast else 'no reason recorded'}. The fastest ride this engine plans takes "
                    f"{low.time_s:.3f} s ({format_duration(low.time_s)}); steep sections need the exact treatment "
                    "of full power and coasting around them",
                    fast.distance_m if fast else None,
                )
            return InfeasibleError(
                f"{name} = {objective.target:g} J ({shown}) is more than the fastest admissible ride can spend: "
                f"{low.energy_j:.1f} J ({format_energy(low.energy_j)}) at a cruise of "
                f"{format_speed(float(low.cruise_speed_mps.max()))}; {fast.reason if fast else ''}",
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


def solve_exact(problem: Problem) -> Plan:
    """Solve Problem 1 or 2 by Miele's method and return the verified plan.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance, wind, boundary speeds and objective.

    Returns
    -------
    Plan
        Phases, profile and multiplier; re-simulated and checked by
        :func:`~optivelo.verify.verify_plan` before it is returned.

    Raises
    ------
    InfeasibleError
        The target time is shorter than the fastest possible ride, the energy is
        less than the least needed, or ``v_B`` cannot be reached; the message
        gives the limit.
    NotAdmissibleError
        The cruise arc would need a power setting outside [0, 1] (a steep
        section), or a speed limit is exceeded.
    """
    started = time.perf_counter()
    engine = _Miele(problem)
    path = engine.solve()
    plan = _plan(problem, engine, path, time.perf_counter() - started)
    report = verify_plan(plan)
    object.__setattr__(plan, "verification", report)
    plan.solver["seconds"] = time.perf_counter() - started
    return plan


def _arc_nodes(arc: BoundaryArc, grid: FloatArray, a: float, b: float) -> FloatArray:
    """Nodes for a boundary arc between ``a`` and ``b`` [m]: the grid and the integrator's steps."""
    candidates = np.concatenate((grid, arc.steps_m))
    inner = candidates[(candidates > a + _NODE_GAP_M) & (candidates < b - _NODE_GAP_M)]
    nodes = np.unique(np.concatenate(([a], inner, [b])))
    keep = np.concatenate(([True], np.diff(nodes) > _NODE_GAP_M))
    return nodes[keep]


def _plan(problem: Problem, engine: _Miele, path: _Path, seconds: float) -> Plan:
    """Assemble the profile, phases and program of a path."""
    course = problem.course
    m = problem.rider.mass_kg
    segments: list[ProgramSegment] = []
    phases: list[Phase] = []
    columns: list[FloatArray] = []  # rows: x, v, t, E, W_D, W_F, P, eta

    if path.start_arc is not None:
        nodes = _arc_nodes(path.start_arc, engine.grid, course.start_m, path.entry_m)
        columns.append(_arc_columns(problem, path.start_arc, nodes, origin_state=None)[:, :-1])
        phases.append(Phase(_arc_kind(path.start_arc), course.start_m, path.entry_m))
        segments.append(
            ProgramSegment(course.start_m, path.entry_m, nodes, np.full(nodes.shape, path.start_arc.power_setting))
        )
    x, v = path.cruise_distance_m, path.cruise_speed_mps
    inputs = problem.inputs(x)
    drag, rolling, _ = problem.forces(inputs, v)
    state0 = np.array([v[0], 0.0, 0.0, 0.0, 0.0]) if path.start_arc is None else path.start_arc.state(x[0])[:, 0]
    drag_work = state0[3] + cumulative_simpson(drag, x=x, initial=0.0)
    rolling_work = state0[4] + cumulative_simpson(rolling, x=x, initial=0.0)
    energy = (
        state0[2]
        + (drag_work - state0[3])
        + (rolling_work - state0[4])
        + m * problem.gravity_mps2 * (inputs.elevation_m - inputs.elevation_m[0])
        + 0.5 * m * (v**2 - v[0] ** 2)
    )
    elapsed = state0[1] + cumulative_simpson(1.0 / v, x=x, initial=0.0)
    power = path.cruise_setting * problem.rider.max_power(v)
    columns.append(np.vstack([x, v, elapsed, energy, drag_work, rolling_work, power, path.cruise_setting]))
    phases.append(Phase("cruise", path.entry_m, path.exit_m))
    segments.append(ProgramSegment(path.entry_m, path.exit_m, x, path.cruise_setting))

    if path.end_arc is not None:
        nodes = _arc_nodes(path.end_arc, engine.grid, path.exit_m, course.end_m)
        exit_state = columns[-1][1:6, -1]
        columns.append(_arc_columns(problem, path.end_arc, nodes, origin_state=exit_state)[:, 1:])
        phases.append(Phase(_arc_kind(path.end_arc), path.exit_m, course.end_m))
        segments.append(
            ProgramSegment(path.exit_m, course.end_m, nodes, np.full(nodes.shape, path.end_arc.power_setting))
        )

    table = np.concatenate(columns, axis=1)
    profile = _profile(problem, table)
    multiplier = path.multiplier_w if problem.objective.kind == "min-energy" else 1.0 / path.multiplier_w
    solver = {
        "method": "exact",
        "seconds": seconds,
        "multiplier_evaluations": engine.evaluations,
        "lagrange_multiplier_w": path.multiplier_w,
        "grid_points": int(engine.grid.size),
    }
    return Plan(
        problem,
        float(profile["time_s"][-1]),
        float(profile["energy_j"][-1]),
        multiplier,
        tuple(phases),
        profile,
        PowerProgram(tuple(segments)),
        solver,
    )


def _arc_kind(arc: BoundaryArc) -> Literal["max-power", "coast"]:
    return "max-power" if arc.power_setting == 1.0 else "coast"


def _arc_columns(problem: Problem, arc: BoundaryArc, nodes: FloatArray, origin_state: FloatArray | None) -> FloatArray:
    """Rows ``x, v, t, E, W_D, W_F, P, eta`` along a boundary arc.

    From A the integrals count from zero; into B they are shifted to continue
    ``origin_state`` (the state at the arc's first node).
    """
    state = arc.state(nodes)
    if origin_state is not None:
        state[1:] += (origin_state[1:] - state[1:, 0])[:, None]
    power = arc.power_setting * problem.rider.max_power(state[0])
    return np.vstack([nodes, state, power, np.full(nodes.shape, arc.power_setting)])


def _profile(problem: Problem, table: FloatArray) -> dict[str, FloatArray]:
    x, v, t, energy, drag_work, rolling_work, power, setting = table
    inputs = problem.inputs(x)
    m = problem.rider.mass_kg
    return {
        "distance_m": x,
        "speed_mps": v,
        "time_s": t,
        "power_w": power,
        "power_setting": setting,
        "elevation_m": inputs.elevation_m,
        "grade": inputs.grade,
        "energy_j": energy,
        "drag_work_j": drag_work,
        "rolling_work_j": rolling_work,
        "potential_energy_j": m * problem.gravity_mps2 * (inputs.elevation_m - inputs.elevation_m[0]),
        "kinetic_energy_j": 0.5 * m * (v**2 - v[0] ** 2),
        "drag_coefficient_kg_per_m": inputs.drag_coefficient_kg_per_m,
        "rolling_force_n": inputs.rolling_force_n,
        "wind_tail_mps": inputs.wind_tail_mps,
        "wind_cross_mps": inputs.wind_cross_mps,
    }
