"""The collocation mesh: graded towards A, B and the switching points, and repaired where the re-simulation departs."""

from __future__ import annotations

import math
from bisect import bisect_left

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.engines.collocation.options import ENERGY_RTOL, SPEED_TOLERANCE_MPS, TIME_RTOL
from optivelo.engines.collocation.transcription import Solution
from optivelo.model.fields import Field
from optivelo.model.problem import Problem
from optivelo.ride.plan import Plan
from optivelo.ride.resimulate import resimulate

_REPAIR_SHARE = 0.25
"""The share of each tolerance that the intervals left alone by a mesh repair may carry [-]."""
SWITCH_PARTS = 8
"""The most parts into which an interval is split where the ride of its control is missed [-]."""
HELD_SETTING_SLACK = 0.005
"""How far beyond [0, 1] the law that holds a cruise's speed may ask for inside an interval before it is split [-]."""
_STEEP_LIMIT_MPS2 = 1.0
"""A speed limit whose ``v_max^2 / 2`` changes faster than this along the course ramps steeply [m/s^2]
(see :func:`limit_ramp_ends`): faster than a rider brakes gently or speeds up at full power."""


def graded_mesh(
    start_m: float, end_m: float, clusters_m: FloatArray, first_step_m: float, growth: float, max_step_m: float
) -> FloatArray:
    """Nodes from ``start_m`` to ``end_m`` [m], graded towards the cluster points.

    The step at distance ``s`` from the nearest cluster point is about
    ``first_step_m + (growth - 1) s``, so that neighbouring steps grow by the ratio
    ``growth``, up to ``max_step_m``. The nodes are spread evenly in the
    fractional node count, so that the steps vary smoothly right up to ``end_m``.

    Parameters
    ----------
    start_m, end_m : float
        Ends of the mesh [m].
    clusters_m : ndarray
        Points to grade the mesh towards [m] (A, B and the switching points).
    first_step_m, max_step_m : float
        Smallest and largest step [m].
    growth : float
        Ratio of neighbouring steps [-].

    Examples
    --------
    >>> x = graded_mesh(0.0, 100.0, np.array([0.0, 100.0]), 1.0, 1.5, 10.0)
    >>> float(x[0]), float(x[-1]), round(float(x[1] - x[0]), 2), round(float(np.diff(x).max()), 2)
    (0.0, 100.0, 0.97, 9.73)
    """
    marks = [start_m]
    clusters = sorted(np.asarray(clusters_m, dtype=float).tolist())
    while marks[-1] < end_m:
        nearest = _distance_to_nearest(clusters, marks[-1])
        marks.append(marks[-1] + min(max_step_m, first_step_m + (growth - 1.0) * nearest))
    points = np.array(marks)
    count = points.size - 2 + (end_m - points[-2]) / (points[-1] - points[-2])
    points[-1] = end_m
    index = np.arange(points.size, dtype=float)
    index[-1] = count
    return np.interp(np.linspace(0.0, count, max(1, round(count)) + 1), index, points)


def _distance_to_nearest(sorted_points: list[float], at: float) -> float:
    """``min |p - at|`` over the sorted points [m], from the two that bracket ``at`` (found by bisection).

    The same float as the minimum over all of them: rounding keeps the order of
    the differences, so none beyond the neighbours is nearer. Infinite without points.
    """
    i = bisect_left(sorted_points, at)
    above = sorted_points[i] - at if i < len(sorted_points) else math.inf
    return min(above, at - sorted_points[i - 1]) if i > 0 else above


def aligned_mesh(
    grid_m: FloatArray, clusters_m: FloatArray, first_step_m: float, growth: float, max_step_m: float
) -> FloatArray:
    """The course grid [m], its intervals split evenly to at most ``max_step_m``, graded towards the cluster points.

    Every point of the course grid is a node, so that the course's data change
    only at nodes (the trapezoidal rule then sees every pitch of a real course).
    Near the cluster points (A, B, the ends of a speed limit's ramps) the nodes
    of :func:`graded_mesh` whose step is below half the grid's are added, less
    those closer than half their own step to a grid point (no slivers).

    Examples
    --------
    >>> x = aligned_mesh(np.linspace(0.0, 100.0, 11), np.array([0.0, 100.0]), 1.0, 1.5, 10.0)
    >>> round(float(x[1]), 2), bool(np.all(np.isin(np.linspace(0.0, 100.0, 11), x))), round(float(np.diff(x).max()), 2)
    (0.97, True, 10.0)
    """
    splits = np.maximum(np.ceil(np.diff(grid_m) / max_step_m - 1e-9), 1).astype(int)
    base = _split_evenly(grid_m, splits)
    graded = graded_mesh(float(grid_m[0]), float(grid_m[-1]), clusters_m, first_step_m, growth, max_step_m)
    local = np.minimum(np.diff(graded, prepend=-np.inf), np.diff(graded, append=np.inf))
    index = np.clip(np.searchsorted(base, graded), 1, base.size - 1)
    base_step = base[index] - base[index - 1]
    gap = np.minimum(np.abs(graded - base[index - 1]), np.abs(base[index] - graded))
    near = graded[(local < 0.5 * base_step) & (gap > 0.5 * local)]
    return np.unique(np.concatenate([base, near]))


