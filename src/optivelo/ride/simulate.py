"""Forward simulation: integrate the state equation (8) for a given power program.

The state along the course is ``(v, t, E, W_D, W_F)``: speed, elapsed time
(eq. 11), the rider's external work (eq. 10), and the work done against drag and
against rolling resistance. Every engine's plan is re-simulated with
:func:`simulate` before it is returned (see :mod:`optivelo.ride.verify`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from typing import TYPE_CHECKING, TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.errors import InputError
from optivelo.model.fields import Field
from optivelo.model.problem import Problem

if TYPE_CHECKING:  # scipy.integrate (with scipy.special) takes a while to load: imported where it integrates
    from scipy.integrate import OdeSolution

__all__ = [
    "LAUNCH_SPEED_MPS",
    "ControlLaw",
    "DenseState",
    "PowerProgram",
    "ProgramSegment",
    "Trajectory",
    "evaluate_law",
    "integrate_state",
    "program_w_prime_balance",
    "simulate",
]

PowerLaw = Callable[[float, float], float]
"""``(x [m], v [m/s]) -> propulsive power [W]``."""
BrakeLaw = Callable[[float, float], float]
"""``(x [m], v [m/s]) -> brake force [N]``, at least 0."""
DenseState: TypeAlias = Callable[[ArrayLike], FloatArray]
"""The state as a function of distance: ``x [m] -> (v, t, E, W_D, W_F)`` (a dense output)."""

RELATIVE_TOLERANCE = 1e-11
ABSOLUTE_TOLERANCE = np.array([1e-11, 1e-9, 1e-6, 1e-6, 1e-6])
"""Integration tolerances for ``(v [m/s], t [s], E [J], W_D [J], W_F [J])``."""


def state_rate(problem: Problem, x: float, state: FloatArray, power_w: float, brake_n: float = 0.0) -> list[float]:
    """Derivative of ``(v, t, E, W_D, W_F)`` with respect to distance at one point (eqs. 8, 10, 11).

    ``brake_n`` is a brake force [N] (at least 0) on top of the resistance; the
    brakes' work is not the rider's, so it leaves ``E`` alone.
    """
    v = float(state[0])
    drag, rolling, weight = problem.point_forces(x, v)
    return [
        (power_w / v - drag - rolling - weight - brake_n) / (problem.rider.mass_kg * v),
        1.0 / v,
        power_w / v,
        drag,
        rolling,
    ]


def integrate_state(
    problem: Problem,
    start_m: float,
    end_m: float,
    initial_state: ArrayLike,
    power: PowerLaw,
    *,
    floor_mps: float = 0.0,
    cap_mps: float = np.inf,
    t_eval: FloatArray | None = None,
    rtol: float = RELATIVE_TOLERANCE,
    max_step_m: float = np.inf,
    brake: BrakeLaw | None = None,
) -> tuple[DenseState, float, str, FloatArray, FloatArray]:
    """Integrate the state from ``start_m`` to ``end_m`` [m] (either direction) under a power law.

    Forwards from a speed below :data:`LAUNCH_SPEED_MPS` -- from standing, ``v = 0`` --
    the start is integrated in time with ``v^2`` as the state (:class:`_Launch`),
    the rest in distance.

    Parameters
    ----------
    problem : Problem
        The model.
    start_m, end_m : float
        Interval of integration [m]; ``end_m < start_m`` integrates backwards.
    initial_state : array_like
        ``(v, t, E, W_D, W_F)`` at ``start_m``.
    power : callable
        ``(x, v) -> P`` [W].
    floor_mps, cap_mps : float
        Stop where the speed falls to ``floor_mps`` or rises to ``cap_mps`` [m/s]
        (a start below the floor rises through it: only a fall stops).
    t_eval : ndarray, optional
        Distances at which to report the state.
    rtol : float
        Relative tolerance of the integrator [-].
    max_step_m : float
        Longest step [m]; bounded where the state is reported between steps, so
        that the dense output is as accurate as the steps.
    brake : callable, optional
        ``(x, v) -> B`` [N], a brake force; none by default.

    Returns
    -------
    solution : OdeSolution or callable
        Dense output between ``start_m`` and the stop: ``x [m] -> (v, t, E, W_D, W_F)``.
    stop_m : float
        Where the integration stopped [m].
    reason : {"end", "floor", "cap"}
        Why it stopped.
    steps_m : ndarray
        The integrator's own step points [m].
    states : ndarray
        The state at ``t_eval`` (shape ``(5, n)``), empty without ``t_eval``.
    """

    def rate(x: float, state: FloatArray) -> list[float]:
        return state_rate(problem, x, state, power(x, state[0]))

    def braked_rate(x: float, state: FloatArray) -> list[float]:
        assert brake is not None
        return state_rate(problem, x, state, power(x, state[0]), brake(x, state[0]))

    state0 = np.asarray(initial_state, dtype=float)
    stall_mps = min(floor_mps, 0.5 * LAUNCH_SPEED_MPS)
    launch: _Launch | None = None
    if end_m > start_m and state0[0] < LAUNCH_SPEED_MPS:
        launch = _Launch(problem, start_m, end_m, state0, power, brake, stall_mps, rtol)
        if launch.reason != "launched":
            states = launch.states(t_eval[t_eval <= launch.stop_m]) if t_eval is not None else np.empty((5, 0))
            return launch, launch.stop_m, launch.reason, launch.steps_m, states
        start_m, state0 = launch.stop_m, launch(launch.stop_m)

    def below_floor(x: float, state: FloatArray) -> float:
        return float(state[0] - floor_mps)

    def stalls(x: float, state: FloatArray) -> float:
        return float(state[0] - stall_mps)

    def above_cap(x: float, state: FloatArray) -> float:
        return float(state[0] - cap_mps)

    # falling through the floor stops the ride; rising through it (from a standing start) does not
    for event, direction in ((below_floor, -1.0), (stalls, -1.0), (above_cap, 1.0)):
        event.terminal = True  # type: ignore[attr-defined]
        event.direction = direction  # type: ignore[attr-defined]
    later = None if t_eval is None or launch is None else t_eval[t_eval > start_m]
    from scipy.integrate import solve_ivp

    result = solve_ivp(
        rate if brake is None else braked_rate,
        (start_m, end_m),
        state0,
        method="DOP853",
        dense_output=True,
        events=(below_floor, stalls, above_cap),
        t_eval=t_eval if launch is None else later,
        rtol=rtol,
        atol=ABSOLUTE_TOLERANCE,
        max_step=max_step_m,
    )
    if result.status < 0:
        raise RuntimeError(f"integration of the state equation failed: {result.message}")
    reason, stop = "end", float(end_m)
    if result.status == 1:
        hit = [i for i, times in enumerate(result.t_events) if times.size]
        reason = "cap" if hit == [2] else "floor"
        stop = float(min(result.t_events[i][0] for i in hit))
    states = result.y if t_eval is not None else np.empty((5, 0))
    steps = np.asarray(result.sol.ts if result.sol is not None else result.t, dtype=float)
    if launch is None:
        return result.sol, stop, reason, steps, states
    assert t_eval is not None or states.size == 0
    early = launch.states(t_eval[t_eval <= start_m]) if t_eval is not None else np.empty((5, 0))
    joined = _Joined(launch, result.sol)
    return joined, stop, reason, np.concatenate((launch.steps_m[:-1], steps)), np.hstack((early, states))


LAUNCH_SPEED_MPS = 1.0
"""Below this speed [m/s] a forward integration runs in time (see :class:`_Launch`), above it in distance."""
LAUNCH_TIME_S = 3600.0
"""Longest launch integrated in time [s]."""
LAUNCH_TOLERANCE = np.array([1e-9, 1e-11, 1e-6, 1e-6, 1e-6])
"""Absolute tolerances of the launch's ``(x [m], v^2 [m^2/s^2], E [J], W_D [J], W_F [J])``."""


