"""The candidate ride of one multiplier, assembled piece by piece from A to B.

Miele's family (:mod:`~optivelo.engines.exact.family`) finds, for a multiplier,
where the boundary arcs meet the cruise arc, the excursions around steep sections
and the rides around speed limit zones; :class:`PathBuilder` turns them into
:class:`Piece` s, each with its nodes, its state ``(v, t, E, W_D, W_F)`` and its
controls, and :class:`CandidatePath` sums them. The cruise arc's time and work
are integrated here (eqs. 12-14 on the singular arc).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol, TypeVar

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.engines.exact.brakes import BrakedFinish
from optivelo.engines.exact.cruise_law import CruiseLaw
from optivelo.engines.exact.limits import LimitRide, hold_controls, hold_controls_at
from optivelo.engines.exact.roots import brentq
from optivelo.engines.exact.steep import Arc, Excursion, Excursions
from optivelo.model import dynamics
from optivelo.model.problem import CourseInputs, Problem
from optivelo.ride.arcs import BoundaryArc
from optivelo.ride.plan import PhaseKind
from optivelo.ride.simulate import ControlLaw

__all__ = [
    "SETTING_SLACK", "CandidatePath", "CruiseFamily", "OutOfRangeError", "PathBuilder", "Piece", "PieceEnd", "Side",
]

Side = Literal["fast", "slow"]
_P = TypeVar("_P")

SETTING_SLACK = 1e-9
"""Power settings within this of [0, 1] count as admissible and are clipped [-]."""
_BRAKE_PARTS = 32
"""Pieces of each interval on which the brakes' work on a cruise dip is integrated [-]."""
_DIP_SAMPLES = 8
"""Points per grid interval at which the cruise's thrust is sampled for a dip that needs braking [-]."""
_NODE_GAP_M = 1e-6
"""Grid nodes closer than this to a switching point are dropped [m]."""
_GAUSS_POINTS = 0.5 + 0.5 * np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
_GAUSS_WEIGHTS = np.array([5.0, 8.0, 5.0]) / 18.0
"""Three-point Gauss-Legendre quadrature on [0, 1]: points and weights [-]."""


class OutOfRangeError(Exception):
    """The cruise arc for this multiplier is not admissible, on the fast or the slow side."""

    def __init__(self, side: Side, reason: str, distance_m: float | None = None) -> None:
        self.side = side
        self.reason = reason
        self.distance_m = distance_m
        super().__init__(reason)


@dataclass(frozen=True)
class Piece:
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
        """Where the piece starts [m]."""
        return float(self.distance_m[0])

    @property
    def end_m(self) -> float:
        """Where the piece ends [m]."""
        return float(self.distance_m[-1])


@dataclass(frozen=True)
class PieceEnd:
    """What the multiplier search needs of a piece: its kind, its state at its end and its top speed.

    ``end`` is ``(v, t, E, W_D, W_F)`` at the piece's last node, ``t``, ``E``,
    ``W_D``, ``W_F`` from its start (``Piece.state[:, -1]``).
    """

    kind: PhaseKind
    end: FloatArray
    top_speed_mps: float

    @classmethod
    def of(cls, piece: Piece) -> PieceEnd:
        """The end of a piece built in full."""
        return cls(piece.kind, piece.state[:, -1], float(piece.state[0].max()))


class CandidatePath:
    """The candidate ride for one multiplier: its pieces from A to B.

    The multiplier search needs only each piece's end (:class:`PieceEnd`); the
    pieces themselves, with their nodes and controls, are built on first use
    (``build``), for the path that is kept.
    """

    def __init__(
        self, multiplier_w: float, ends: tuple[PieceEnd, ...], build: Callable[[], tuple[Piece, ...]]
    ) -> None:
        self.multiplier_w = multiplier_w
        self.ends = ends
        self._build = build
        self._pieces: tuple[Piece, ...] | None = None

    @property
    def pieces(self) -> tuple[Piece, ...]:
        """The pieces from A to B (built on first use)."""
        if self._pieces is None:
            self._pieces = self._build()
        return self._pieces

    @property
    def time_s(self) -> float:
        """Time from A to B [s]."""
        return float(sum(end.end[1] for end in self.ends))

    @property
    def energy_j(self) -> float:
        """The rider's external work from A to B [J]."""
        return float(sum(end.end[2] for end in self.ends))

    @property
    def top_cruise_speed_mps(self) -> float:
        """The highest cruise speed of the path [m/s]."""
        return max(end.top_speed_mps for end in self.ends if end.kind == "cruise")


