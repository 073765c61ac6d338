"""Miele's family of rides: for each multiplier, the boundary arcs, the cruise arc and where they meet.

The optimal ride is a boundary arc out of A (full power when ``v_A`` is below
the cruise speed, coasting when above), the singular cruise arc
``v^2 dR/dv = lambda`` (eqs. 19, 26), and a boundary arc into B (Maroński 1994,
Appendix). For each ``lambda`` the switching points are where the boundary arcs
meet the cruise arc; steep sections are ridden round by excursions
(:mod:`~optivelo.engines.exact.steep`) and speed limits by limit rides
(:mod:`~optivelo.engines.exact.limits`). :meth:`MieleFamily.path` gives the
candidate ride of one multiplier, or :class:`~optivelo.engines.exact.paths.OutOfRangeError`
when its cruise arc is not admissible.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.engines.bounds import check_end_speed, unreachable_end_speed
from optivelo.engines.exact.brakes import BrakedFinish, braked_finish
from optivelo.engines.exact.cruise import cruise_speed, cruise_speed_at
from optivelo.engines.exact.cruise_law import CruiseLaw
from optivelo.engines.exact.descents import DescentLimits, Envelope, exceeds_limit
from optivelo.engines.exact.limits import LimitRide, LimitZones, Zone
from optivelo.engines.exact.paths import SETTING_SLACK, CandidatePath, OutOfRangeError, PathBuilder, Side
from optivelo.engines.exact.roots import brentq
from optivelo.engines.exact.shared import shared_tables
from optivelo.engines.exact.steep import Excursions, MissedError, Section
from optivelo.errors import NotAdmissibleError
from optivelo.model import dynamics
from optivelo.model.problem import CourseInputs, Problem
from optivelo.ride.arcs import BoundaryArc
from optivelo.units import format_speed

__all__ = ["Memory", "MieleFamily", "StartArcs"]

StartArcs = dict[tuple[float, float, float], BoundaryArc]
"""Boundary arcs from A by ``(eta, v_A [m/s], v_min [m/s])``, for problems on the same course, rider and resistance.