class _Launch:
    r"""The state from a standing (or very slow) start, integrated in time up to :data:`LAUNCH_SPEED_MPS`.

    In distance the state equation (8) has ``1/v`` in it: it is singular at
    ``v = 0``. In time, with ``u = v^2`` as the state,

    .. math:: \dot x = \sqrt u, \quad \dot u = \frac{2}{m} (P - R \sqrt u), \quad
       \dot E = P, \quad \dot W_D = D \sqrt u, \quad \dot W_F = F \sqrt u,

    every rate is finite at ``v = 0``; from standing at a power ``P``, ``v = (2 P t / m)^{1/2}``.
    Called with distances [m] it gives ``(v, t, E, W_D, W_F)`` there, like the
    dense output of an integration in distance.

    Attributes
    ----------
    stop_m : float
        Where it stopped [m].
    reason : {"launched", "end", "floor"}
        It reached :data:`LAUNCH_SPEED_MPS`, the end of the interval, or stalled
        (the speed fell back through ``stall_mps``, or did not reach it in
        :data:`LAUNCH_TIME_S`).
    steps_m : ndarray
        The distances of the integrator's steps [m].
    """

    def __init__(
        self,
        problem: Problem,
        start_m: float,
        end_m: float,
        state: FloatArray,
        power: PowerLaw,
        brake: BrakeLaw | None,
        stall_mps: float,
        rtol: float,
    ) -> None:
        mass = problem.rider.mass_kg

        def rate(t: float, y: FloatArray) -> list[float]:
            x, v = float(y[0]), math.sqrt(max(float(y[1]), 0.0))
            drag, rolling, weight = problem.point_forces(x, v)
            braking = 0.0 if brake is None else brake(x, v)
            p = power(x, v)
            return [v, 2.0 * (p - (drag + rolling + weight + braking) * v) / mass, p, drag * v, rolling * v]

        def launched(t: float, y: FloatArray) -> float:
            return float(y[1] - LAUNCH_SPEED_MPS**2)

        def at_end(t: float, y: FloatArray) -> float:
            return float(y[0] - end_m)

        def stalled(t: float, y: FloatArray) -> float:
            return float(y[1] - stall_mps**2)

        for event, direction in ((launched, 1.0), (at_end, 1.0), (stalled, -1.0)):
            event.terminal = True  # type: ignore[attr-defined]
            event.direction = direction  # type: ignore[attr-defined]
        t0 = float(state[1])
        y0 = np.array([start_m, float(state[0]) ** 2, state[2], state[3], state[4]], dtype=float)
        from scipy.integrate import solve_ivp

        result = solve_ivp(
            rate, (t0, t0 + LAUNCH_TIME_S), y0, method="DOP853", dense_output=True,
            events=(launched, at_end, stalled), rtol=rtol, atol=LAUNCH_TOLERANCE,
        )  # fmt: skip
        if result.status < 0 or result.sol is None:
            raise RuntimeError(f"integration of the start from standing failed: {result.message}")
        hit = [i for i, times in enumerate(result.t_events) if times.size]
        self._solution: OdeSolution = result.sol
        if hit:
            first = min(hit, key=lambda i: float(result.t_events[i][0]))
            self.reason = ("launched", "end", "floor")[first]
            self._t0, self._t1 = t0, float(result.t_events[first][0])
        else:  # no power at standing, or not enough to move off within the hour: the rider stays put
            self.reason = "floor"
            self._t0, self._t1 = t0, float(result.t[-1])
        self.stop_m = float(end_m) if self.reason == "end" else float(self._solution(self._t1)[0])
        self.start_m = float(start_m)
        self.steps_m = np.append(np.asarray(self._solution(result.sol.ts[:-1])[0], dtype=float), self.stop_m)

    def _time_at(self, distance_m: float) -> float:
        """The time at which the rider is at ``distance_m`` [m] (``x(t)`` increases)."""
        if distance_m <= self.start_m:
            return self._t0
        if distance_m >= self.stop_m:
            return self._t1
        from scipy.optimize import brentq

        return float(brentq(lambda t: float(self._solution(t)[0]) - distance_m, self._t0, self._t1, xtol=1e-13))

    def states(self, distance_m: ArrayLike) -> FloatArray:
        """``(v, t, E, W_D, W_F)`` at distances [m] within the launch, shape ``(5, n)``."""
        x = np.atleast_1d(np.asarray(distance_m, dtype=float))
        result = np.empty((5, x.size))
        for k, distance in enumerate(x):
            t = self._time_at(float(distance))
            y = np.asarray(self._solution(t), dtype=float)
            result[:, k] = [math.sqrt(max(float(y[1]), 0.0)), t, y[2], y[3], y[4]]
        return result

    def __call__(self, distance_m: ArrayLike) -> FloatArray:
        """The state at one distance (shape ``(5,)``) or at an array of them (``(5, n)``)."""
        states = self.states(distance_m)
        return states[:, 0] if np.ndim(distance_m) == 0 else states


