"""The collocation mesh: graded towards A, B and the switching points, and repaired where the re-simulation departs."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.engines.collocation.options import ENERGY_RTOL, SPEED_TOLERANCE_MPS, TIME_RTOL
from optivelo.model.problem import Problem
from optivelo.ride.plan import Plan
from optivelo.ride.simulate import simulate
from optivelo.ride.verify import INTEGRATION_RTOL

_REPAIR_SHARE = 0.25
"""The share of each tolerance that the intervals left alone by a mesh repair may carry [-]."""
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
    while marks[-1] < end_m:
        nearest = float(np.min(np.abs(clusters_m - marks[-1])))
        marks.append(marks[-1] + min(max_step_m, first_step_m + (growth - 1.0) * nearest))
    points = np.array(marks)
    count = points.size - 2 + (end_m - points[-2]) / (points[-1] - points[-2])
    points[-1] = end_m
    index = np.arange(points.size, dtype=float)
    index[-1] = count
    return np.interp(np.linspace(0.0, count, max(1, round(count)) + 1), index, points)


def limit_bound_mps(problem: Problem, mesh: FloatArray) -> FloatArray | None:
    """The speed limit's bound at the nodes of ``mesh`` [m]: the least of the limit there and at the adjacent middles.

    ``None`` [m/s] for a course without a speed limit.
    """
    limit = problem.course.speed_limit_mps
    if limit is None:
        return None
    middles = limit(0.5 * (mesh[1:] + mesh[:-1]))
    bound = limit(mesh)
    bound[:-1] = np.minimum(bound[:-1], middles)
    bound[1:] = np.minimum(bound[1:], middles)
    return bound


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


def repaired_mesh(plan: Plan) -> FloatArray | None:
    """The plan's mesh refined where its re-simulation departs from it; ``None`` if it agrees within the tolerances.

    The checks are those of :func:`~optivelo.ride.verify.verify_plan` with the engine's
    tolerances: the time and energy at B and the speed at the nodes. For each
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
    ride = simulate(problem, plan.program, rtol=INTEGRATION_RTOL)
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