Integrated as far as any problem needed them: an arc's state at a distance does not
depend on how much further it was integrated (its pieces follow from A in the same
order whoever asks), so a problem that finds one longer takes the same switching
points from it as from its own.
"""


@dataclass
class Memory:
    """What the constructions of problems that differ only in their finish share: where each search last ended.

    A free finish (:mod:`~optivelo.engines.exact.free_finish`) solves one problem per
    finishing speed; their excursions and limit rides barely move from one to the
    next, so each search starts where the last one ended.

    Attributes
    ----------
    entry_guesses : dict
        The excursions' entries (:class:`~optivelo.engines.exact.steep.Excursions`).
    descent_guesses, envelopes : dict
        The descents' ``a`` and their envelopes (:class:`~optivelo.engines.exact.descents.DescentLimits`).
    multiplier_w : float or None
        The last multiplier found [W], the next search's first guess.
    slope : float or None
        The last secant slope of ``log(value)`` against ``log lambda`` [-], the next search's first.
    """

    entry_guesses: dict[tuple[float, int], float] = field(default_factory=dict)
    descent_guesses: dict[int, float] = field(default_factory=dict)
    envelopes: dict[tuple[int, int], Envelope] = field(default_factory=dict)
    multiplier_w: float | None = None
    slope: float | None = None


class MieleFamily:
    """Miele's construction for one problem: boundary arcs computed once, paths per multiplier."""

    def __init__(self, problem: Problem, start_arcs: StartArcs | None = None, memory: Memory | None = None) -> None:
        self.problem = problem
        self.grid = problem.course.distance_m
        self._shared = shared_tables(problem)
        self.inputs = problem.inputs(self.grid) if self._shared is None else self._shared.inputs
        self._arcs: dict[tuple[bool, float], BoundaryArc] = {}
        self._start_arcs: StartArcs = {} if start_arcs is None else start_arcs
        self._grid_speeds: dict[tuple[bool, float], tuple[float, FloatArray]] = {}
        self._uniform_cruise: dict[float, float] = {}
        self._uniform_forces: dict[float, tuple[float, float]] = {}
        self._max_powers: dict[float, float] = {}
        self._holds: dict[float, bool] = {}
        self._grade_extremes: FloatArray | None = None
        self._law: CruiseLaw | None = None
        self.memory = Memory() if memory is None else memory
        self.entry_guesses = self.memory.entry_guesses
        self.finish_guess: float | None = None
        self.shots = 0
        self.evaluations = 0
        self.limits = LimitZones(self)
        self.descents = DescentLimits(self, self.memory.descent_guesses, self.memory.envelopes)
        self.builder = PathBuilder(self)

    # -- boundary arcs ------------------------------------------------------------------
    def arc(self, forward: bool, setting: float) -> BoundaryArc:
        """The boundary arc from A (forward) or B at ``eta = setting``, integrated lazily.

        The arcs from A are taken from (and kept in) the ``start_arcs`` the family
        was given: problems that differ only in their finish and objective share them.
        """
        key = (forward, setting)
        if key not in self._arcs:
            boundary = self.problem.boundary
            shared = (setting, boundary.start_speed_mps, boundary.floor_mps)
            if forward and shared in self._start_arcs:
                self._arcs[key] = self._start_arcs[shared]
            else:
                self._arcs[key] = self._shared_arc(forward, setting)
                if forward:
                    self._start_arcs[shared] = self._arcs[key]
        return self._arcs[key]

    def _shared_arc(self, forward: bool, setting: float) -> BoundaryArc:
        """The boundary arc, from the tables shared with problems on the same course, rider, resistance and wind."""
        boundary = self.problem.boundary
        speed = boundary.start_speed_mps if forward else boundary.end_speed_mps
        key = (forward, setting, speed, boundary.floor_mps)
        tables = self._shared
        if tables is None:
            return BoundaryArc(self.problem, forward, setting)
        return tables.arc(key, lambda: BoundaryArc(self.problem, forward, setting))

    def arc_on_grid(self, arc: BoundaryArc, count: int) -> tuple[int, FloatArray]:
        """The number of grid nodes the arc has reached, and its speed [m/s] at the first ``count`` from its origin.

        The speeds are in order from the origin (backwards from B: from the last node
        down); they are evaluated as far as asked and kept (an arc shared by several
        problems may reach far beyond the switching point).
        """
        key = (arc.forward, arc.power_setting)
        low, high = sorted((arc.origin_m, arc.stop_m))
        lo = int(np.searchsorted(self.grid, low, side="left"))
        hi = int(np.searchsorted(self.grid, high, side="right"))
        reached = hi - lo
        cached = self._grid_speeds.get(key)
        known = cached[1] if cached is not None and cached[0] == arc.stop_m else np.empty(0)
        count = min(count, reached)
        if known.size < count:
            if arc.forward:
                nodes = self.grid[lo + known.size : lo + count]
            else:
                nodes = self.grid[hi - count : hi - known.size][::-1]
            known = np.concatenate((known, arc.state(nodes)[0]))
            self._grid_speeds[key] = (arc.stop_m, known)
        return reached, known[:count]

    # -- the cruise arc -----------------------------------------------------------------
    def cruise_law(self, multiplier: float) -> CruiseLaw:
        """``V(x)`` for a multiplier on a non-uniform course, built on the grid (the last one is kept)."""
        if self._law is None or self._law.multiplier_w != multiplier:
            grid_speed = cruise_speed(self.problem, self.inputs, multiplier)
            self._law = CruiseLaw(self.problem, multiplier, self.grid, grid_speed)
        return self._law

    def cruise_on_grid(self, multiplier: float) -> FloatArray:
        """The cruise speed at the grid nodes [m/s] (one root if d and the wind are uniform)."""
        if self.problem.is_uniform:
            return np.full(self.grid.shape, self.cruise_at(float(self.grid[0]), multiplier))
        return self.cruise_law(multiplier).grid_speed_mps

    def cruise_at(self, distance_m: float, multiplier: float) -> float:
        """The cruise speed at one distance [m/s]."""
        if not self.problem.is_uniform:
            return self.cruise_law(multiplier).speed_at(distance_m)
        if multiplier not in self._uniform_cruise:
            self._uniform_cruise[multiplier] = cruise_speed_at(
                self.problem, float(self.grid[0]), multiplier, self._cruise_guess(multiplier)
            )
        return self._uniform_cruise[multiplier]

    def _cruise_guess(self, multiplier: float) -> float | None:
        """The cruise speed of the last multiplier scaled as against drag alone, ``V ~ lambda^(1/3)`` [m/s]."""
        if not self._uniform_cruise:
            return None
        last, speed = next(reversed(self._uniform_cruise.items()))
        return speed * (multiplier / last) ** (1.0 / 3.0)

    def cruise_speeds(self, distance_m: FloatArray, multiplier: float) -> FloatArray:
        """The cruise speed at an array of distances [m/s]."""
        if self.problem.is_uniform:
            return np.full(np.shape(distance_m), self.cruise_at(float(self.grid[0]), multiplier))
        return self.cruise_law(multiplier).speed(distance_m)

    def uniform_forces(self, speed_mps: float) -> tuple[float, float]:
        """Drag and rolling resistance [N] at a speed on a uniform problem, the same everywhere (kept per speed)."""
        if speed_mps not in self._uniform_forces:
            drag, rolling, _ = self.problem.forces(self.first_inputs, np.array([speed_mps]))
            self._uniform_forces[speed_mps] = (float(drag[0]), float(rolling[0]))
        return self._uniform_forces[speed_mps]

    @cached_property
    def first_inputs(self) -> CourseInputs:
        """The inputs at A, one point (a uniform problem's ``d``, ``F`` and wind, the same everywhere)."""
        return _take(self.inputs, np.zeros(1, dtype=np.intp))

    def uniform_max_power(self, speed_mps: float) -> float:
        """``N(V)`` [W] at a cruise speed [m/s] as an array of it gives it, kept per speed (for a uniform problem)."""
        if speed_mps not in self._max_powers:
            self._max_powers[speed_mps] = float(self.problem.rider.max_power(np.array([speed_mps]))[0])
        return self._max_powers[speed_mps]

    def inputs_at(self, x: FloatArray) -> CourseInputs:
        """The model's inputs at sorted distances [m]: at the grid's nodes from :attr:`inputs`, evaluated elsewhere."""
        if x is self.grid:
            return self.inputs
        given = vars(self.inputs)
        names = tuple(name for name, column in given.items() if isinstance(column, np.ndarray))
        return CourseInputs(**(given | dict(zip(names, self.columns_at(x, names), strict=True))))

    def column_at(self, x: FloatArray, name: str) -> FloatArray:
        """One of the model's inputs (a field of :class:`~optivelo.model.problem.CourseInputs`) at sorted ``x`` [m]."""
        return self.columns_at(x, (name,))[0]

    def columns_at(self, x: FloatArray, names: tuple[str, ...]) -> tuple[FloatArray, ...]:
        """:meth:`column_at` of each of ``names`` at sorted ``x`` [m] (fresh arrays), the grid searched once for all.

        A column of a constant field is that value everywhere, taken from nothing; the others
        are taken from :attr:`inputs` at the grid's nodes and evaluated at the other points.
        """
        if x is self.grid:
            return tuple(np.asarray(getattr(self.inputs, name)) for name in names)
        i = self._grid_index(x)
        off = np.flatnonzero(self.grid[i] != x)
        constants = self._constant_columns
        columns = []
        for name in names:
            if name in constants:
                columns.append(np.full(x.shape, constants[name]))
                continue
            column = np.asarray(getattr(self.inputs, name))[i]
            if off.size:
                column[off] = self._evaluated_column(x[off], name)
            columns.append(column)
        return tuple(columns)

    @cached_property
    def _constant_columns(self) -> dict[str, float]:
        """The columns of :attr:`inputs` whose fields are constant, and their values (the grade's of a flat course)."""
        elevation = self.problem.course.elevation_m.constant_value
        values = {"elevation_m": elevation, "grade": None if elevation is None else 0.0}
        values |= {name: source.constant_value for name, source in self.problem.column_fields.items()}
        return {name: value for name, value in values.items() if value is not None}

    def _evaluated_column(self, x: FloatArray, name: str) -> FloatArray:
        """One of the model's inputs at ``x`` [m], from its field (``Problem.column_fields``)."""
        course = self.problem.course
        if name == "grade":
            return course.grade(x)
        if name == "elevation_m":
            return course.elevation_m(x)
        if name == "distance_m":
            return np.array(x, dtype=float)
        return self.problem.column_fields[name](x)

    def _grid_index(self, x: FloatArray) -> NDArray[np.intp]:
        """For sorted ``x`` [m], the index of the first grid node at or after each (clipped to the grid).

        A piece's nodes are mostly a run of consecutive grid nodes between two points
        off the grid: the run is recognised without a search over every point.
        """
        grid = self.grid
        last = grid.size - 1
        if x.size <= _FEW_POINTS:  # a call into the compiled search costs more than numpy's on so few
            return np.minimum(np.searchsorted(grid, x), last)
        k = int(grid.searchsorted(x[1]))
        stop = k + x.size - 2  # the run's end, if x[1:-1] is the run of grid nodes from k
        if stop - 1 <= last and grid[k] == x[1] and grid[stop - 1] == x[-2] and (grid[k:stop] == x[1:-1]).all():
            index = np.empty(x.size, dtype=np.intp)
            index[1:-1] = np.arange(k, stop)
            index[[0, -1]] = np.minimum(grid.searchsorted(x[[0, -1]]), last)
            return index
        from optivelo.model.kernels import sorted_positions

        return sorted_positions(grid, np.ascontiguousarray(x, dtype=float))

    def setting_on_cruise(
        self, x: FloatArray, v: FloatArray, multiplier: float, inputs: CourseInputs | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Power [W] and power setting [-] that hold the cruise arc (eq. 8 solved for eta), at sorted ``x`` [m]."""
        problem = self.problem
        if problem.is_uniform:
            return self.uniform_setting(v, self.column_at(x, "grade") if inputs is None else inputs.grade)
        inputs = self.inputs_at(x) if inputs is None else inputs
        slope = self.cruise_law(multiplier).slope(x)
        power = v * (problem.resistance_n(inputs, v) + problem.rider.mass_kg * v * slope)
        return power, power / problem.rider.max_power(v)

    def uniform_setting(self, v: FloatArray, grade: FloatArray) -> tuple[FloatArray, FloatArray]:
        """:meth:`setting_on_cruise` on a uniform problem, from the cruise speeds [m/s] and the grades [-] at the nodes.

        ``V``, ``D`` and ``F`` are constant: ``R`` varies with the grade alone, the one input it needs.
        """
        problem = self.problem
        speed = float(v[0])
        drag, rolling = self.uniform_forces(speed)
        weight = dynamics.weight_component_n(problem.rider.mass_kg, problem.gravity_mps2, grade)
        power = v * (drag + rolling + weight)
        return power, power / self.uniform_max_power(speed)

    def holds_on_grid(self, speed_mps: float) -> bool:
        """On a uniform problem, whether the cruise at ``speed_mps`` needs ``eta`` in [0, 1] at every grid node.

        ``eta = V (D + F + m g h') / N(V)`` grows with the grade, and so does its
        rounding: the setting at the steepest climb and the steepest descent,
        computed as :meth:`setting_on_cruise` computes it at every node, bounds it at
        all of them. ``False`` on a non-uniform problem (nothing is claimed).
        """
        problem = self.problem
        if not problem.is_uniform:
            return False
        if speed_mps not in self._holds:
            self._holds[speed_mps] = self._holds_on_grid(speed_mps)
        return self._holds[speed_mps]

    def _holds_on_grid(self, speed_mps: float) -> bool:
        """:meth:`holds_on_grid` of a uniform problem, computed."""
        problem = self.problem
        if self._grade_extremes is None:
            grade = np.asarray(self.inputs.grade)
            self._grade_extremes = np.array([grade.min(), grade.max()])
        drag, rolling = self.uniform_forces(speed_mps)
        weight = dynamics.weight_component_n(problem.rider.mass_kg, problem.gravity_mps2, self._grade_extremes)
        power = np.full(2, speed_mps) * (drag + rolling + weight)
        setting = power / self.uniform_max_power(speed_mps)
        return bool(setting[1] <= 1.0 + SETTING_SLACK and setting[0] >= -SETTING_SLACK)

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
            crossing, origin_gap = self._first_crossing(arc, cruise)
            if crossing is not None:
                i = crossing
                a, b = (self.grid[i - 1], self.grid[i]) if forward else (self.grid[i], self.grid[i + 1])
                break
            if arc.stop_reason not in ("open", "end") and self._meets_before_stop(arc, multiplier, origin_gap):
                a, b = sorted((self._last_node(arc), arc.stop_m))
                break
            if not arc.extend():
                if setting == 1.0:
                    self._check_finish_reachable(arc)
                side: Side = "fast" if (setting == 1.0) == forward else "slow"
                where = "from the start" if forward else "into the finish"
                kind = "full power" if setting == 1.0 else "coasting"
                cruise_text = format_speed(float(cruise[index]))
                raise OutOfRangeError(side, f"{kind} {where} never meets the cruise speed {cruise_text}")

        steps = arc.steps_m if arc.forward else arc.steps_m[::-1]  # ordered from the origin: sorted so
        uniform = self.problem.is_uniform
        if uniform and arc.compiled_cells_only:  # the cruise one speed: bracket and samples in one compiled call
            a, b, samples = arc.level_bracket(float(a), float(b), steps, self.cruise_at(float(a), multiplier))
            quartic = None if samples is None else np.asarray(_QUARTIC_INVERSE @ samples, dtype=float)
        else:
            a, b = self._within_one_step(arc, steps, float(a), float(b), multiplier)
            quartic = _step_quartic(arc, steps, a, b)
        if quartic is not None and uniform:  # the cruise one speed: the root found compiled
            from optivelo.engines.exact.root_kernel import CONVERGED, quartic_root

            level = self.cruise_at(a, multiplier)
            tolerances = (_SWITCH_XTOL_M, _SWITCH_RTOL, _SWITCH_ITERATIONS)
            root, status = quartic_root(quartic, a, b - a, level, a, b, *tolerances)
            if status == CONVERGED:
                return arc, float(root)
        arc_speed = _speed_between(arc, quartic, a, b)

        def difference(s: float) -> float:
            return arc_speed(s) - self.cruise_at(s, multiplier)

        return arc, float(brentq(difference, float(a), float(b), xtol=_SWITCH_XTOL_M, rtol=_SWITCH_RTOL))

    def _check_finish_reachable(self, full_power: BoundaryArc) -> None:
        """Refuse ``v_B`` that no ride reaches, seen from a full-power arc that never meets the cruise.

        From A, where the arc has run to B: no ride is faster at B
        (:func:`~optivelo.engines.bounds.unreachable_end_speed`, from the arc integrated here).
        Into B, where the arc backwards from ``v_B`` passes the speed cap: every ride that arrives
        at ``v_B`` is at least as fast as that arc everywhere (solutions of eq. 8 do not cross), so
        it would pass the cap too, faster than full power from A unless that does; the full-power
        ride from A decides (:func:`~optivelo.engines.bounds.check_end_speed`). Both before any
        excursion is shot for the multiplier.

        Raises
        ------
        InfeasibleError
            Where ``v_B`` cannot be reached.
        """
        if not full_power.forward:
            if full_power.stop_reason == "cap":
                check_end_speed(self.problem)
            return
        if full_power.stop_reason != "end":
            return
        unreachable = unreachable_end_speed(self.problem, float(full_power.speed(full_power.stop_m)[0]))
        if unreachable is not None:
            raise unreachable

    def _first_crossing(self, arc: BoundaryArc, cruise: FloatArray) -> tuple[int | None, float]:
        """The first grid node from the arc's origin where it has crossed the cruise speed (``None``: none it reached).

        Also the gap between the arc's and the cruise speed at the origin [m/s]. An arc of
        the compiled cells alone is searched node by node in one compiled pass
        (:meth:`~optivelo.ride.arcs.BoundaryArc.first_grid_crossing`); another in windows
        of nodes growing from the origin, so an arc integrated far is not evaluated at every node.
        """
        compiled = arc.first_grid_crossing(self.grid, cruise)
        if compiled is not None:
            return compiled
        size = self.grid.size
        count = _FIRST_WINDOW
        while True:
            reached, speed = self.arc_on_grid(arc, count)
            nodes = np.arange(speed.size) if arc.forward else size - 1 - np.arange(speed.size)
            gap = speed - cruise[nodes]
            changed = np.sign(gap) != np.sign(gap[0])
            if np.any(changed):
                return int(nodes[int(np.argmax(changed))]), float(gap[0])
            if speed.size == reached:
                return None, float(gap[0])
            count *= 4

    def _within_one_step(
        self, arc: BoundaryArc, steps: FloatArray, a: float, b: float, multiplier: float
    ) -> tuple[float, float]:
        """The part of ``[a, b]`` [m] between two of the arc's ``steps`` where it crosses the cruise.

        ``steps``: the arc's ``steps_m`` in increasing order.
        """
        lo, hi = min(a, b), max(a, b)
        inside = _between(steps, lo, hi)
        if inside.size == 0:
            return a, b
        points = np.concatenate(([lo], inside, [hi]))
        gap = arc.state(points)[0] - self.cruise_speeds(points, multiplier)
        changes = np.flatnonzero(np.sign(gap[1:]) != np.sign(gap[:-1]))
        if changes.size != 1:  # touching, or crossing more than once: Brent's method on the whole bracket
            return a, b
        k = int(changes[0])
        return float(points[k]), float(points[k + 1])

    def _last_node(self, arc: BoundaryArc) -> float:
        """The last grid node an arc that stopped between nodes has reached [m]."""
        covered = self.grid[arc.covers(self.grid)]
        return float(covered[-1] if arc.forward else covered[0])

    def _meets_before_stop(self, arc: BoundaryArc, multiplier: float, gap_at_origin: float) -> bool:
        """Whether an arc that stopped (floor or cap) between grid nodes crossed the cruise after the last node."""
        stop = arc.stop_m
        return bool(np.sign(float(arc.speed(stop)[0]) - self.cruise_at(stop, multiplier)) != np.sign(gap_at_origin))

    # -- one candidate path -----------------------------------------------------------------
    def path(self, multiplier: float) -> CandidatePath:
        """The ride of Miele's family for this multiplier, or :class:`OutOfRangeError`."""
        self.evaluations += 1
        problem = self.problem
        cruise = self.cruise_on_grid(multiplier)
        floor = problem.boundary.floor_mps
        if (cruise[0] < floor) if problem.is_uniform else np.any(cruise < floor):  # uniform: one speed everywhere
            i = int(np.argmax(cruise < floor))
            floor_text = format_speed(floor)
            raise OutOfRangeError("slow", f"the cruise speed falls below the floor {floor_text}", float(self.grid[i]))
        start_arc, entry = self.switch(True, cruise, multiplier)
        end_arc, exit_, open_end, finish = self.end_switch(cruise, multiplier, entry)
        if entry >= exit_:
            side: Side = "fast" if start_arc is not None and start_arc.power_setting == 1.0 else "slow"
            raise OutOfRangeError(side, "the arcs out of the start and into the finish meet before any cruise")
        sections = self.sections(cruise, multiplier, entry, exit_)
        try:
            zones = [self.limits.zone(*span) for span in self.limits.spans(cruise, multiplier)]
            sections = _off_limits(sections, zones)
            excursions = Excursions(self, multiplier, start_arc, entry, end_arc, exit_, open_end).solve(sections)
            rides = self.limit_rides(multiplier, zones, entry, exit_, excursions)
            descents = self.descent_rides(multiplier, excursions, entry, exit_, rides)
            rides = sorted(rides + descents, key=lambda ride: ride.start_m)
        except MissedError as missed:
            raise OutOfRangeError("fast" if missed.side == "fast" else "slow", str(missed)) from None
        parts = (multiplier, start_arc, entry, end_arc, exit_, excursions, finish, rides)
        ends = self.builder.ends(*parts)
        return CandidatePath(multiplier, tuple(ends), lambda: tuple(self.builder.pieces(*parts)))

    def limit_rides(
        self, multiplier: float, zones: list[Zone], entry: float, exit_: float, excursions: Excursions
    ) -> list[LimitRide]:
        """The rides around the speed limit zones (:mod:`~optivelo.engines.exact.limits`), on the cruise.

        Raises
        ------
        MissedError
            If a zone's ride would reach into the start or finish arcs, an
            excursion around a steep section, or the ride around the next zone.
        """
        taken = [(e.entry_m, e.exit_m) for e in excursions.found]
        rides: list[LimitRide] = []
        earliest = entry
        for k, zone in enumerate(zones):
            earliest = max([earliest, *(b for a, b in taken if a <= zone.cross_in_m)])
            following = [a for a, _ in taken if a >= zone.cross_out_m]
            following.append(zones[k + 1].cross_in_m if k + 1 < len(zones) else exit_)
            ride = self.limits.ride(multiplier, zone, earliest, min([exit_, *following]))
            clash = [(a, b) for a, b in taken if a < ride.end_m and b > ride.start_m]
            if clash or ride.end_m >= exit_:
                where = f"{ride.start_m:.0f}-{ride.end_m:.0f} m"
                raise MissedError(
                    "fast", f"the ride around the speed limit at {where} runs into a steep section or the finish"
                )
            rides.append(ride)
            earliest = ride.end_m
        return rides

    def descent_rides(
        self, multiplier: float, excursions: Excursions, entry: float, exit_: float, rides: list[LimitRide]
    ) -> list[LimitRide]:
        """The coasting excursions that would exceed the speed limit, ridden under it instead (:mod:`.descents`).

        Each such excursion is taken out of ``excursions.found`` and its ride returned.

        Raises
        ------
        NotAdmissibleError
            For such an excursion out of the start or into the finish (not covered).
        MissedError
            If its ride would reach into the pieces before or after it.
        """
        found = excursions.found
        replaced: list[LimitRide] = []
        for k in reversed(range(len(found))):
            excursion = found[k]
            if not exceeds_limit(self.problem, excursion):
                continue
            if (k == 0 and excursions.from_start) or (k == len(found) - 1 and excursions.to_finish):
                raise NotAdmissibleError(
                    f"the excursion at {excursion.entry_m:.0f}-{excursion.exit_m:.0f} m exceeds the speed limit and "
                    "joins the start or the finish arc: the exact construction does not cover it",
                    excursion.entry_m,
                )
            before = [r.end_m for r in rides if r.end_m <= excursion.entry_m]
            earliest = max([found[k - 1].exit_m if k else entry, *before])
            later = [found[k + 1].entry_m if k + 1 < len(found) else exit_]
            later += [r.start_m for r in rides + replaced if r.start_m >= excursion.exit_m]
            latest = min(later)
            ride = self.descents.ride(multiplier, excursion, excursions.groups[k][0].start_m, earliest, latest)
            if ride.start_m < earliest or ride.end_m > latest:
                raise MissedError(
                    "fast", f"the ride under the speed limit at {ride.start_m:.0f}-{ride.end_m:.0f} m meets another"
                )
            del found[k]
            del excursions.groups[k]
            replaced.append(ride)
        return replaced

    def cruise_thrust(self, x: FloatArray, multiplier: float) -> FloatArray:
        """``T = R(x, V) + m V V'`` [N] that holds the cruise at sorted ``x`` [m] (eq. 8)."""
        return self.builder.cruise_thrust(x, multiplier)

    def end_switch(
        self, cruise: FloatArray, multiplier: float, entry: float
    ) -> tuple[BoundaryArc | None, float, bool, BrakedFinish | None]:
        """The arc into B and where it meets the cruise; ``open_end`` when it cannot; or a braked finish.

        Full power backwards from B that falls to the floor before it meets the cruise
        crosses a steep climb: the ride then reaches B from an excursion at full power
        around that climb, whose entry point is fixed by ``v(B) = v_B``. Coasting
        backwards from B that falls to the floor descends into B: a rider with brakes
        then coasts and brakes into B (:func:`~optivelo.engines.exact.brakes.braked_finish`).
        """
        problem = self.problem
        try:
            end_arc, exit_ = self.switch(False, cruise, multiplier)
        except OutOfRangeError:
            slower = problem.boundary.end_speed_mps < cruise[-1]
            if slower and problem.rider.has_brakes and self.arc(False, 0.0).stop_reason == "floor":
                try:
                    finish = braked_finish(
                        problem, multiplier, lambda x: self.cruise_at(x, multiplier), entry, self.finish_guess
                    )
                except MissedError as missed:
                    raise OutOfRangeError("fast", str(missed)) from None
                self.finish_guess = finish.exit_m
                return None, finish.exit_m, False, finish
            arc = self.arc(False, 1.0)
            if slower or arc.stop_reason != "floor":
                raise
            return arc, problem.course.end_m, True, None
        return end_arc, exit_, False, None

    def sections(self, cruise: FloatArray, multiplier: float, entry: float, exit_: float) -> list[Section]:
        """Runs of grid nodes on the cruise span where holding the cruise needs ``eta`` outside [0, 1]."""
        if self.holds_on_grid(float(cruise[0])):  # none at all (a uniform problem whose grades all hold)
            return []
        inside = (self.grid > entry) & (self.grid < exit_)
        _, setting = self.setting_on_cruise(self.grid, cruise, multiplier)
        kind = np.where(setting > 1.0 + SETTING_SLACK, 1, np.where(setting < -SETTING_SLACK, -1, 0)) * inside
        changes = np.flatnonzero(np.diff(kind)) + 1
        starts = np.concatenate(([0], changes))
        ends = np.concatenate((changes, [kind.size])) - 1
        return [
            Section(float(self.grid[i]), float(self.grid[j]), 1.0 if kind[i] > 0 else 0.0)
            for i, j in zip(starts.tolist(), ends.tolist(), strict=True)
            if kind[i] != 0
        ]


_SWITCH_XTOL_M = 1e-10
"""Brent's absolute tolerance on a switching point [m]."""
_SWITCH_RTOL = 4 * float(np.finfo(float).eps)
"""Brent's relative tolerance on a switching point [-] (the least scipy's brentq takes)."""
_SWITCH_ITERATIONS = 100
"""Brent's iterations at most for a switching point [-] (scipy's brentq's default, which the fallback takes)."""

_FEW_POINTS = 8
"""Up to this many points :meth:`MieleFamily._grid_index` searches the grid by numpy [-]."""

_FIRST_WINDOW = 32
"""Grid nodes from an arc's origin searched first for where it meets the cruise [-]."""

_QUARTIC_POINTS = np.linspace(0.0, 1.0, 5)
_QUARTIC_INVERSE = np.linalg.inv(np.vander(_QUARTIC_POINTS, 5))
"""Five points of [0, 1] and the inverse of their Vandermonde matrix: a quartic through its values there [-]."""


def _step_quartic(arc: BoundaryArc, steps: FloatArray, a: float, b: float) -> FloatArray | None:
    """The arc's speed on ``[a, b]`` [m] as a quartic in ``t = (s - a) / (b - a)``, coefficients highest first [m/s].

    Where no step of the arc (``steps``: ``arc.steps_m`` in increasing order) lies strictly
    inside, its speed there is one step's continuous extension, a quartic in the distance: the
    quartic through five of its values. ``None`` where a step lies inside (or ``b == a``).
    """
    if b == a or _between(steps, min(a, b), max(a, b)).size:
        return None
    return np.asarray(_QUARTIC_INVERSE @ arc.state(a + (b - a) * _QUARTIC_POINTS)[0], dtype=float)


def _between(steps: FloatArray, lo: float, hi: float) -> FloatArray:
    """The values of sorted ``steps`` strictly between ``lo`` and ``hi`` [m], in order (two searches, not a pass)."""
    return steps[int(np.searchsorted(steps, lo, side="right")) : int(np.searchsorted(steps, hi, side="left"))]


def _speed_between(arc: BoundaryArc, quartic: FloatArray | None, a: float, b: float) -> Callable[[float], float]:
    """The arc's speed on ``[a, b]`` [m] as a function on floats, for a root-finder.

    Where the arc's speed there is the quartic ``quartic`` (:func:`_step_quartic`), evaluated by
    Horner's rule without array overhead; elsewhere the arc's own :meth:`~optivelo.ride.arcs.BoundaryArc.speed`.
    """
    if quartic is None:
        return lambda s: float(arc.speed(s)[0])
    c4, c3, c2, c1, c0 = quartic.tolist()
    width = b - a

    def speed(s: float) -> float:
        t = (s - a) / width
        return (((c4 * t + c3) * t + c2) * t + c1) * t + c0

    return speed


def _take(inputs: CourseInputs, index: NDArray[np.intp]) -> CourseInputs:
    """The inputs at some of their points (fresh arrays)."""
    return CourseInputs(**{
        name: column[index] if isinstance(column, np.ndarray) else column for name, column in vars(inputs).items()
    })


def _off_limits(sections: list[Section], zones: list[Zone]) -> list[Section]:
    """The steep sections outside the limit zones, where the cruise is ridden; a section across a zone's end misses."""
    outside = []
    for section in sections:
        if any(z.cross_in_m <= section.start_m and section.end_m <= z.cross_out_m for z in zones):
            continue
        if any(section.start_m < z.cross_out_m and section.end_m > z.cross_in_m for z in zones):
            raise MissedError(
                "fast" if section.power_setting == 1.0 else "slow",
                f"the steep section at {section.start_m:.0f}-{section.end_m:.0f} m reaches into a speed limit zone",
            )
        outside.append(section)
    return outside