class _Joined:
    """A launch in time followed by the integration in distance, called like a dense output."""

    def __init__(self, launch: _Launch, rest: OdeSolution) -> None:
        self._launch = launch
        self._rest = rest

    def __call__(self, distance_m: ArrayLike) -> FloatArray:
        x = np.atleast_1d(np.asarray(distance_m, dtype=float))
        early = x <= self._launch.stop_m
        result = np.empty((5, x.size))
        if np.any(early):
            result[:, early] = self._launch.states(x[early])
        if not np.all(early):
            result[:, ~early] = np.asarray(self._rest(x[~early]), dtype=float).reshape(5, -1)
        return result[:, 0] if np.ndim(distance_m) == 0 else result


@dataclass(frozen=True)
class ControlLaw:
    """A control law of distance, ``x [m] -> value``, on one point and on arrays.

    An engine that gives its own law to a :class:`ProgramSegment` (the power
    setting holding the cruise arc, the brake force holding a speed limit) gives it
    in both forms, so that the verification evaluates it on all its points at once.

    Parameters
    ----------
    point : callable
        ``x [m] -> value`` on a float.
    array : callable
        The same on a one-dimensional array of distances, elementwise.
    of_weight : callable, optional
        The same as a function of the weight's component along the route at the
        points, ``m g h'(x) [N] -> value``, elementwise, where the law depends on the
        distance through it alone (the cruise of a uniform problem): the
        verification, which evaluates ``m g h'(x)`` at its points for the state
        equation, then evaluates the law from it rather than the grade again.
    """

    point: Callable[[float], float]
    array: Callable[[FloatArray], FloatArray]
    of_weight: Callable[[FloatArray], FloatArray] | None = None

    def __call__(self, distance_m: float) -> float:
        """The value at one distance [m]."""
        return self.point(distance_m)