def coarsened(mesh_m: FloatArray, factor: int) -> FloatArray:
    """``mesh_m`` [m] with every ``factor``-th node kept where it is uniform, all nodes kept where it is graded.

    A node is dropped where both its steps are within a tenth of the largest step and its
    index is not a multiple of ``factor`` (A, B and the graded nodes stay).

    Examples
    --------
    >>> x = coarsened(np.array([0.0, 1.0, 11.0, 21.0, 31.0, 41.0, 51.0, 52.0]), 2)
    >>> x.tolist()
    [0.0, 1.0, 11.0, 31.0, 51.0, 52.0]
    """
    step = np.diff(mesh_m)
    wide = step > 0.9 * step.max()
    inner = np.concatenate([[False], wide[1:] & wide[:-1], [False]])
    return mesh_m[~(inner & (np.arange(mesh_m.size) % factor != 0))]


def _split_evenly(grid_m: FloatArray, splits: NDArray[np.int_]) -> FloatArray:
    """``grid_m`` [m] with interval ``k`` split into ``splits[k]`` equal steps."""
    steps = np.diff(grid_m)
    owner = np.repeat(np.arange(steps.size), splits)
    first = np.concatenate([[0], np.cumsum(splits)[:-1]])
    fraction = (np.arange(owner.size) - first[owner]) / splits[owner]
    return np.concatenate([grid_m[:-1][owner] + fraction * steps[owner], grid_m[-1:]])


def limit_ramp_ends(problem: Problem) -> FloatArray:
    """The ends of the stretches of the course grid where the speed limit ramps steeply [m]; none without a limit.

    A step in the limit is a ramp over one interval of the course grid, which a
    rider cannot follow: they brake onto the lower limit at its foot, a fraction of
    a metre before it flattens, or leave it at its top. Graded towards only the
    switching points of the previous solve, the mesh resolves that junction late:
    on the first, uniform mesh a ramp of 10 m lies inside one interval, its bound
    (the limit at the middles, :func:`limit_bound_mps`) brakes the rider tens of
    metres early, and the junction moves by metres from one solve to the next,
    always where the mesh is coarse; the program's law that holds the limit
    (:func:`_run_segments`) then smooths the kink of the speed there over a step
    of half a metre, which needs more than ``B_max`` and misses the speed by
    0.014 m/s (Fig. 3 with 9 m/s from 10 to 20 km). The mesh is therefore graded
    towards the ends of every stretch where ``v_max^2 / 2`` changes faster than
    :data:`_STEEP_LIMIT_MPS2` from the first solve on.
    """
    limit = problem.course.speed_limit_mps
    if limit is None:
        return np.empty(0)
    x = problem.course.distance_m
    steep = np.abs(np.diff(0.5 * limit(x) ** 2) / np.diff(x)) > _STEEP_LIMIT_MPS2
    edges = np.flatnonzero(np.diff(np.concatenate([[0], steep.astype(int), [0]])))
    return x[edges]


def refined_mesh(
    solution: Solution, parts: NDArray[np.int_], switches_m: FloatArray, first_step_m: float, growth: float
) -> FloatArray | None:
    """The solution's mesh, each interval split into its ``parts`` (:func:`split_parts`), and graded at switches.

    ``None`` where nothing needs splitting. Around each estimated switching
    point (``switches_m`` [m], :func:`~optivelo.engines.collocation.program.switch_estimates`)
    nodes are added from ``first_step_m`` growing by ``growth`` up to the
    local step, so that the next solve places the switch to a few decimetres.
    """
    x = solution.distance_m
    if switches_m.size == 0 and not np.any(parts > 1):
        return None
    split = _split_evenly(x, parts)
    graded = [graded_around(split, switch, first_step_m, growth) for switch in switches_m.tolist()]
    return np.unique(np.concatenate([split, *graded]))


