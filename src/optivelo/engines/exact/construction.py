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
from scipy.integrate import simpson
from scipy.optimize import brentq

from optivelo.arrays import FloatArray
from optivelo.engines.exact.brakes import BrakedFinish, braked_finish
from optivelo.engines.exact.cruise import cruise_speed
from optivelo.engines.exact.cruise_law import CruiseLaw
from optivelo.engines.exact.limits import LimitRide, LimitZones, Zone, hold_controls, hold_controls_at
from optivelo.engines.exact.steep import Arc, Excursion, Excursions, MissedError, Section
from optivelo.errors import InfeasibleError, NotAdmissibleError
from optivelo.model.problem import Problem
from optivelo.ride.arcs import SPEED_CAP_MPS, BoundaryArc
from optivelo.ride.domain import admissible_domain, check_slowest_time
from optivelo.ride.plan import Phase, PhaseKind, Plan, profile_from_table
from optivelo.ride.simulate import PowerProgram, ProgramSegment
from optivelo.ride.verify import verify_plan
from optivelo.units import format_duration, format_energy, format_speed

__all__ = ["beyond_exact", "solve_exact"]

Side = Literal["fast", "slow"]

_SETTING_SLACK = 1e-9
"""Power settings within this of [0, 1] count as admissible and are clipped [-]."""
_MULTIPLIER_RESOLUTION = 1e-7
"""Bisection on the logarithm of the multiplier stops at this width when no root is bracketed [-]."""
_NODE_GAP_M = 1e-6
"""Grid nodes closer than this to a switching point are dropped [m]."""
_GAUSS_POINTS = 0.5 + 0.5 * np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
_GAUSS_WEIGHTS = np.array([5.0, 8.0, 5.0]) / 18.0
"""Three-point Gauss-Legendre quadrature on [0, 1]: points and weights [-]."""
_LIMIT_SLACK_MPS = 1e-6
"""A ride this much above the speed limit still keeps it [m/s]."""


class _OutOfRangeError(Exception):
    """The cruise arc for this multiplier is not admissible, on the fast or the slow side."""

    def __init__(self, side: Side, reason: str, distance_m: float | None = None) -> None:
        self.side = side
        self.reason = reason
        self.distance_m = distance_m
        super().__init__(reason)


@dataclass(frozen=True)
class _Piece:
    """One phase of a candidate ride: nodes, the state along them, the power setting and the brake force.

    ``state`` rows are ``(v, t, E, W_D, W_F)``; ``t``, ``E``, ``W_D``, ``W_F`` count
    from the start of the piece. ``brake_force_n`` holds the brake force at the
    nodes [N] (``None``: no braking); ``setting_function`` and ``brake_function``
    are the piece's own control laws ``x [m] -> eta [-]`` and ``x [m] -> B [N]``,
    where it has them (the cruise arc, the limit phase).
    """

    kind: PhaseKind
    distance_m: FloatArray
    state: FloatArray
    power_setting: FloatArray
    setting_function: Callable[[float], float] | None = None
    brake_force_n: FloatArray | None = None
    brake_function: Callable[[float], float] | None = None

    @property
    def start_m(self) -> float:
        return float(self.distance_m[0])

    @property
    def end_m(self) -> float:
        return float(self.distance_m[-1])


@dataclass(frozen=True)
class _Path:
    """The candidate ride for one multiplier: its pieces from A to B."""

    multiplier_w: float
    pieces: tuple[_Piece, ...]

    @property
    def time_s(self) -> float:
        return float(sum(piece.state[1, -1] for piece in self.pieces))

    @property
    def energy_j(self) -> float:
        return float(sum(piece.state[2, -1] for piece in self.pieces))

    @property
    def top_cruise_speed_mps(self) -> float:
        return max(float(p.state[0].max()) for p in self.pieces if p.kind == "cruise")


