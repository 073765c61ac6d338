"""Checks before the collocation engine solves, and what an IPOPT run without a solution means."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from optivelo.engines.collocation.options import SPEED_TOLERANCE_MPS
from optivelo.engines.collocation.transcription import critical_power
from optivelo.errors import InfeasibleError, OptiveloError, SolverError
from optivelo.model.problem import Objective, Problem
from optivelo.ride.arcs import boundary_arc
from optivelo.ride.domain import admissible_domain
from optivelo.ride.simulate import PowerProgram, ProgramSegment, integrate_state, simulate
from optivelo.ride.verify import INTEGRATION_RTOL
from optivelo.units import format_duration, format_energy, format_speed

_INFEASIBLE_STATUSES = frozenset({"Infeasible_Problem_Detected", "Restoration_Failed"})
"""IPOPT's return statuses that mean it found no point satisfying the constraints."""


def check_unbraked_limit(problem: Problem) -> None:
    """Refuse a speed limit a rider without brakes cannot keep to.

    (A limit below the floor, ``v_A`` or ``v_B`` is refused when the problem is
    built, :meth:`~optivelo.model.problem.Problem.check_unbraked_limit`.)

    Raises
    ------
    InfeasibleError
        For a rider without brakes on a descent where even coasting from the floor
        at its top exceeds the limit (:func:`_unbraked_excess`).
    """
    limit = problem.course.speed_limit_mps
    if limit is None or problem.rider.has_brakes:
        return
    excess = _unbraked_excess(problem)
    if excess is not None:
        where_m, speed = excess
        raise InfeasibleError(
            f"without brakes the rider cannot keep to course.speed_limit_mps: even coasting from the floor "
            f"{format_speed(problem.boundary.floor_mps)} at the top of the descent, they reach {format_speed(speed)} "
            f"at {where_m:.0f} m, above the limit {format_speed(float(limit(where_m)))} there; give "
            "rider.brake_deceleration_mps2 (about 3 m/s^2 is firm braking) or raise the limit",
            limit=speed,
        )


def check_unbraked_finish(problem: Problem) -> None:
    """Refuse ``v_B`` where a rider without brakes cannot slow to it (a descent into B).

    Coasting backwards from B at ``v_B`` gives the fastest speeds from which the
    rider can still slow to ``v_B`` without brakes (the upper border of the
    admissible domain); where it falls to the floor before A, no ride does.

    Raises
    ------
    InfeasibleError
        Naming ``boundary.end_speed_mps`` and the point where the border meets the floor.
    """
    if problem.rider.has_brakes or problem.objective.free_end_speed:
        return
    border = boundary_arc(problem, forward=False, power_setting=0.0)
    if border.stop_reason == "floor" and border.stop_m > problem.course.start_m:
        boundary = problem.boundary
        raise InfeasibleError(
            f"boundary.end_speed_mps = {boundary.end_speed_mps:g} m/s cannot be reached without brakes: to arrive "
            f"that slowly, coasting, the rider would have to be below the floor {format_speed(boundary.floor_mps)} "
            f"before {border.stop_m:.0f} m; give rider.brake_deceleration_mps2 (about 3 m/s^2 is firm braking) "
            "or raise the finishing speed",
            limit=border.stop_m,
        )


def _unbraked_excess(problem: Problem) -> tuple[float, float] | None:
    """Where a rider without brakes must exceed the speed limit: ``(distance [m], speed [m/s])``, or ``None``.

    On every stretch of the course grid where the resistance at the limit is
    negative (gravity alone would speed the rider up there), the rider coasts from
    the floor at its start: no ride is slower through the stretch, as pushing only
    adds speed and every ride keeps above the floor. Where even that ride exceeds
    the limit, no ride keeps to it.
    """
    limit = problem.course.speed_limit_mps
    assert limit is not None
    x = problem.course.distance_m
    inputs = problem.inputs(x)
    accelerating = problem.resistance_n(inputs, limit(x)) < 0.0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], accelerating.astype(int), [0]])))
    for first, last in zip(edges[::2], edges[1::2], strict=True):
        start, end = int(max(first - 1, 0)), int(min(last, x.size - 1))
        if end <= start:
            continue
        grid = x[start : end + 1]
        _, _, _, _, states = integrate_state(
            problem, float(grid[0]), float(grid[-1]), [problem.boundary.floor_mps, 0.0, 0.0, 0.0, 0.0],
            lambda _x, _v: 0.0, floor_mps=0.5 * problem.boundary.floor_mps, t_eval=grid, rtol=INTEGRATION_RTOL,
        )
        over = np.flatnonzero(states[0] > limit(grid[: states.shape[1]]) + SPEED_TOLERANCE_MPS)
        if over.size:
            return float(grid[over[0]]), float(states[0][over[0]])
    return None


def _fastest_time_s(problem: Problem) -> float:
    """The fastest possible ride [s], at full power throughout (into ``v_B``, if imposed), ignoring W' and limits.

    With brakes, or a free finishing speed, this is full power from A to B, which
    no ride beats (with brakes it is a lower bound: the fastest ride brakes into ``v_B``).

    Raises
    ------
    InfeasibleError
        If full power does not carry the rider to B, or ``v_B`` cannot be reached.
    """
    if not problem.objective.free_end_speed and not problem.rider.has_brakes:
        return admissible_domain(problem).fastest_time_s()
    course = problem.course
    full_power = PowerProgram((ProgramSegment(course.start_m, course.end_m, course.distance_m[[0, -1]],
                                              np.ones(2)),))
    ride = simulate(problem, full_power, rtol=INTEGRATION_RTOL)
    if ride.stalled_at_m is not None:
        raise InfeasibleError(
            f"full power from the start cannot carry the rider to the finish (it stops at {ride.stalled_at_m:.0f} m)"
        )
    arrival, target = float(ride.speed_mps[-1]), problem.boundary.end_speed_mps
    if not problem.objective.free_end_speed and arrival < target * (1.0 - 1e-9):
        raise InfeasibleError(
            f"boundary.end_speed_mps = {target:g} m/s cannot be reached: full power from the start "
            f"arrives at {arrival:.3f} m/s ({format_speed(arrival)})",
            limit=arrival,
        )
    return float(ride.time_s[-1])