def evaluate_law(law: Callable[[float], float], distance_m: FloatArray) -> FloatArray:
    """A control law at an array of distances [m]: at once for a :class:`ControlLaw`, else point by point."""
    x = np.asarray(distance_m, dtype=float)
    if isinstance(law, ControlLaw):
        flat = x.ravel()
        return np.broadcast_to(np.asarray(law.array(flat), dtype=float), flat.shape).reshape(x.shape)
    return np.array([law(s) for s in x.ravel().tolist()], dtype=float).reshape(x.shape)


@dataclass(frozen=True)
class ProgramSegment:
    """One piece of a power program, between two points where the control may jump.

    Parameters
    ----------
    start_m, end_m : float
        Extent [m].
    distance_m : ndarray
        Nodes from ``start_m`` to ``end_m`` inclusive [m].
    power_setting : ndarray
        ``eta`` at the nodes [-], interpolated monotonically (PCHIP) in between,
        so that it never leaves the range of the samples.
    setting_function : callable, optional
        The engine's own control law ``x [m] -> eta`` on the segment, when it has
        one (the exact engine's cruise arc); the samples are then its values at the
        nodes, and the simulation follows the law itself.
    brake_force_n : ndarray, optional
        The brake force at the nodes [N], at least 0, interpolated like the
        setting; no braking when left out.
    brake_function : callable, optional
        The engine's own brake law ``x [m] -> B [N]`` (e.g. holding a speed limit
        on a descent), followed instead of the samples.
    """

    start_m: float
    end_m: float
    distance_m: FloatArray
    power_setting: FloatArray
    setting_function: Callable[[float], float] | None = field(default=None, compare=False, repr=False)
    brake_force_n: FloatArray | None = None
    brake_function: Callable[[float], float] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        x = np.asarray(self.distance_m, dtype=float)
        eta = np.asarray(self.power_setting, dtype=float)
        if x.ndim != 1 or x.size < 2 or x.shape != eta.shape or (x[1:] <= x[:-1]).any():  # not strictly increasing
            raise InputError("power_setting", "needs at least two samples on strictly increasing distances")
        if not (eta.min() >= 0.0 and eta.max() <= 1.0):  # NaN fails both, an infinity one
            raise InputError("power_setting", f"must lie in [0, 1], got values from {eta.min():g} to {eta.max():g}")
        if self.brake_force_n is not None:
            brake = np.asarray(self.brake_force_n, dtype=float)
            if brake.shape != x.shape or not np.all(np.isfinite(brake)) or brake.min() < 0.0:
                raise InputError("brake_force_n", "must be finite forces of at least 0 N, one at each node")

    @classmethod
    def per_interval(
        cls, distance_m: ArrayLike, power_setting: ArrayLike, brake_force_n: ArrayLike | None = None
    ) -> tuple[ProgramSegment, ...]:
        """One segment per interval of ``distance_m`` [m], at that interval's setting [-] (and brake force [N]).

        A control constant on each interval (a critical-power rider's collocation
        program, thousands of intervals): the samples are checked once on the whole
        arrays, as each segment would check its own, and the segments built without
        checking each again (8,350 segments: 0.6 s of checks, one by one).

        Raises
        ------
        InputError
            As a segment's own check: distances not strictly increasing, settings
            outside [0, 1], brake forces below 0 or not finite, or one value per
            interval missing.
        """
        x = np.asarray(distance_m, dtype=float)
        eta = np.asarray(power_setting, dtype=float)
        if x.ndim != 1 or x.size < 2 or eta.shape != (x.size - 1,) or (x[1:] <= x[:-1]).any():
            raise InputError("power_setting", "needs one value per interval of strictly increasing distances")
        if not (eta.min() >= 0.0 and eta.max() <= 1.0):  # NaN fails both, an infinity one
            raise InputError("power_setting", f"must lie in [0, 1], got values from {eta.min():g} to {eta.max():g}")
        brakes: FloatArray | None = None
        if brake_force_n is not None:
            brake = np.asarray(brake_force_n, dtype=float)
            if brake.shape != eta.shape or not np.all(np.isfinite(brake)) or brake.min() < 0.0:
                raise InputError("brake_force_n", "must be finite forces of at least 0 N, one on each interval")
            brakes = np.repeat(brake, 2).reshape(-1, 2)
        nodes = np.lib.stride_tricks.sliding_window_view(x, 2)  # x[k : k + 2], views
        settings = np.repeat(eta, 2).reshape(-1, 2)
        starts, ends = x[:-1].tolist(), x[1:].tolist()
        segments = []
        for k in range(eta.size):
            segment = object.__new__(cls)  # the fields as __init__ sets them; the check is the one above
            segment.__dict__.update(start_m=starts[k], end_m=ends[k], distance_m=nodes[k], power_setting=settings[k],
                                    setting_function=None, brake_force_n=None if brakes is None else brakes[k],
                                    brake_function=None)  # fmt: skip
            segments.append(segment)
        return tuple(segments)

    def setting(self) -> Callable[[float], float]:
        """``eta(x)`` on the segment."""
        if self.setting_function is not None:
            return self.setting_function
        return _interpolated(self.distance_m, self.power_setting)

    def brake(self) -> Callable[[float], float] | None:
        """``B(x)`` [N] on the segment, or ``None`` where it does not brake."""
        if self.brake_function is not None:
            return self.brake_function
        if self.brake_force_n is None or not np.any(np.asarray(self.brake_force_n) > 0.0):
            return None
        return _interpolated(self.distance_m, self.brake_force_n)