class _Miele:
    """Miele's construction for one problem: boundary arcs computed once, paths per multiplier."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.grid = problem.course.distance_m
        self.inputs = problem.inputs(self.grid)
        self._arcs: dict[tuple[bool, float], BoundaryArc] = {}
        self._grid_speeds: dict[tuple[bool, float], tuple[float, FloatArray]] = {}
        self._uniform_cruise: dict[float, float] = {}
        self._law: CruiseLaw | None = None
        self.entry_guesses: dict[tuple[float, int], float] = {}
        self.finish_guess: float | None = None
        self.shots = 0
        self.evaluations = 0
        self.limits = LimitZones(self)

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
            inputs = self.problem.inputs(self.grid[:1])
            self._uniform_cruise[multiplier] = float(cruise_speed(self.problem, inputs, multiplier)[0])
        return self._uniform_cruise[multiplier]

    def setting_on_cruise(self, x: FloatArray, v: FloatArray, multiplier: float) -> tuple[FloatArray, FloatArray]:
        """Power [W] and power setting [-] that hold the cruise arc (eq. 8 solved for eta)."""
        problem = self.problem
        inputs = problem.inputs(x)
        slope = np.zeros_like(x) if problem.is_uniform else self.cruise_law(multiplier).slope(x)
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
                i = int(np.argmax(changed))
                i = i if forward else self.grid.size - 1 - i
                a, b = (self.grid[i - 1], self.grid[i]) if forward else (self.grid[i], self.grid[i + 1])
                break
            if arc.stop_reason not in ("open", "end") and self._meets_before_stop(arc, multiplier, gap[index]):
                a, b = sorted((self._last_node(arc), arc.stop_m))
                break
            if not arc.extend():
                side: Side = "fast" if (setting == 1.0) == forward else "slow"
                where = "from the start" if forward else "into the finish"
                kind = "full power" if setting == 1.0 else "coasting"
                cruise_text = format_speed(float(cruise[index]))
                raise _OutOfRangeError(side, f"{kind} {where} never meets the cruise speed {cruise_text}")

        def difference(s: float) -> float:
            return float(arc.speed(s)[0]) - self.cruise_at(s, multiplier)

        return arc, float(brentq(difference, float(a), float(b), xtol=1e-10, rtol=4 * np.finfo(float).eps))

    def _last_node(self, arc: BoundaryArc) -> float:
        """The last grid node an arc that stopped between nodes has reached [m]."""
        covered = self.grid[arc.covers(self.grid)]
        return float(covered[-1] if arc.forward else covered[0])

    def _meets_before_stop(self, arc: BoundaryArc, multiplier: float, gap_at_origin: float) -> bool:
        """Whether an arc that stopped (floor or cap) between grid nodes crossed the cruise after the last node."""
        stop = arc.stop_m
        return bool(np.sign(float(arc.speed(stop)[0]) - self.cruise_at(stop, multiplier)) != np.sign(gap_at_origin))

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
        end_arc, exit_, open_end, finish = self.end_switch(cruise, multiplier, entry)
        if entry >= exit_:
            side: Side = "fast" if start_arc is not None and start_arc.power_setting == 1.0 else "slow"
            raise _OutOfRangeError(side, "the arcs out of the start and into the finish meet before any cruise")
        sections = self.sections(cruise, multiplier, entry, exit_)
        try:
            zones = [self.limits.zone(*span) for span in self.limits.spans(cruise, multiplier)]
            sections = _off_limits(sections, zones)
            excursions = Excursions(self, multiplier, start_arc, entry, end_arc, exit_, open_end).solve(sections)
            rides = self.limit_rides(multiplier, zones, entry, exit_, excursions)
        except MissedError as missed:
            raise _OutOfRangeError("fast" if missed.side == "fast" else "slow", str(missed)) from None
        pieces = self.pieces(multiplier, start_arc, entry, end_arc, exit_, excursions, finish, rides)
        return _Path(multiplier, tuple(pieces))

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
        except _OutOfRangeError:
            slower = problem.boundary.end_speed_mps < cruise[-1]
            if slower and problem.rider.has_brakes and self.arc(False, 0.0).stop_reason == "floor":
                try:
                    finish = braked_finish(
                        problem, multiplier, lambda x: self.cruise_at(x, multiplier), entry, self.finish_guess
                    )
                except MissedError as missed:
                    raise _OutOfRangeError("fast", str(missed)) from None
                self.finish_guess = finish.exit_m
                return None, finish.exit_m, False, finish
            arc = self.arc(False, 1.0)
            if slower or arc.stop_reason != "floor":
                raise
            return arc, problem.course.end_m, True, None
        return end_arc, exit_, False, None

    def sections(self, cruise: FloatArray, multiplier: float, entry: float, exit_: float) -> list[Section]:
        """Runs of grid nodes on the cruise span where holding the cruise needs ``eta`` outside [0, 1]."""
        inside = (self.grid > entry) & (self.grid < exit_)
        _, setting = self.setting_on_cruise(self.grid, cruise, multiplier)
        kind = np.where(setting > 1.0 + _SETTING_SLACK, 1, np.where(setting < -_SETTING_SLACK, -1, 0)) * inside
        sections: list[Section] = []
        i = 0
        while i < kind.size:
            if kind[i] == 0:
                i += 1
                continue
            j = i
            while j + 1 < kind.size and kind[j + 1] == kind[i]:
                j += 1
            sections.append(Section(float(self.grid[i]), float(self.grid[j]), 1.0 if kind[i] > 0 else 0.0))
            i = j + 1
        return sections

    def pieces(
        self,
        multiplier: float,
        start_arc: BoundaryArc | None,
        entry: float,
        end_arc: BoundaryArc | None,
        exit_: float,
        excursions: Excursions,
        finish: BrakedFinish | None = None,
        rides: list[LimitRide] | None = None,
    ) -> list[_Piece]:
        """The pieces of the path from A to B in order: cruise between the excursions and the limit zones."""
        course = self.problem.course
        pieces: list[_Piece] = []
        position = course.start_m
        if start_arc is not None and not excursions.from_start:
            pieces.append(self.arc_piece(start_arc, course.start_m, entry))
            position = entry
        detours = [(e.entry_m, e.exit_m, self.excursion_pieces(e)) for e in excursions.found]
        detours += [(r.start_m, r.end_m, self.limit_pieces(r)) for r in rides or []]
        for start, end, detour in sorted(detours, key=lambda d: d[0]):
            if start > position:
                pieces.append(self.cruise_piece(multiplier, position, start))
            pieces.extend(detour)
            position = end
        if not excursions.to_finish:
            pieces.append(self.cruise_piece(multiplier, position, exit_))
            if end_arc is not None:
                pieces.append(self.arc_piece(end_arc, exit_, course.end_m))
            if finish is not None:
                pieces.extend(self.finish_pieces(finish))
        return pieces

    def finish_pieces(self, finish: BrakedFinish) -> list[_Piece]:
        """The coasting and braking arcs into B as pieces."""
        pieces = []
        for arc in finish.arcs:
            if arc.end_m - arc.start_m <= _NODE_GAP_M:
                continue
            x = self.nodes(arc.start_m, arc.end_m, arc.steps_m)
            state = finish.state(x)
            state[1:] -= state[1:, :1]
            braking = arc.brake_force_n > 0.0
            brake = np.full(x.shape, arc.brake_force_n) if braking else None
            pieces.append(_Piece("brake" if braking else "coast", x, state, np.zeros(x.shape), brake_force_n=brake))
        return pieces

    def limit_pieces(self, ride: LimitRide) -> list[_Piece]:
        """The approach, the limit phase (held by eq. 8's power setting or brake force) and full power back."""
        problem = self.problem
        pieces = [] if ride.approach is None else self.finish_pieces(ride.approach)
        zone = ride.zone
        x = self.nodes(zone.entry_m, zone.exit_m, ride.limit_steps_m)
        _, setting, brake = hold_controls(problem, x)
        braking = bool(brake.max() > 0.0)

        def held_setting(s: float) -> float:
            return min(hold_controls_at(problem, s)[0], 1.0)

        def held_brake(s: float) -> float:
            return hold_controls_at(problem, s)[1]

        state = ride.limit_state(problem, x)
        brakes = (brake, held_brake) if braking else (None, None)
        pieces.append(_Piece("limit", x, state, np.minimum(setting, 1.0), held_setting, *brakes))
        if ride.recovery is not None:
            x = self.nodes(zone.exit_m, ride.end_m, ride.recovery_steps_m)
            pieces.append(_Piece("max-power", x, ride.recovery_state(x), np.ones(x.shape)))
        return pieces

    def nodes(self, a: float, b: float, steps: FloatArray) -> FloatArray:
        """Grid nodes and integrator steps strictly between ``a`` and ``b``, with both ends [m]."""
        candidates = np.concatenate((self.grid, steps))
        inner = candidates[(candidates > a + _NODE_GAP_M) & (candidates < b - _NODE_GAP_M)]
        nodes = np.unique(np.concatenate(([a], inner, [b])))
        return nodes[np.concatenate(([True], np.diff(nodes) > _NODE_GAP_M))]

    def arc_piece(self, arc: BoundaryArc, a: float, b: float) -> _Piece:
        """A boundary arc between ``a`` and ``b`` [m] as a piece."""
        x = self.nodes(a, b, arc.steps_m)
        state = arc.state(x)
        state[1:] -= state[1:, :1]
        return _Piece(_arc_kind(arc.power_setting), x, state, np.full(x.shape, arc.power_setting))

    def excursion_pieces(self, excursion: Excursion) -> list[_Piece]:
        """The bang arcs of an excursion as pieces, one per run of the same power setting."""
        pieces = []
        runs: list[list[Arc]] = []
        for arc in excursion.arcs:
            if runs and runs[-1][-1].power_setting == arc.power_setting:
                runs[-1].append(arc)
            else:
                runs.append([arc])
        for run in runs:
            a, b = run[0].start_m, run[-1].end_m
            if b - a <= _NODE_GAP_M:
                continue
            x = self.nodes(a, b, np.concatenate([arc.steps_m for arc in run]))
            state = excursion.state(x)[:5]
            state[1:] -= state[1:, :1]
            setting = run[0].power_setting
            pieces.append(_Piece(_arc_kind(setting), x, state, np.full(x.shape, setting)))
        return pieces

    def cruise_piece(self, multiplier: float, a: float, b: float) -> _Piece:
        """The cruise arc between ``a`` and ``b`` [m] as a piece (eqs. 12-14 on the singular arc).

        Time and the work against drag and rolling resistance are integrated by
        three-point Gauss-Legendre quadrature between consecutive nodes, where ``V``
        and the inputs are smooth (the grid's nodes and the law's knots are nodes).
        """
        problem = self.problem
        knots = np.empty(0) if problem.is_uniform else self.cruise_law(multiplier).knots_between(a, b)
        x = self.nodes(a, b, knots)  # the law's knots resolve V where it changes faster than the grid
        v = self._cruise_nodes(x, multiplier)
        _, setting = self.setting_on_cruise(x, v, multiplier)
        self._check_setting(x, setting)
        elapsed, drag_work, rolling_work = self._cruise_integrals(x, multiplier)
        m = problem.rider.mass_kg
        elevation = problem.course.elevation_m(x)
        climb = m * problem.gravity_mps2 * (elevation - elevation[0])
        energy = drag_work + rolling_work + climb + 0.5 * m * (v**2 - v[0] ** 2)
        state = np.vstack([v, elapsed, energy, drag_work, rolling_work])
        return _Piece("cruise", x, state, np.clip(setting, 0.0, 1.0), self.cruise_setting_function(multiplier))

    def _cruise_integrals(self, x: FloatArray, multiplier: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Time [s], work against drag [J] and against rolling resistance [J] along the cruise from ``x[0]``."""
        h = np.diff(x)
        points = (x[:-1, None] + h[:, None] * _GAUSS_POINTS[None, :]).ravel()
        v = self._cruise_nodes(points, multiplier)
        drag, rolling, _ = self.problem.forces(self.problem.inputs(points), v)
        totals = []
        for integrand in (1.0 / v, drag, rolling):
            per_interval = h * (integrand.reshape(h.size, _GAUSS_POINTS.size) @ _GAUSS_WEIGHTS)
            totals.append(np.concatenate(([0.0], np.cumsum(per_interval))))
        return totals[0], totals[1], totals[2]

    def cruise_setting_function(self, multiplier: float) -> Callable[[float], float]:
        """The control law that holds the cruise arc, ``x -> eta`` (eq. 8 solved for ``eta``)."""
        problem = self.problem
        if problem.is_uniform:  # V constant: eta = V R(x, V) / N(V)
            speed = self.cruise_at(problem.course.start_m, multiplier)
            most = problem.rider.max_power_at(speed)

            def uniform(x: float) -> float:
                return min(max(speed * sum(problem.point_forces(x, speed)) / most, 0.0), 1.0)

            return uniform
        law = self.cruise_law(multiplier)
        mass = problem.rider.mass_kg

        def varying(x: float) -> float:  # eta = V (R(x, V) + m V V') / N(V) on the law's own V and V'
            speed, slope = law.speed_and_slope_at(x)
            power = speed * (sum(problem.point_forces(x, speed)) + mass * speed * slope)
            return min(max(power / problem.rider.max_power_at(speed), 0.0), 1.0)

        return varying

    def _cruise_nodes(self, x: FloatArray, multiplier: float) -> FloatArray:
        """The cruise speed at any nodes [m/s]."""
        if self.problem.is_uniform:
            return np.full(x.shape, self.cruise_at(float(x[0]), multiplier))
        return self.cruise_law(multiplier).speed(x)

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

        self.check_bounds()
        lowest, highest = np.log(self.multiplier_bounds())
        outcome: dict[str, _Path | _OutOfRangeError | None] = {"low": None, "high": None, "slow": None, "fast": None}

        def above(log_multiplier: float) -> bool:
            """Classify a multiplier: True if the root lies above it; records what was found."""
            try:
                path = self.path(float(np.exp(log_multiplier)))
            except _OutOfRangeError as out:
                if out.side == "fast" and outcome["fast"] is None and by_time:
                    self.check_fastest()
                outcome[out.side] = out
                return out.side == "slow"
            outcome["low" if needs_more(path) else "high"] = path
            return needs_more(path)

        lo, hi = self._bracket(above, lowest, highest)
        while hi - lo > _MULTIPLIER_RESOLUTION:
            low, high = outcome["low"], outcome["high"]
            if isinstance(low, _Path) and isinstance(high, _Path) and low.multiplier_w <= high.multiplier_w:
                return self._root(low, high, value, target)
            middle = 0.5 * (lo + hi)
            if above(middle):
                lo = middle
            else:
                hi = middle
        raise self._no_root(outcome, by_time)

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

        root = brentq(residual, np.log(low.multiplier_w), np.log(high.multiplier_w), xtol=1e-12, rtol=1e-12)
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


def beyond_exact(problem: Problem) -> list[str]:
    """What in a problem the exact engine does not model (empty when it applies)."""
    return [
        reason
        for applies, reason in (
            (problem.rider.has_w_prime, "does not model the critical-power rider (rider.critical_power_w, w_prime_j)"),
            (problem.objective.free_end_speed, "needs the finishing speed boundary.end_speed_mps"),
        )
        if applies
    ]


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
        :func:`~optivelo.ride.verify.verify_plan` before it is returned.

    Raises
    ------
    InfeasibleError
        The target time is shorter than the fastest possible ride, the energy is
        less than the least needed, or ``v_B`` cannot be reached; the message
        gives the limit.
    NotAdmissibleError
        The construction does not cover the case (see :func:`beyond_exact`, and
        steep stretches it cannot join to the start or finish arcs).
    """
    beyond = beyond_exact(problem)
    if beyond:
        raise NotAdmissibleError(f'the exact engine {" and ".join(beyond)}: use method = "collocation" (or "auto")')
    started = time.perf_counter()
    engine = _Miele(problem)
    path = engine.solve()
    _check_speed_limit(problem, path)
    plan = _plan(problem, engine, path, time.perf_counter() - started)
    report = verify_plan(plan)
    object.__setattr__(plan, "verification", report)
    plan.solver["seconds"] = time.perf_counter() - started
    return plan


def _segment(piece: _Piece) -> ProgramSegment:
    """The program of one piece: its power setting and brake force (the piece's own control laws where it has them)."""
    return ProgramSegment(
        piece.start_m,
        piece.end_m,
        piece.distance_m,
        piece.power_setting,
        piece.setting_function,
        piece.brake_force_n,
        piece.brake_function,
    )


def _check_speed_limit(problem: Problem, path: _Path) -> None:
    """Raise :class:`NotAdmissibleError` where the ride found exceeds the course's speed limit (eq. 29).

    The final guard: the limit phases (:mod:`optivelo.engines.exact.limits`) hold the limit where
    the cruise would exceed it, but the start and finish arcs and the excursions
    around steep sections know nothing of it.
    """
    limit = problem.course.speed_limit_mps
    if limit is None:
        return
    for piece in path.pieces:
        excess = piece.state[0] - limit(piece.distance_m)
        if excess.max() > _LIMIT_SLACK_MPS:
            i = int(np.argmax(excess))
            x = float(piece.distance_m[i])
            raise NotAdmissibleError(
                f"the exact ride reaches {format_speed(float(piece.state[0, i]))} at "
                f"{x:.0f} m, above the limit course.speed_limit_mps = {format_speed(float(limit.at(x)))}; the exact "
                "construction holds limits on the cruise only, away from the start and finish arcs and steep "
                'sections (method "collocation" or "auto" plans such courses)',
                x,
            )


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


def _arc_kind(power_setting: float) -> PhaseKind:
    return "max-power" if power_setting == 1.0 else "coast"


def _plan(problem: Problem, engine: _Miele, path: _Path, seconds: float) -> Plan:
    """Assemble the profile, phases and program of a path."""
    columns = []
    offset = np.zeros(5)
    for k, piece in enumerate(path.pieces):
        state = piece.state + np.append(0.0, offset[1:])[:, None]
        first = 0 if k == 0 else 1
        power = piece.power_setting * problem.rider.max_power(state[0])
        brake = np.zeros(piece.distance_m.shape) if piece.brake_force_n is None else piece.brake_force_n
        columns.append(np.vstack([piece.distance_m, state, power, piece.power_setting, brake])[:, first:])
        offset = state[:, -1]
    table = np.concatenate(columns, axis=1)
    phases = tuple(Phase(p.kind, p.start_m, p.end_m) for p in path.pieces)
    segments = tuple(_segment(p) for p in path.pieces)
    profile = profile_from_table(problem, table[:-1], table[-1])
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
        phases,
        profile,
        PowerProgram(segments),
        solver,
    )
