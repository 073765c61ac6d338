"""The fastest ride of a course: full power all the way, the finishing speed free (paper, Fig. 3).

Without a W' budget only the maximal power ``N(v)`` limits the rider, and the
shortest time from A to B is the ride at ``eta = 1`` from ``v_A`` all the way:
the upper border of the admissible domain (:mod:`optivelo.ride.domain`) when the
finishing speed is free -- the forward full-power arc alone, without the
coasting arc into a given ``v_B`` that bounds the domain near B. Its speed is
above every other admissible ride's at every point, so its time is the least.
:func:`solve_fastest` integrates that arc on the course grid and returns it as
a verified :class:`~optivelo.ride.plan.Plan`: one phase ``max-power``, a program of
one segment at ``eta = 1``, and ``lagrange_multiplier = 0`` -- neither a time
nor an energy is prescribed, so no isoperimetric constraint binds and there is
no multiplier to price it. The plan's objective is
``Objective.min_time(free_end_speed=True)`` (no energy budget; its JSON target
is ``null``).

A rider with brakes rides the same plan: braking never shortens a ride that has
no speed limit and no finishing speed to meet. A course whose speed limit the
full-power ride would pass needs the collocation engine's fastest ride under
limits, which is not planned yet (:class:`~optivelo.errors.NotAdmissibleError`).

A critical-power rider's fastest ride must keep the balance of W' non-negative:
Problem 2 without an energy budget and with a free finishing speed, which the
collocation engine solves (:meth:`~optivelo.model.problem.Problem.solve`).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.engines.dispatch import METHODS, solve
from optivelo.errors import InfeasibleError, InputError, NotAdmissibleError
from optivelo.model.problem import Objective, Problem
from optivelo.ride.arcs import SPEED_CAP_MPS
from optivelo.ride.fixed_laws import FULL_POWER, ride_fixed_law
from optivelo.ride.plan import Phase, Plan, profile_from_table
from optivelo.ride.simulate import PowerProgram, ProgramSegment
from optivelo.ride.verify import Tolerances, verify_plan
from optivelo.units import format_speed

__all__ = [
    "FASTEST_OBJECTIVE",
    "TOLERANCES",
    "fastest_problem",
    "fastest_summary",
    "full_power_time_s",
    "solve_fastest",
]


FASTEST_OBJECTIVE = Objective.min_time(free_end_speed=True)
"""The objective of a fastest ride: least time, no energy budget, the finishing speed free."""
TOLERANCES = Tolerances(time_rtol=1e-6, energy_rtol=1e-6, speed_mps=1e-3)
"""How closely the full-power ride must agree with its re-simulation: time and energy [-], speed [m/s]."""


def fastest_problem(problem: Problem) -> Problem:
    """Give the problem of the fastest ride: the same course, rider and start, :data:`FASTEST_OBJECTIVE`.

    Parameters
    ----------
    problem : Problem
        Any problem; its objective and finishing speed are not used.
    """
    return dataclasses.replace(problem, objective=FASTEST_OBJECTIVE)


def solve_fastest(problem: Problem, method: str = "auto") -> Plan:
    """Plan the fastest ride of a problem's course for its rider, from ``v_A``, finishing at any speed.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance, wind and start speed; its objective and
        ``end_speed_mps`` are not used (see :func:`fastest_problem`).
    method : {"exact", "collocation", "auto"}
        The engine for a critical-power rider (only ``"collocation"`` and
        ``"auto"`` solve it). Without W' the ride is full power all the way,
        integrated to the exact engine's tolerance whatever the method.

    Returns
    -------
    Plan
        Re-simulated and checked by :func:`~optivelo.ride.verify.verify_plan` (time,
        energy and speeds; the finishing speed is free). Without W': phases
        ``[max-power]``, ``lagrange_multiplier = 0``, ``solver["method"] = "exact"``.

    Raises
    ------
    InputError
        For an unknown method.
    InfeasibleError
        When full power cannot carry the rider over a climb (the speed falls to
        the floor ``boundary.min_speed_mps``); the message says where.
    NotAdmissibleError
        When full power would pass the course's speed limit, or 180 km/h; or for
        a critical-power rider with ``method = "exact"``.
    """
    if method not in METHODS:
        raise InputError("method", f"must be one of {', '.join(map(repr, METHODS))}, got {method!r}")
    fastest = fastest_problem(problem)
    if problem.rider.has_w_prime:
        return solve(fastest, method)
    started = time.perf_counter()
    table = _full_power_table(fastest)
    _refuse_full_power_over_limit(fastest, table)
    x = table[0]
    plan = Plan(
        problem=fastest,
        time_s=float(table[2, -1]),
        energy_j=float(table[3, -1]),
        lagrange_multiplier=0.0,
        phases=(Phase("max-power", float(x[0]), float(x[-1])),),
        profile=profile_from_table(fastest, table),
        program=PowerProgram((ProgramSegment(float(x[0]), float(x[-1]), x, np.ones_like(x)),)),
    )
    report = verify_plan(plan, free_end_speed=True, tolerances=TOLERANCES)
    solver = {
        "method": "exact",
        "seconds": time.perf_counter() - started,
        "construction": "full power from the start, the finishing speed free (the upper border of the domain)",
    }
    return dataclasses.replace(plan, solver=solver, verification=report)


def full_power_time_s(problem: Problem) -> float:
    """The time of the ride at full power from ``v_A`` all the way [s]: no ride of the course is faster.

    Raises
    ------
    InfeasibleError, NotAdmissibleError
        Where full power falls to the floor, or passes :data:`~optivelo.ride.arcs.SPEED_CAP_MPS`.
    """
    return float(_full_power_table(fastest_problem(problem))[2, -1])


def fastest_summary(plan: Plan) -> str:
    """Give a fastest plan's summary: :meth:`Plan.summary` headed as the fastest ride, with its finishing speed.

    Parameters
    ----------
    plan : Plan
        A plan of :func:`solve_fastest`.
    """
    course = plan.problem.course
    rider = plan.problem.rider
    limit = "keeping the balance of W' >= 0" if rider.has_w_prime else "full power all the way"
    finish = f"  finish     {format_speed(float(plan.profile['speed_mps'][-1]))} (free)"
    lines = plan.summary().splitlines()
    head = f"{course.name}: {course.length_m / 1000.0:.3f} km, the fastest ride, {limit}"
    return "\n".join([head, *(finish if line.startswith("  multiplier") else line for line in lines[1:])])


def _full_power_table(problem: Problem) -> FloatArray:
    """Integrate full power from ``v_A`` on the course grid: rows ``x, v, t, E, W_D, W_F, P, eta``.

    Compiled (:func:`~optivelo.ride.fixed_laws.ride_fixed_law`), to the tolerance of the Python integrator.

    Raises
    ------
    InfeasibleError, NotAdmissibleError
        Where the speed falls to the floor, or rises to :data:`~optivelo.ride.arcs.SPEED_CAP_MPS`.
    """
    x = problem.course.distance_m
    rider = problem.rider
    floor = problem.boundary.floor_mps
    ride = ride_fixed_law(problem, FULL_POWER, floor_mps=floor * (1.0 - 1e-9), cap_mps=SPEED_CAP_MPS)
    stop, reason, states = ride.stop_m, ride.reason, ride.states
    if reason == "floor":
        grade = float(problem.course.grade([stop])[0])
        raise InfeasibleError(
            f"no ride reaches the finish: at full power the speed falls to the floor boundary.min_speed_mps = "
            f"{floor:g} m/s ({format_speed(floor)}) at {stop:.0f} m, on a grade of {grade:.1%}; a lower "
            "boundary.min_speed_mps lets the rider crawl over it"
        )
    if reason == "cap":
        raise NotAdmissibleError(
            f"at full power the speed passes {format_speed(SPEED_CAP_MPS)} at {stop:.0f} m, "
            "beyond what the model covers",
            distance_m=stop,
        )
    speed = states[0]
    return np.vstack([x, states, rider.max_power(speed), np.ones_like(x)])


def _refuse_full_power_over_limit(problem: Problem, table: FloatArray) -> None:
    """Raise :class:`~optivelo.errors.NotAdmissibleError` where full power passes the course's speed limit."""
    limit_field = problem.course.speed_limit_mps
    if limit_field is None:
        return
    x, speed = table[0], table[1]
    limit = limit_field(x)
    over = np.flatnonzero(speed > limit)
    if over.size:
        where = float(x[over[0]])
        raise NotAdmissibleError(
            f"at full power the rider passes the course's speed limit course.speed_limit_mps = "
            f"{format_speed(float(limit[over[0]]))} at {where:.0f} m ({format_speed(float(speed[over[0]]))}): "
            "the fastest ride under speed limits needs the collocation engine, which does not plan it yet",
            distance_m=where,
        )