def split_parts(problem: Problem, solution: Solution, fixed: NDArray[np.bool_]) -> NDArray[np.int_]:
    """Into how many parts to split each interval where the trapezoidal rule misses the ride of its controls [-].

    On the intervals whose control the program rides as it is (``fixed``: full
    power, coasting, braking at ``B_max``), the re-simulation integrates the
    state equation (8) exactly where the program has only the trapezoidal rule,
    whose error grows with the cube of the step and the speed's change (a
    coasting descent of a real course: 0.075 m/s over 1 km of 10 m steps). Each
    such interval is integrated from the solution's speed at its start by two
    classical Runge-Kutta steps in ``e = v^2 / 2`` (all intervals at once, on
    the course's inputs at the quarter points), and split into ``s`` equal parts
    where its speed at the end or its time misses the solution's by more than its
    share of the tolerances -- :data:`SPEED_TOLERANCE_MPS` over 1 km, and a quarter
    of :data:`TIME_RTOL` spread over the course -- ``s`` the square root of the
    excess (the error per length falls with the square of the step), 2 to 8.
    """
    x, v = solution.distance_m, solution.speed_mps
    step = np.diff(x)
    m = problem.rider.mass_kg
    eta = solution.power_setting
    brake = solution.braking() * solution.max_brake_force_n

    def rate(offset: float, kinetic: FloatArray) -> FloatArray:
        speed = np.sqrt(2.0 * np.maximum(kinetic, 1e-12))
        inputs = problem.inputs(x[:-1] + offset * step)
        drag, rolling, weight = problem.forces(inputs, speed)
        return (eta * problem.rider.max_power(speed) / speed - drag - rolling - weight - brake) / m

    kinetic = 0.5 * v[:-1] ** 2
    states = [kinetic]
    for first in (0.0, 0.5):
        h = 0.5 * step
        k1 = rate(first, kinetic)
        k2 = rate(first + 0.25, kinetic + 0.5 * h * k1)
        k3 = rate(first + 0.25, kinetic + 0.5 * h * k2)
        kinetic = kinetic + h * (k1 + 2.0 * (k2 + k3) + rate(first + 0.5, kinetic + h * k3)) / 6.0
        states.append(kinetic)
    speeds = [np.sqrt(2.0 * np.maximum(state, 1e-12)) for state in states]
    speed_miss = np.abs(speeds[2] - v[1:]) / (SPEED_TOLERANCE_MPS * step / 1000.0)
    planned_s = 0.5 * step * (1.0 / v[:-1] + 1.0 / v[1:])
    ridden_s = step * (1.0 / speeds[0] + 4.0 / speeds[1] + 1.0 / speeds[2]) / 6.0
    time_share = 0.25 * TIME_RTOL * float(solution.time_s[-1]) * step / float(x[-1] - x[0])
    miss = np.where(fixed, np.maximum(speed_miss, np.abs(ridden_s - planned_s) / time_share), 0.0)
    miss = np.where(fixed, miss, _held_miss(problem, x, v))
    return np.where(miss > 1.0, np.clip(np.ceil(np.sqrt(miss)), 2, SWITCH_PARTS), 1).astype(int)


def graded_around(mesh: FloatArray, point_m: float, first_step_m: float, growth: float) -> FloatArray:
    """Nodes at ``point_m`` [m] and either side of it, steps from ``first_step_m`` growing by ``growth``.

    They stop where the step reaches the mesh's there, less those closer than
    half their step to a node of ``mesh``.
    """
    index = int(np.clip(np.searchsorted(mesh, point_m), 1, mesh.size - 1))
    local = float(mesh[index] - mesh[index - 1])
    count = max(int(np.ceil(np.log(max(local / first_step_m, 1.0)) / np.log(growth))), 0)
    steps = first_step_m * growth ** np.arange(count)
    offsets = np.cumsum(steps)
    points = np.concatenate([point_m - offsets[::-1], [point_m], point_m + offsets])
    half = np.concatenate([steps[::-1], [first_step_m], steps]) * 0.5
    gap = np.min(np.abs(points[:, None] - mesh[np.clip(np.searchsorted(mesh, points)[:, None] + [-1, 0], 0,
                                                         mesh.size - 1)]), axis=1)
    inside = (points > mesh[0]) & (points < mesh[-1]) & (gap > half)
    return points[inside]


