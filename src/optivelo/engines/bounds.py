r"""What no ride can beat: the bounds that prove a target infeasible, by their own construction.

The fastest ride from A is full power all the way (paper, Fig. 3: the upper
border of the admissible domain); solutions of the state equation (8) do not
cross, so no admissible ride is faster anywhere, arrives faster at B, or takes
less time. A target time shorter than that ride, or a finishing speed above the
speed it reaches at B, is infeasible whatever the engine -- a proof, not a
limit of a construction. An energy below :func:`least_energy_j` -- the work no
ride can do without, by the work-energy balance along the course -- is
infeasible in the same sense. :func:`check_proved_infeasible` decides both before
any engine runs, from the full-power ride integrated adaptively and compiled
(:func:`~optivelo.ride.fixed_laws.ride_fixed_law`; the least energy from the
fixed-step sweep), with a margin (:data:`PROOF_MARGIN`): within the margin the
engines decide, as they compute the same bound to their integrator's tolerance.

:func:`full_power_sweep` is a cheaper, fixed-step integration of the same ride
(or of a constant power), for guesses and the least energy's quadrature; it integrates ``u = v^3`` rather than ``v``:

.. math:: \frac{du}{dx} = \frac{3}{m}\left(\eta N(v) - R(x, v)\, v\right),

which is regular where the rider starts slowly (the state equation in ``v`` has
``1 / v``), by the classical Runge-Kutta rule on the course grid, graded from
A (:data:`FIRST_STEP_M`, growing by :data:`GROWTH`), the inputs evaluated at
the nodes and the middles of the intervals in one vectorised call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.errors import InfeasibleError
from optivelo.model.problem import Problem
from optivelo.ride.arcs import SPEED_CAP_MPS
from optivelo.ride.fixed_laws import FULL_POWER, FixedRide, ride_fixed_law
from optivelo.ride.simulate import LAUNCH_SPEED_MPS
from optivelo.units import format_duration, format_energy, format_speed

__all__ = [
    "FIRST_STEP_M",
    "GROWTH",
    "PROOF_MARGIN",
    "FullPowerSweep",
    "check_end_speed",
    "check_proved_infeasible",
    "full_power_sweep",
    "least_energy_j",
    "unreachable_end_speed",
]

PROOF_MARGIN = 2e-3
"""Relative margin by which a target must miss a bound to count as proved infeasible [-].