def _interpolated(distance_m: FloatArray, samples: FloatArray) -> Callable[[float], float]:
    """Samples on nodes as a function of distance: constant, or monotone cubic (PCHIP) between nodes."""
    values = np.asarray(samples, dtype=float)
    if np.all(values == values[0]):
        value = float(values[0])
        return lambda x: value
    return Field.from_samples(distance_m, values).at


@dataclass(frozen=True)
class PowerProgram:
    """A power-setting program ``eta(x)`` along the course, piece by piece.

    Parameters
    ----------
    segments : sequence of ProgramSegment
        Contiguous pieces from A to B.
    """

    segments: tuple[ProgramSegment, ...]

    @classmethod
    def from_samples(
        cls, distance_m: ArrayLike, power_setting: ArrayLike, breaks_m: Sequence[float] = ()
    ) -> PowerProgram:
        """A program from samples of ``eta`` [-], with optional jumps at ``breaks_m`` [m].

        A break must be a sample distance; the sample there belongs to both sides.
        """
        x = np.asarray(distance_m, dtype=float)
        eta = np.asarray(power_setting, dtype=float)
        cuts = [0, *[int(np.searchsorted(x, b)) for b in breaks_m], x.size - 1]
        segments = tuple(
            ProgramSegment(float(x[i]), float(x[j]), x[i : j + 1], eta[i : j + 1]) for i, j in pairwise(cuts) if j > i
        )
        return cls(segments)