def _held_miss(problem: Problem, distance_m: FloatArray, speed_mps: FloatArray) -> FloatArray:
    """How far the law that holds the speed leaves [0, 1] inside each interval, over :data:`HELD_SETTING_SLACK` [-].

    The program rides a cruise by the setting that holds the PCHIP of the
    plan's speeds, ``eta = (R + m v v') v / N(v)`` (:func:`~optivelo.engines.collocation.program.build_program`),
    clipped to [0, 1]; where a pitch of the course inside an interval asks for
    more (or for braking), the re-simulated rider leaves the plan's speed. The
    setting is evaluated at the quarter points of every interval.
    """
    speed = Field.from_samples(distance_m, speed_mps)
    step = np.diff(distance_m)
    m = problem.rider.mass_kg
    worst = np.zeros(step.size)
    for quarter in (0.25, 0.5, 0.75):
        s = distance_m[:-1] + quarter * step
        v = speed(s)
        force = problem.resistance_n(problem.inputs(s), v) + m * v * speed.derivative(s)
        setting = force * v / problem.rider.max_power(v)
        worst = np.maximum(worst, np.maximum(setting - 1.0, -setting))
    return worst / HELD_SETTING_SLACK


def repaired_mesh(plan: Plan) -> FloatArray | None:
    """The plan's mesh refined where its re-simulation departs from it; ``None`` if it agrees within the tolerances.

    The checks are those of :func:`~optivelo.ride.verify.verify_plan` with the engine's
    tolerances, on the verification's own ride (:func:`~optivelo.ride.resimulate.resimulate`,
    compiled RK4 cells: seconds on 25,000 intervals, where the Python laws under scipy's
    ``solve_ivp`` took many minutes): the time and energy at B and the speed at the nodes. For each
    that fails, every interval has a share of the failure in units of the
    tolerance -- the difference between the re-simulated and the planned time or
    energy over it, or for the speed the growth of the difference over it -- and
    refined are the intervals with the largest shares, all but those whose shares
    add up to at most :data:`_REPAIR_SHARE` (:func:`_largest_shares`).
    An interval is split at the points of the course grid inside it, where the
    course's data change their trend, or halved if there are none
    (:func:`_split`). A ride that stops is not repaired (``None``).
    """
    problem, profile = plan.problem, plan.profile
    ride = resimulate(problem, plan.program)
    if ride.stalled_at_m is not None:
        return None
    speed_error = ride.speed_mps - profile["speed_mps"]
    failures = [
        (np.diff(ride.time_s) - np.diff(profile["time_s"]), TIME_RTOL * plan.time_s),
        (np.diff(ride.energy_j) - np.diff(profile["energy_j"]), ENERGY_RTOL * max(plan.energy_j, 1.0)),
    ]
    marked = np.zeros(profile["distance_m"].size - 1, dtype=bool)
    for errors, tolerance in failures:
        if abs(float(np.sum(errors))) > tolerance:
            marked |= _largest_shares(np.abs(errors) / tolerance)
    if np.max(np.abs(speed_error)) > SPEED_TOLERANCE_MPS:
        marked |= _largest_shares(np.abs(np.diff(speed_error)) / SPEED_TOLERANCE_MPS)
    if not np.any(marked):
        return None
    return _split(profile["distance_m"], marked, problem.course.distance_m)


def _largest_shares(shares: FloatArray) -> NDArray[np.bool_]:
    """Which shares [-] to repair: all but the smallest, which together come to at most :data:`_REPAIR_SHARE`."""
    order = np.argsort(shares)
    kept = order[np.cumsum(shares[order]) <= _REPAIR_SHARE]
    marked = np.ones(shares.size, dtype=bool)
    marked[kept] = False
    return marked


def _split(mesh: FloatArray, marked: NDArray[np.bool_], grid: FloatArray) -> FloatArray:
    """``mesh`` [m] with the marked intervals split at the points of ``grid`` [m] inside them, or halved.

    Points of ``grid`` closer than a tenth of the interval to its ends are left
    out, so that no sliver of an interval remains.
    """
    start, end = mesh[:-1][marked], mesh[1:][marked]
    margin = 0.1 * (end - start)
    first = np.searchsorted(grid, start + margin, side="right")
    last = np.searchsorted(grid, end - margin, side="left")
    inside = [grid[i:j] for i, j in zip(first.tolist(), last.tolist(), strict=True)]
    halves = [np.array([0.5 * (a + b)]) for a, b, points in zip(start, end, inside, strict=True) if points.size == 0]
    return np.unique(np.concatenate([mesh, *inside, *halves]))