The full-power ride is integrated to 1e-11; the margin leaves the engines, which
compute the same bound to their own tolerance (the collocation mesh's error on a
10 m grid of a GPS course, like the fixed-step :func:`full_power_sweep`'s, is
below 1e-5), two orders of magnitude.
"""
FIRST_STEP_M = 0.05
"""Step of the sweep at A [m]."""
GROWTH = 1.15
"""Ratio of neighbouring steps of the sweep away from A [-]."""
MAX_STEP_M = 10.0
"""Largest step of the sweep [m]: a coarser course grid is split, so that a wall after a fast stretch is followed."""
_STALL_MPS = 0.5 * LAUNCH_SPEED_MPS
"""Below the floor (from a slow start), the sweep stops where the speed falls to this [m/s], as the launch does."""


@dataclass(frozen=True)
class FullPowerSweep:
    """The ride at full power from A, integrated by :func:`full_power_sweep`.

    Attributes
    ----------
    time_s : float
        Its time to B [s] (``inf`` if it stops).
    end_speed_mps : float
        Its speed at B [m/s] (0 if it stops).
    stopped_at_m : float or None
        Where its speed falls to the floor ``boundary.min_speed_mps`` [m], if it does.
    distance_m, speed_mps : ndarray
        The sweep's nodes [m] and its speed there [m/s], up to where it stops.
    """

    time_s: float
    end_speed_mps: float
    stopped_at_m: float | None
    distance_m: FloatArray
    speed_mps: FloatArray


def _sweep_mesh(problem: Problem) -> FloatArray:
    """The course grid [m], split to steps of at most :data:`MAX_STEP_M`, with nodes graded from A up to the step."""
    grid = problem.course.distance_m
    parts = np.maximum(np.ceil(np.diff(grid) / MAX_STEP_M - 1e-9), 1).astype(int)
    owner = np.repeat(np.arange(parts.size), parts)
    first = np.concatenate([[0], np.cumsum(parts)[:-1]])
    fraction = (np.arange(owner.size) - first[owner]) / parts[owner]
    x = np.concatenate([grid[:-1][owner] + fraction * np.diff(grid)[owner], grid[-1:]])
    step = float(np.min(np.diff(x)))
    marks = [float(x[0])]
    while marks[-1] - marks[0] < 20.0 * step and FIRST_STEP_M * GROWTH ** len(marks) < step:
        marks.append(marks[-1] + FIRST_STEP_M * GROWTH ** (len(marks) - 1))
    return np.unique(np.concatenate([np.array(marks), x]))


def full_power_sweep(problem: Problem, power_w: float | None = None) -> FullPowerSweep:
    """Integrate the full-power ride from ``v_A`` to B by a fixed-step Runge-Kutta rule in ``u = v^3``.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance, wind and ``v_A``; the objective is not used.
    power_w : float, optional
        A constant power [W] to ride instead of ``N(v)`` (a pacing baseline).

    Returns
    -------
    FullPowerSweep
        Its time and speed at B, or where it falls to the floor.
    """
    mesh = _sweep_mesh(problem)
    points = np.empty(2 * mesh.size - 1)
    points[0::2] = mesh
    points[1::2] = 0.5 * (mesh[1:] + mesh[:-1])
    inputs = problem.inputs(points)
    mass = problem.rider.mass_kg
    weight = (mass * problem.gravity_mps2 * inputs.grade).tolist()
    drag = np.broadcast_to(inputs.drag_coefficient_kg_per_m, points.shape).tolist()
    tail = np.broadcast_to(inputs.wind_tail_mps, points.shape).tolist()
    cross2 = (np.broadcast_to(inputs.wind_cross_mps, points.shape) ** 2).tolist()
    rolling = np.broadcast_to(inputs.rolling_force_n, points.shape).tolist()
    slope = np.broadcast_to(inputs.rolling_force_speed_slope_n_s_per_m, points.shape).tolist()
    power = problem.rider.max_power_at if power_w is None else (lambda speed: power_w)
    floor = problem.boundary.floor_mps

    def rate(k: int, u: float) -> float:
        v = max(u, 0.0) ** (1.0 / 3.0)
        relative = v - tail[k]
        resistance = drag[k] * (relative * relative + cross2[k]) ** 0.5 * relative + rolling[k] + slope[k] * v
        return 3.0 * (power(v) - (resistance + weight[k]) * v) / mass

    speed = problem.boundary.start_speed_mps
    u, elapsed = speed**3, 0.0
    speeds = [speed]
    steps = np.diff(mesh).tolist()
    for i, h in enumerate(steps):
        k = 2 * i
        k1 = rate(k, u)
        k2 = rate(k + 1, u + 0.5 * h * k1)
        k3 = rate(k + 1, u + 0.5 * h * k2)
        k4 = rate(k + 2, u + h * k3)
        u_next = u + h * (k1 + 2.0 * (k2 + k3) + k4) / 6.0
        middle = max(u + h * (5.0 * k1 + 4.0 * k2 - k3 + k4) / 24.0, 0.0) ** (1.0 / 3.0)
        ahead = max(u_next, 0.0) ** (1.0 / 3.0)
        behind = max(u, 0.0) ** (1.0 / 3.0)
        # a fall through the floor stops the ride; a standing start rises through it; a stop within the step too
        stopped = ahead <= 0.0 or (behind > 0.0 and middle <= 0.0)
        if stopped or (ahead < behind and (ahead <= floor < behind or ahead <= min(floor, _STALL_MPS))):
            return FullPowerSweep(np.inf, 0.0, float(mesh[i + 1]), mesh[: i + 1], np.array(speeds))
        speeds.append(ahead)
        # Simpson's rule for the time; from standing the first interval as v ~ x^(1/3) gives (3/2) h / v(h).
        elapsed += 1.5 * h / ahead if behind <= 0.0 else h * (1.0 / behind + 4.0 / middle + 1.0 / ahead) / 6.0
        u = u_next
    return FullPowerSweep(elapsed, u ** (1.0 / 3.0), None, mesh, np.array(speeds))


def check_proved_infeasible(problem: Problem) -> None:
    """Refuse a target that no ride meets, by the full-power ride from A.

    The ride is integrated adaptively (:func:`~optivelo.ride.fixed_laws.ride_fixed_law`:
    compiled Dormand-Prince cells, within 1e-11; the same ride as
    :func:`~optivelo.engines.fastest.full_power_time_s`'s, so ridden once). Proved infeasible: any target
    where full power falls to the floor before B; with a margin of
    :data:`PROOF_MARGIN` over the ride's bound (within it the engines decide, to
    their own integrators' tolerance), a finishing speed ``v_B`` above the speed
    full power reaches at B, a time shorter than the full-power ride and an energy
    below :func:`least_energy_j` (from :func:`full_power_sweep`). Nothing else is
    decided here.

    Raises
    ------
    InfeasibleError
        Naming the key, the value and the bound (its ``limit``).
    """
    floor = problem.boundary.floor_mps
    ride = _full_power_ride(problem)
    if ride.reason == "floor":
        raise InfeasibleError(
            f"no ride reaches the finish: at full power from the start the speed falls to the floor "
            f"boundary.min_speed_mps = {floor:g} m/s ({format_speed(floor)}) at {ride.stop_m:.0f} m",
            limit=ride.stop_m,
        )
    if ride.reason == "cap":
        return  # faster than the model covers: no bound to give, the engines decide
    objective = problem.objective
    unreachable = unreachable_end_speed(problem, float(ride.states[0, -1]))
    if unreachable is not None:
        raise unreachable
    time_s = float(ride.states[1, -1])
    if objective.kind == "min-energy" and objective.target < time_s * (1.0 - PROOF_MARGIN):
        how = "full power all the way"
        if not objective.free_end_speed and not problem.rider.has_brakes:  # the paper's border: coast into v_B
            from optivelo.ride.domain import admissible_domain

            time_s, how = admissible_domain(problem).fastest_time_s(), "full power, then coasting into v_B"
        raise InfeasibleError(
            f"objective.time_s = {objective.target:g} s ({format_duration(objective.target)}) is shorter than the "
            f"fastest possible ride of this course, {how}: {time_s:.1f} s ({format_duration(time_s)})",
            limit=time_s,
        )
    if objective.kind == "min-time" and np.isfinite(objective.target):
        _check_least_energy(problem, full_power_sweep(problem))


def check_end_speed(problem: Problem) -> None:
    """Refuse ``v_B`` above the speed the full-power ride from A reaches at B (:func:`unreachable_end_speed`).

    The part of :func:`check_proved_infeasible` that needs nothing but that ride (kept for
    problems on the same course, rider, resistance and wind: a lookup once ridden); nothing
    is decided where the ride does not reach B.

    Raises
    ------
    InfeasibleError
        As :func:`check_proved_infeasible` does for ``v_B``.
    """
    ride = _full_power_ride(problem)
    unreachable = unreachable_end_speed(problem, float(ride.states[0, -1])) if ride.reason == "end" else None
    if unreachable is not None:
        raise unreachable


def _full_power_ride(problem: Problem) -> FixedRide:
    """The full-power ride from A, to B or to where it falls to the floor or passes the speed cap."""
    floor = problem.boundary.floor_mps
    return ride_fixed_law(problem, FULL_POWER, floor_mps=floor * (1.0 - 1e-9), cap_mps=SPEED_CAP_MPS)


def unreachable_end_speed(problem: Problem, reached_mps: float) -> InfeasibleError | None:
    """The refusal of a finishing speed above the speed full power from A reaches at B; ``None`` where none is due.

    Proved where ``v_B`` exceeds ``reached_mps`` by :data:`PROOF_MARGIN` (no ride is faster
    at B than full power from A); never for a free finish.

    Parameters
    ----------
    problem : Problem
        Its ``boundary.end_speed_mps`` and objective.
    reached_mps : float
        The speed of the full-power ride from A at B [m/s], integrated to within the margin.
    """
    end_speed = problem.boundary.end_speed_mps
    if problem.objective.free_end_speed or not end_speed > reached_mps * (1.0 + PROOF_MARGIN):
        return None
    return InfeasibleError(
        f"boundary.end_speed_mps = {end_speed:g} m/s ({format_speed(end_speed)}) cannot be reached: full power "
        f"from the start arrives at B at {reached_mps:.3f} m/s ({format_speed(reached_mps)})",
        limit=reached_mps,
    )


def least_energy_j(problem: Problem, sweep: FullPowerSweep) -> float | None:
    r"""A lower bound on the energy of every admissible ride from A to B [J]; ``None`` where none is proved here.

    The rider's work from ``a`` to ``b`` is, by the state equation (8) integrated
    along the course (the work-energy balance, eq. 12),

    .. math:: E(b) - E(a) = \tfrac12 m \left(v(b)^2 - v(a)^2\right) + \int_a^b (D + F)(s, v)\, ds
              + m g \left(h(b) - h(a)\right) + W_B(a, b),

    with ``W_B >= 0`` the work of the brakes. Drag and rolling resistance grow with
    the speed (``F_1 >= 0``), every ride keeps ``v >= v_min`` (0 from standing), and
    no ride is faster anywhere than full power from A (the sweep, with
    :data:`PROOF_MARGIN` on the speed), so ``E(b) - E(a) >= L(a, b)``: the same
    balance ridden at ``v_min``, arriving at ``v_min`` (at ``v_B`` at B, unless the finish is
    free: ``objective.free_end_speed`` leaves ``boundary.end_speed_mps`` a placeholder) and leaving
    ``a`` at the full-power speed (at ``v_A`` at A). The rider only gives work
    (``0 <= eta``), so ``E`` never falls, and over any pieces ``[a_k, b_k]`` of the
    course that do not overlap ``E_B >= sum_k max(L(a_k, b_k), 0)``: the bound is the
    largest such sum, found in one pass over the nodes (the best sum of pieces ending
    by each node, and the best start of a piece so far). Each climb counts what the
    descent before it cannot carry into it as speed; on a course without descents it
    is the balance from A to B.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance, wind and boundary speeds.
    sweep : FullPowerSweep
        The full-power ride from A (:func:`full_power_sweep`); its nodes are the quadrature's.

    Returns
    -------
    float or None
        The bound [J], by the trapezoidal rule on the sweep's nodes; ``None`` where
        full power stops before B or ``F_1 < 0`` somewhere.
    """
    x = sweep.distance_m
    if sweep.stopped_at_m is not None or x.size < 2:
        return None
    inputs = problem.inputs(x)
    if np.any(np.asarray(inputs.rolling_force_speed_slope_n_s_per_m) < 0.0):
        return None
    boundary, m = problem.boundary, problem.rider.mass_kg
    slowest = 0.0 if boundary.standing_start else boundary.floor_mps
    drag, rolling, _ = problem.forces(inputs, np.full(x.shape, slowest))
    resisting = drag + rolling
    worked = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(x) * (resisting[1:] + resisting[:-1]))])
    balance = worked + m * problem.gravity_mps2 * (inputs.elevation_m - inputs.elevation_m[0])
    arriving = np.full(x.shape, slowest)
    if not problem.objective.free_end_speed:  # a free finish's end_speed_mps is a placeholder: it arrives as slow
        arriving[-1] = boundary.end_speed_mps
    leaving = sweep.speed_mps * (1.0 + PROOF_MARGIN)
    leaving[0] = boundary.start_speed_mps
    ends = (balance + 0.5 * m * arriving**2).tolist()  # L(a, b) = ends[b] - starts[a]
    starts = (balance + 0.5 * m * leaving**2).tolist()
    return _most_work_of_pieces(ends, starts)


def _most_work_of_pieces(ends: list[float], starts: list[float]) -> float:
    """The largest ``sum_k max(ends[b_k] - starts[a_k], 0)`` over pieces ``a_k < b_k`` that do not overlap [J]."""
    best = 0.0  # the best sum of pieces that end by the node
    opening = -starts[0]  # the best sum before a piece plus minus its start, over the nodes so far
    for end, start in zip(ends[1:], starts[1:], strict=True):
        best = max(best, opening + end)
        opening = max(opening, best - start)
    return best


def _check_least_energy(problem: Problem, sweep: FullPowerSweep) -> None:
    """Raise :class:`InfeasibleError` for an energy below :func:`least_energy_j` (by :data:`PROOF_MARGIN`)."""
    least = least_energy_j(problem, sweep)
    energy = problem.objective.target
    if least is None or energy >= least * (1.0 - PROOF_MARGIN):
        return
    raise InfeasibleError(
        f"objective.energy_j = {energy:g} J ({format_energy(energy)}) is less than the least energy any ride "
        f"of this course needs: {least:.1f} J ({format_energy(least)}), the work against drag and rolling "
        "resistance at the floor speed, the climbs net of what the descents give back, and the kinetic energy "
        "gained",
        limit=least,
    )