@dataclass(frozen=True)
class Trajectory:
    """The state along the course from a forward simulation, at the program's nodes.

    Attributes
    ----------
    distance_m, speed_mps, time_s, energy_j, drag_work_j, rolling_work_j : ndarray
        Distance [m], speed [m/s], elapsed time [s], the rider's external work [J]
        and the work against drag and rolling resistance [J].
    stalled_at_m : float or None
        Where the rider came to a stop [m], if the program cannot carry them to B.
    """

    distance_m: FloatArray
    speed_mps: FloatArray
    time_s: FloatArray
    energy_j: FloatArray
    drag_work_j: FloatArray
    rolling_work_j: FloatArray
    stalled_at_m: float | None = None


REPORT_STEP_M = 200.0
"""Longest integration step of a simulation that reports the state at a program's nodes [m]."""
STALL_SPEED_MPS = 0.05
"""Below this speed [m/s] a simulated rider counts as stopped."""


def simulate(
    problem: Problem, program: PowerProgram, start_speed_mps: float | None = None, rtol: float = RELATIVE_TOLERANCE
) -> Trajectory:
    """Ride a power-setting program through the state equation (8).

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance and wind.
    program : PowerProgram
        ``eta(x)`` from A to B.
    start_speed_mps : float, optional
        ``v_A`` [m/s]; the problem's by default.
    rtol : float
        Relative tolerance of the integrator [-].

    Returns
    -------
    Trajectory
        The state at every node of the program (a stop ends it early).
    """
    speed = problem.boundary.start_speed_mps if start_speed_mps is None else start_speed_mps
    state = np.array([speed, 0.0, 0.0, 0.0, 0.0])
    pieces: list[FloatArray] = []
    nodes: list[FloatArray] = []
    for k, segment in enumerate(program.segments):
        eta = segment.setting()
        brake_law = segment.brake()

        def power(x: float, v: float, eta: Callable[[float], float] = eta) -> float:
            return eta(x) * problem.rider.max_power_at(v)

        def brake(x: float, v: float, law: Callable[[float], float] | None = brake_law) -> float:
            assert law is not None
            return law(x)

        x_eval = segment.distance_m if k == 0 else segment.distance_m[1:]
        _, stop, reason, _, states = integrate_state(
            problem,
            segment.start_m,
            segment.end_m,
            state,
            power,
            floor_mps=STALL_SPEED_MPS,
            t_eval=x_eval,
            rtol=rtol,
            max_step_m=REPORT_STEP_M,
            brake=None if brake_law is None else brake,
        )
        pieces.append(states)
        nodes.append(x_eval[: states.shape[1]])
        if reason != "end":
            return _trajectory(nodes, pieces, stalled_at_m=stop)
        state = states[:, -1]
    return _trajectory(nodes, pieces, stalled_at_m=None)


def _trajectory(nodes: list[FloatArray], pieces: list[FloatArray], stalled_at_m: float | None) -> Trajectory:
    speed, elapsed, energy, drag_work, rolling_work = np.concatenate(pieces, axis=1)
    return Trajectory(np.concatenate(nodes), speed, elapsed, energy, drag_work, rolling_work, stalled_at_m)


def program_w_prime_balance(
    problem: Problem, program: PowerProgram, time_s: FloatArray, speed_mps: FloatArray
) -> FloatArray:
    """The balance of W' [J] at the program's nodes, for a ride of the given times [s] and speeds [m/s] there.

    Skiba's equation is integrated segment by segment, with the power
    ``eta N(v)`` linear in time between nodes (:meth:`~optivelo.model.rider.Rider.w_prime_balance`),
    so that the power may jump where one segment meets the next.

    The segments' samples are joined into one ride, the node where two segments
    meet twice (a step of no time, over which the power jumps and the balance
    keeps its value), and integrated in one pass; the balance is the same to the
    bit as integrating segment by segment (a critical-power rider's program has a
    segment per interval: 7,500 calls on a 41 km course).
    """
    rider = problem.rider
    setting = np.concatenate([segment.power_setting for segment in program.segments])
    sizes = np.array([segment.distance_m.size for segment in program.segments])
    # the samples of segment i are nodes first_i .. first_i + size_i - 1, each segment starting where the last ended
    firsts = np.concatenate([[0], np.cumsum(sizes[:-1] - 1)])
    nodes = np.repeat(firsts - np.cumsum(np.concatenate([[0], sizes[:-1]])), sizes) + np.arange(setting.size)
    joined = rider.w_prime_balance(time_s[nodes], setting * rider.max_power(speed_mps[nodes]))
    balance = np.empty(time_s.shape)
    balance[nodes] = joined  # at a join the later sample (the next segment's first), the same value
    return balance