class CruiseFamily(Protocol):
    """What :class:`PathBuilder` needs of Miele's family: the problem, the grid and the cruise arc."""

    problem: Problem
    grid: FloatArray
    inputs: CourseInputs

    def cruise_law(self, multiplier: float) -> CruiseLaw:
        """``V(x)`` for a multiplier [W] on a non-uniform course."""
        ...

    def cruise_at(self, distance_m: float, multiplier: float) -> float:
        """``V(x)`` [m/s] for a multiplier [W]."""
        ...

    def inputs_at(self, x: FloatArray) -> CourseInputs:
        """The model's inputs at sorted distances [m]."""
        ...

    def column_at(self, x: FloatArray, name: str) -> FloatArray:
        """One of the model's inputs at sorted distances [m]."""
        ...

    def columns_at(self, x: FloatArray, names: tuple[str, ...]) -> tuple[FloatArray, ...]:
        """Some of the model's inputs at sorted distances [m]."""
        ...

    def uniform_forces(self, speed_mps: float) -> tuple[float, float]:
        """Drag and rolling resistance [N] at a speed on a uniform problem."""
        ...

    def setting_on_cruise(
        self, x: FloatArray, v: FloatArray, multiplier: float, inputs: CourseInputs | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Power [W] and power setting [-] that hold the cruise arc."""
        ...

    def uniform_setting(self, v: FloatArray, grade: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Power [W] and power setting [-] that hold the cruise on a uniform problem, from ``V`` [m/s] and the grade."""
        ...

    def holds_on_grid(self, speed_mps: float) -> bool:
        """On a uniform problem, whether a cruise at this speed [m/s] needs ``eta`` in [0, 1] at every grid node."""
        ...

    def uniform_max_power(self, speed_mps: float) -> float:
        """``N(V)`` [W] at a cruise speed [m/s] (a uniform problem's)."""
        ...


class PathBuilder:
    """The pieces of a candidate path, from the arcs Miele's family found for one multiplier."""

    def __init__(self, family: CruiseFamily) -> None:
        self.family = family
        self.problem = family.problem
        self.grid = family.grid
        self._fine: tuple[FloatArray, CourseInputs] | None = None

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
    ) -> list[Piece]:
        """The pieces of the path from A to B in order: cruise between the excursions and the limit zones."""
        return self._assemble(
            self.arc_piece, self.cruise_piece, list, multiplier, start_arc, entry, end_arc, exit_, excursions, finish,
            rides,
        )  # fmt: skip

    def ends(
        self,
        multiplier: float,
        start_arc: BoundaryArc | None,
        entry: float,
        end_arc: BoundaryArc | None,
        exit_: float,
        excursions: Excursions,
        finish: BrakedFinish | None = None,
        rides: list[LimitRide] | None = None,
    ) -> list[PieceEnd]:
        """The ends of :meth:`pieces`, equal to theirs; the boundary arcs' and a uniform cruise's without their nodes.

        Raises as :meth:`pieces` does (a cruise that needs ``eta`` outside [0, 1]).
        """

        def convert(pieces: list[Piece]) -> list[PieceEnd]:
            return [PieceEnd.of(piece) for piece in pieces]

        return self._assemble(
            self.arc_end, self.cruise_end, convert, multiplier, start_arc, entry, end_arc, exit_, excursions, finish,
            rides,
        )  # fmt: skip

    def _assemble(
        self,
        arc: Callable[[BoundaryArc, float, float], _P],
        cruise: Callable[[float, float, float], _P],
        convert: Callable[[list[Piece]], list[_P]],
        multiplier: float,
        start_arc: BoundaryArc | None,
        entry: float,
        end_arc: BoundaryArc | None,
        exit_: float,
        excursions: Excursions,
        finish: BrakedFinish | None,
        rides: list[LimitRide] | None,
    ) -> list[_P]:
        """The path's pieces in order, each made by ``arc``, ``cruise`` or (the others, built in full) ``convert``."""
        course = self.problem.course
        pieces: list[_P] = []
        position = course.start_m
        if start_arc is not None and not excursions.from_start:
            pieces.append(arc(start_arc, course.start_m, entry))
            position = entry
        detours: list[tuple[float, float, Excursion | LimitRide]] = [(e.entry_m, e.exit_m, e) for e in excursions.found]
        detours += [(r.start_m, r.end_m, r) for r in rides or []]
        for start, end, detour in sorted(detours, key=lambda d: d[0]):
            if start > position:
                pieces.append(cruise(multiplier, position, start))
            built = self.excursion_pieces(detour) if isinstance(detour, Excursion) else self.limit_pieces(detour)
            pieces.extend(convert(built))
            position = end
        if not excursions.to_finish:
            pieces.append(cruise(multiplier, position, exit_))
            if end_arc is not None:
                pieces.append(arc(end_arc, exit_, course.end_m))
            if finish is not None:
                pieces.extend(convert(self.finish_pieces(finish)))
        return pieces

    def arc_end(self, arc: BoundaryArc, a: float, b: float) -> PieceEnd:
        """:meth:`arc_piece`'s end, from the arc's state at ``a`` and ``b`` alone."""
        if b - a <= 2.0 * _NODE_GAP_M:  # the nodes are then not simply a and b
            return PieceEnd.of(self.arc_piece(arc, a, b))
        state = arc.state(np.array([a, b]))
        state[1:] -= state[1:, :1]
        return PieceEnd(_arc_kind(arc.power_setting), state[:, -1], float(state[0].max()))

    def cruise_end(self, multiplier: float, a: float, b: float) -> PieceEnd:
        """:meth:`cruise_piece`'s end; in closed form on a uniform problem (``x / V``, ``D x``, ``F x``, the climb).

        The power setting is checked at the grid's nodes between ``a`` and ``b`` and at
        both ends, as :meth:`cruise_piece` checks it at its nodes; where it is out of
        range, :meth:`cruise_piece` raises.
        """
        problem = self.problem
        if not problem.is_uniform or b - a <= 2.0 * _NODE_GAP_M or self._braked_dips(multiplier, a, b).size:
            return PieceEnd.of(self.cruise_piece(multiplier, a, b))
        speed = self.family.cruise_at(a, multiplier)
        drag, rolling = self.family.uniform_forces(speed)
        ends = np.array([a, b])
        grade, elevation = self.family.columns_at(ends, ("grade", "elevation_m"))
        first = int(np.searchsorted(self.grid, a + _NODE_GAP_M, side="right"))
        last = int(np.searchsorted(self.grid, b - _NODE_GAP_M, side="left"))
        m, g = problem.rider.mass_kg, problem.gravity_mps2
        most = self.family.uniform_max_power(speed)
        inner = np.empty(0) if self.family.holds_on_grid(speed) else self.family.inputs.grade[first:max(first, last)]
        for grades in (grade, inner):
            if grades.size:
                setting = speed * (drag + rolling + dynamics.weight_component_n(m, g, grades)) / most
                if setting.max() > 1.0 + SETTING_SLACK or setting.min() < -SETTING_SLACK:
                    return PieceEnd.of(self.cruise_piece(multiplier, a, b))  # raises, naming where
        covered = b - a
        drag_work, rolling_work = covered * drag, covered * rolling
        climb = m * g * (elevation[1] - elevation[0])
        energy = drag_work + rolling_work + climb + 0.5 * m * (speed**2 - speed**2)
        return PieceEnd("cruise", np.array([speed, covered / speed, energy, drag_work, rolling_work]), speed)

    def finish_pieces(self, finish: BrakedFinish) -> list[Piece]:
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
            pieces.append(Piece("brake" if braking else "coast", x, state, np.zeros(x.shape), brake_force_n=brake))
        return pieces

    def limit_pieces(self, ride: LimitRide) -> list[Piece]:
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

        def held_settings(s: FloatArray) -> FloatArray:
            return np.minimum(hold_controls(problem, s)[1], 1.0)

        def held_brakes(s: FloatArray) -> FloatArray:
            return hold_controls(problem, s)[2]

        state = ride.limit_state(problem, x)
        brakes = (brake, ControlLaw(held_brake, held_brakes)) if braking else (None, None)
        held = ControlLaw(held_setting, held_settings)
        pieces.append(Piece("limit", x, state, np.minimum(setting, 1.0), held, *brakes))
        if ride.recovery is not None:
            x = self.nodes(zone.exit_m, ride.end_m, ride.recovery_steps_m)
            back = ride.recovery_setting
            pieces.append(Piece(_arc_kind(back), x, ride.recovery_state(x), np.full(x.shape, back)))
        return pieces

    def nodes(self, a: float, b: float, steps: FloatArray) -> FloatArray:
        """Grid nodes and integrator steps strictly between ``a`` and ``b``, with both ends [m]."""
        first = int(np.searchsorted(self.grid, a + _NODE_GAP_M, side="right"))
        last = int(np.searchsorted(self.grid, b - _NODE_GAP_M, side="left"))
        if steps.size == 0 and b - a > 2.0 * _NODE_GAP_M:  # the grid's nodes alone, sorted already
            return np.concatenate(([a], self.grid[first:max(first, last)], [b]))
        candidates = np.concatenate((self.grid[first:max(first, last)], steps))
        inner = candidates[(candidates > a + _NODE_GAP_M) & (candidates < b - _NODE_GAP_M)]
        nodes = np.sort(np.concatenate(([a], inner, [b])))
        return nodes[np.concatenate(([True], np.diff(nodes) > _NODE_GAP_M))]  # a repeated node too: its gap is 0

    def arc_piece(self, arc: BoundaryArc, a: float, b: float) -> Piece:
        """A boundary arc between ``a`` and ``b`` [m] as a piece."""
        x = self.nodes(a, b, arc.steps_m)
        state = arc.state(x)
        state[1:] -= state[1:, :1]
        return Piece(_arc_kind(arc.power_setting), x, state, np.full(x.shape, arc.power_setting))

    def excursion_pieces(self, excursion: Excursion) -> list[Piece]:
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
            pieces.append(Piece(_arc_kind(setting), x, state, np.full(x.shape, setting)))
        return pieces

    def cruise_piece(self, multiplier: float, a: float, b: float) -> Piece:
        """The cruise arc between ``a`` and ``b`` [m] as a piece (eqs. 12-14 on the singular arc).

        Time and the work against drag and rolling resistance are integrated by
        three-point Gauss-Legendre quadrature between consecutive nodes, where ``V``
        and the inputs are smooth (the grid's nodes and the law's knots are nodes).
        """
        problem = self.problem
        knots = np.empty(0) if problem.is_uniform else self.family.cruise_law(multiplier).knots_between(a, b)
        law = self.cruise_setting_function(multiplier)
        dips = self._braked_dips(multiplier, a, b)
        x = self.nodes(a, b, np.concatenate((knots, dips)))  # the law's knots resolve V where it changes fast
        v = self._cruise_nodes(x, multiplier)
        if problem.is_uniform:  # the grade and the elevation alone vary: those columns, not all the inputs
            grade, elevation = self.family.columns_at(x, ("grade", "elevation_m"))
            _, setting = self.family.uniform_setting(v, grade)
            elapsed, drag_work, rolling_work = self._uniform_cruise_integrals(x, float(v[0]))
        else:
            inputs = self.family.inputs_at(x)
            _, setting = self.family.setting_on_cruise(x, v, multiplier, inputs)
            elapsed, drag_work, rolling_work = self._cruise_integrals(x, multiplier)
            elevation = inputs.elevation_m
        self._check_setting(x, setting if dips.size == 0 else np.maximum(setting, 0.0))
        m = problem.rider.mass_kg
        climb = m * problem.gravity_mps2 * (elevation - elevation[0])
        energy = drag_work + rolling_work + climb + 0.5 * m * (v**2 - v[0] ** 2)
        if dips.size == 0:
            return Piece("cruise", x, np.vstack([v, elapsed, energy, drag_work, rolling_work]),
                         np.clip(setting, 0.0, 1.0), law)
        brake_law = self.cruise_brake_function(multiplier)
        brake = brake_law.array(x)
        energy = energy + _brake_work(x, brake_law.array)  # the rider does no negative work: E = int max(T, 0) dx
        return Piece("cruise", x, np.vstack([v, elapsed, energy, drag_work, rolling_work]),
                     np.clip(setting, 0.0, 1.0), law, brake, brake_law)

    def _braked_dips(self, multiplier: float, a: float, b: float) -> FloatArray:
        """Where the cruise needs braking between the grid's nodes (a dip shorter than a grid step) begins and ends [m].

        The steep sections are found at the grid's nodes; a descent steeper than the
        cruise can be held on without braking that lies between two nodes is held by
        the brakes (a rider without them keeps the clipped law, as before). The
        points where the thrust changes sign become nodes of the piece, so that the
        brakes' work is integrated on pieces of one sign. Empty where there is none.
        """
        if not self.problem.rider.has_brakes or b - a <= 2.0 * _NODE_GAP_M:
            return np.empty(0)
        samples, inputs = self._fine_samples()
        inner = slice(int(np.searchsorted(samples, a, side="right")), int(np.searchsorted(samples, b, side="left")))
        fine = np.concatenate(([a], samples[inner], [b]))
        ends = self.cruise_thrust(np.array([a, b]), multiplier)
        thrust = np.concatenate((ends[:1], self._thrust(samples[inner], _sliced(inputs, inner), multiplier), ends[1:]))
        negative = thrust < 0.0
        if not np.any(negative):
            return np.empty(0)
        changes = np.flatnonzero(negative[1:] != negative[:-1])

        def thrust_at(s: float) -> float:
            return float(self.cruise_thrust(np.array([s]), multiplier)[0])

        roots = [float(brentq(thrust_at, float(fine[k]), float(fine[k + 1]), xtol=1e-10, rtol=4 * np.finfo(float).eps))
                 for k in changes.tolist()]
        return np.asarray(roots, dtype=float)

    def cruise_thrust(self, x: FloatArray, multiplier: float) -> FloatArray:
        """``T = R(x, V) + m V V'`` [N] that holds the cruise at sorted ``x`` [m] (eq. 8; negative: braking)."""
        return self._thrust(x, self.problem.inputs(x), multiplier)

    def _thrust(self, x: FloatArray, inputs: CourseInputs, multiplier: float) -> FloatArray:
        problem = self.problem
        v = self._cruise_nodes(x, multiplier)
        slope = 0.0 if problem.is_uniform else self.family.cruise_law(multiplier).slope(x)
        return problem.resistance_n(inputs, v) + problem.rider.mass_kg * v * slope

    def _fine_samples(self) -> tuple[FloatArray, CourseInputs]:
        """:data:`_DIP_SAMPLES` points in each grid interval and the model's inputs there (computed once)."""
        if self._fine is None:
            grid = self.grid
            x = (grid[:-1, None] + np.diff(grid)[:, None] * (np.arange(_DIP_SAMPLES) / _DIP_SAMPLES)).ravel()
            x = np.append(x, grid[-1])
            self._fine = (x, self.problem.inputs(x))
        return self._fine

    def cruise_brake_function(self, multiplier: float) -> ControlLaw:
        """The brake force ``B = max(-T, 0)`` [N] that holds the cruise where it needs braking, ``x -> B``."""

        def brakes(x: FloatArray) -> FloatArray:
            return np.maximum(-self.cruise_thrust(np.atleast_1d(np.asarray(x, dtype=float)), multiplier), 0.0)

        return ControlLaw(lambda s: float(brakes(np.array([s]))[0]), brakes)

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

    def _uniform_cruise_integrals(self, x: FloatArray, speed: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """:meth:`_cruise_integrals` with ``V``, ``d``, ``F``, the wind constant: ``x / V``, ``D x``, ``F x``."""
        covered = x - x[0]
        drag, rolling = self.family.uniform_forces(speed)
        return covered / speed, covered * drag, covered * rolling

    def cruise_setting_function(self, multiplier: float) -> ControlLaw:
        """The control law that holds the cruise arc, ``x -> eta`` (eq. 8 solved for ``eta``), on points and arrays."""
        problem = self.problem
        if problem.is_uniform:  # V constant: eta = V R(x, V) / N(V)
            speed = self.family.cruise_at(problem.course.start_m, multiplier)
            most = problem.rider.max_power_at(speed)

            def uniform(x: float) -> float:
                return min(max(speed * sum(problem.point_forces(x, speed)) / most, 0.0), 1.0)

            level = sum(self.family.uniform_forces(speed))  # D + F, the same all along: R(x, V) = D + F + m g h'(x)
            mass = problem.rider.mass_kg

            def of_weight(weight_n: FloatArray) -> FloatArray:
                return np.clip(speed * (level + weight_n) / most, 0.0, 1.0)

            def uniform_array(x: FloatArray) -> FloatArray:
                return of_weight(dynamics.weight_component_n(mass, problem.gravity_mps2, problem.course.grade(x)))

            return ControlLaw(uniform, uniform_array, of_weight)
        law = self.family.cruise_law(multiplier)
        mass = problem.rider.mass_kg

        def varying(x: float) -> float:  # eta = V (R(x, V) + m V V') / N(V) on the law's own V and V'
            speed, slope = law.speed_and_slope_at(x)
            power = speed * (sum(problem.point_forces(x, speed)) + mass * speed * slope)
            return min(max(power / problem.rider.max_power_at(speed), 0.0), 1.0)

        def varying_array(x: FloatArray) -> FloatArray:
            speed, slope = law.speed(x), law.slope(x)
            power = speed * (problem.resistance_n(problem.inputs(x), speed) + mass * speed * slope)
            return np.clip(power / problem.rider.max_power(speed), 0.0, 1.0)

        return ControlLaw(varying, varying_array)

    def _cruise_nodes(self, x: FloatArray, multiplier: float) -> FloatArray:
        """The cruise speed at any nodes [m/s] (none: a cruise shorter than the grid's fine samples)."""
        if self.problem.is_uniform and x.size:
            return np.full(x.shape, self.family.cruise_at(float(x[0]), multiplier))
        return self.family.cruise_law(multiplier).speed(x)

    def _check_setting(self, x: FloatArray, setting: FloatArray) -> None:
        if setting.max() > 1.0 + SETTING_SLACK:
            grade = self.problem.course.grade(x)
            i = int(np.argmax(setting))
            raise OutOfRangeError(
                "fast",
                f"holding the cruise speed at {x[i]:.0f} m (grade {100 * grade[i]:.1f} %) needs "
                f"eta = {setting[i]:.3f} > 1, more than the rider's maximal power",
                float(x[i]),
            )
        if setting.min() < -SETTING_SLACK:
            grade = self.problem.course.grade(x)
            i = int(np.argmin(setting))
            raise OutOfRangeError(
                "slow",
                f"holding the cruise speed at {x[i]:.0f} m (grade {100 * grade[i]:.1f} %) needs "
                f"eta = {setting[i]:.3f} < 0, i.e. braking",
                float(x[i]),
            )



def _sliced(inputs: CourseInputs, part: slice) -> CourseInputs:
    """The inputs at a run of their points."""
    return CourseInputs(**{
        name: column[part] if isinstance(column, np.ndarray) and column.ndim else column
        for name, column in vars(inputs).items()
    })


def _brake_work(x: FloatArray, brakes: Callable[[FloatArray], FloatArray]) -> FloatArray:
    """``int_{x_0}^{x} B ds`` [J] at the nodes ``x`` [m], where ``B > 0`` only (the thrust's sign changes are nodes).

    Three-point Gauss-Legendre quadrature on :data:`_BRAKE_PARTS` equal pieces of each
    such interval: the inputs may have knots between the grid's nodes (a course's raw samples).
    """
    work = np.zeros(x.size - 1)
    on = np.flatnonzero(brakes(0.5 * (x[:-1] + x[1:])) > 0.0)
    if on.size:
        h = (x[on + 1] - x[on]) / _BRAKE_PARTS
        starts = (x[on, None] + h[:, None] * np.arange(_BRAKE_PARTS)[None, :]).ravel()
        widths = np.repeat(h, _BRAKE_PARTS)
        points = (starts[:, None] + widths[:, None] * _GAUSS_POINTS[None, :]).ravel()
        per_piece = widths * (brakes(points).reshape(widths.size, _GAUSS_POINTS.size) @ _GAUSS_WEIGHTS)
        work[on] = per_piece.reshape(on.size, _BRAKE_PARTS).sum(axis=1)
    return np.concatenate(([0.0], np.cumsum(work)))


def _arc_kind(power_setting: float) -> PhaseKind:
    return "max-power" if power_setting == 1.0 else "coast"