def _fastest_within_limit_s(problem: Problem) -> float:
    """A lower bound of the time [s] of any ride within the speed limit: at the lesser of it and full power from A.

    No ride is faster anywhere than full power from A all the way (solutions of
    the state equation do not cross) nor than the limit; the time at the lesser
    of the two is integrated by the trapezoidal rule on the course grid.
    """
    limit = problem.course.speed_limit_mps
    assert limit is not None
    x = problem.course.distance_m
    full = boundary_arc(problem, forward=True, power_setting=1.0).speed(x)
    speed = np.minimum(limit(x), np.where(np.isnan(full), np.inf, full))
    return float(np.trapezoid(1.0 / speed, x))


def ipopt_failure(
    problem: Problem, status: str, critical_power_fastest_s: Callable[[Problem], float]
) -> InfeasibleError | SolverError:
    """The error for an IPOPT run that ended without a solution: an infeasible target, or a solver failure.

    ``critical_power_fastest_s`` gives the time [s] of a critical-power rider's
    fastest ride (a problem in, solved by the engine), against which a time too
    short for their W' is measured. Where IPOPT only finds no admissible ride and
    no bound explains it, the error is not proved (``proved=False``: a target time
    "probably" too long, an energy "probably" too little), which method ``"auto"``
    does not hand on as an infeasibility.
    """
    objective = problem.objective
    try:
        fastest = _fastest_time_s(problem)
    except InfeasibleError as error:  # v_B cannot be reached at all
        return error
    if objective.kind == "min-energy" and objective.target < fastest:
        return InfeasibleError(
            f"objective.time_s = {objective.target:g} s ({format_duration(objective.target)}) is shorter than the "
            f"fastest possible ride of this course, {fastest:.3f} s ({format_duration(fastest)}) (IPOPT: {status})",
            limit=fastest,
        )
    if objective.kind == "min-energy" and problem.course.speed_limit_mps is not None:
        within = _fastest_within_limit_s(problem)
        if objective.target < within:
            return InfeasibleError(
                f"objective.time_s = {objective.target:g} s ({format_duration(objective.target)}) is shorter than "
                f"the fastest ride within the speed limit course.speed_limit_mps, at least {within:.3f} s "
                f"({format_duration(within)}) (IPOPT: {status})",
                limit=within,
            )
    if status in _INFEASIBLE_STATUSES:
        if objective.kind == "min-energy" and problem.rider.has_w_prime:
            return _fitness_failure(problem, status, critical_power_fastest_s)
        if objective.kind == "min-energy":
            hint = (
                f"objective.time_s = {objective.target:g} s ({format_duration(objective.target)}) is probably longer "
                "than the slowest ride that keeps above the floor: shorten it or lower boundary.min_speed_mps"
            )
            if not problem.rider.has_brakes:
                hint += " (without brakes the rider speeds up down every descent; rider.brake_deceleration_mps2 "
                hint += "lets them brake)"
        else:
            hint = (
                f"objective.energy_j = {objective.target:g} J ({format_energy(objective.target)}) is probably less "
                "than the least energy that carries the rider to B at v_B: raise it"
            )
        if problem.course.speed_limit_mps is not None:
            hint += "; or the speed limit course.speed_limit_mps leaves no such ride: raise it"
        return InfeasibleError(f"IPOPT finds no admissible ride ({status}): {hint}", proved=False)
    return SolverError(
        f"IPOPT stopped without a solution ({status}): try more intervals, a larger max_iterations "
        "or a looser tolerance in CollocationOptions, or the exact engine",
        status,
    )


def _fitness_failure(
    problem: Problem, status: str, critical_power_fastest_s: Callable[[Problem], float]
) -> InfeasibleError | SolverError:
    """The error for a time a critical-power rider finds no ride for: compared with their fastest ride."""
    objective = problem.objective
    cp, w0 = critical_power(problem)
    rider = f"rider.critical_power_w = {cp:g} W and rider.w_prime_j = {w0:g} J"
    asked = f"objective.time_s = {objective.target:g} s ({format_duration(objective.target)})"
    fastest_problem = replace(problem, objective=Objective.min_time(free_end_speed=objective.free_end_speed))
    try:
        fastest = critical_power_fastest_s(fastest_problem)
    except OptiveloError as error:
        return InfeasibleError(
            f"IPOPT finds no ride of {asked} for {rider} ({status}); nor the fastest ({error})", proved=False
        )
    if objective.target < fastest:
        return InfeasibleError(
            f"{asked} is too short for {rider}: their fastest ride of this course keeping W'_bal >= 0 takes "
            f"{fastest:.1f} s ({format_duration(fastest)}) (IPOPT: {status})",
            limit=fastest,
        )
    return SolverError(
        f"IPOPT stopped without a solution ({status}) of {asked}, though {rider} can ride the course in "
        f"{fastest:.1f} s: try more intervals or a looser tolerance in CollocationOptions",
        status,
    )
