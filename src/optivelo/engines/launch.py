"""A standing start for an engine that needs a rolling one: full power up to the floor, the rest solved from there.

From standing (``v_A = 0``) every optimal ride sets off at full power: below the
cruise speed the switching function calls for ``eta = 1`` (paper, Appendix), and
below the floor ``v_min`` no other control is admissible anyway. So the first
stretch is known before any solve: full power from 0 m/s until the speed reaches
the floor (a few centimetres; integrated in time by the compiled launch of
:meth:`~optivelo.ride.fixed_laws.FixedLawCourse.launch` within the first cell, else --
a critical-power rider, whose launch spends W', or ``N(v)`` given as a function -- by
:func:`~optivelo.ride.simulate.integrate_state`).
:func:`solve_from_standing` solves the rest of the course from there with the
engine given -- from the floor at the point reached, with the time or energy left
(and for a critical-power rider the W' left) -- and joins the two into one plan
over the whole course, re-simulated from 0 m/s and checked.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.errors import InfeasibleError, NotAdmissibleError
from optivelo.model.problem import Objective, Problem
from optivelo.ride.domain import check_slowest_time
from optivelo.ride.fixed_laws import prepared_course
from optivelo.ride.plan import Phase, Plan, profile_from_table
from optivelo.ride.simulate import (
    LAUNCH_SPEED_MPS,
    STALL_SPEED_MPS,
    PowerProgram,
    ProgramSegment,
    integrate_state,
    program_w_prime_balance,
)
from optivelo.ride.verify import check_w_prime_balance, verification_ride, verify_plan

__all__ = ["FinishingSolver", "JoinedCheck", "join_launch", "solve_from_standing", "standing_launch"]


class FinishingSolver(Protocol):
    """An engine that hands its plan to ``finish`` (``Plan -> Plan``, joined and verified) and returns the result."""

    def __call__(self, problem: Problem, *, finish: Callable[[Plan], Plan]) -> Plan:
        """The engine's plan of ``problem``, as ``finish`` returns it."""
        ...

_ABOVE_LAUNCH = 1.01
"""The launch ends at the floor, or just above the speed where the integration turns from time to distance [-]."""
_LAUNCH_SAMPLES = 64
"""Samples of the launch for the W' it spends."""


def solve_from_standing(
    problem: Problem,
    solve_rolling: Callable[[Problem], Plan],
    time_rtol: float,
    energy_rtol: float,
    speed_tolerance_mps: float,
    finishing: FinishingSolver | None = None,
    w_prime_rtol: float | None = None,
) -> Plan:
    """Plan a ride from standing with an engine that starts rolling (see the module).

    Parameters
    ----------
    problem : Problem
        With ``boundary.start_speed_mps = 0``.
    solve_rolling : callable
        The engine: ``Problem -> Plan`` for the rest of the course, from the floor.
    time_rtol, energy_rtol, speed_tolerance_mps : float
        The engine's tolerances for checking the joined plan [-, -, m/s].
    finishing : callable, optional
        The engine as ``(problem, *, finish) -> Plan``, if it can hand its plan to
        ``finish`` (the launch joined to it, the whole re-simulated and checked)
        in place of its own check: the ride is then re-simulated once, not twice,
        and a joined plan that fails is repaired by the engine; ``solve_rolling``
        is then not called.
    w_prime_rtol : float, optional
        For a critical-power rider, also check the balance of W' of the joined
        plan on the same re-simulation, down to ``-w_prime_rtol W'_0`` [-]
        (:func:`~optivelo.ride.verify.check_w_prime_balance`): the check that
        ``finishing`` is handed then covers the balance too
        (:attr:`JoinedCheck.checks_w_prime`), and the engine need not re-simulate
        its own plan for it.

    Returns
    -------
    Plan
        Over the whole course, from 0 m/s; ``solver["standing_start"]`` says how far
        the launch went.

    Raises
    ------
    InfeasibleError
        When full power cannot set the rider off (a start on a wall), or the launch
        already spends the time or energy given.
    """
    stop, launch, rest = standing_launch(problem)
    # the whole ride's slowest time, before the rest's: the target the user gave, not the time the launch left
    check_slowest_time(problem, float(launch[1]), stop - problem.course.start_m)
    finish = JoinedCheck(problem, stop, launch, (time_rtol, energy_rtol, speed_tolerance_mps),
                         w_prime_rtol if problem.rider.has_w_prime else None)  # fmt: skip
    return finish(solve_rolling(rest)) if finishing is None else finishing(rest, finish=finish)


def standing_launch(problem: Problem) -> tuple[float, FloatArray, Problem]:
    """The launch from standing at full power up to the floor, and the problem of the rest of the course.

    Parameters
    ----------
    problem : Problem
        With ``boundary.start_speed_mps = 0``.

    Returns
    -------
    stop_m : float
        Where the launch ends [m].
    state : ndarray
        Its state there: speed [m/s], time [s], energy [J], drag and rolling work [J].
    rest : Problem
        The problem from ``stop_m`` at the floor, with the time or energy (and W') the launch left.

    Raises
    ------
    InfeasibleError
        As :func:`solve_from_standing` says.
    """
    rider = problem.rider
    floor = problem.boundary.floor_mps
    course = problem.course

    def power(distance_m: float, speed_mps: float) -> float:
        return rider.max_power_at(speed_mps)

    target = max(floor, _ABOVE_LAUNCH * LAUNCH_SPEED_MPS)  # the integration in distance takes over above 1 m/s
    launched = None if rider.has_w_prime else prepared_course(problem).launch(target)
    if launched is not None:  # the compiled launch, within the first cell
        stop, launch = launched
        return stop, launch, _rest_problem(problem, stop, launch, 0.0)
    solution, stop, reason, _, _ = integrate_state(
        problem, course.start_m, course.end_m, [0.0, 0.0, 0.0, 0.0, 0.0], power,
        floor_mps=STALL_SPEED_MPS, cap_mps=target,
    )  # fmt: skip
    if reason != "cap":
        where = "reaches the finish" if reason == "end" else f"stalls at {stop:.2f} m"
        raise InfeasibleError(f"from standing at full power the rider {where} below {target:g} m/s")
    launch = np.asarray(solution(stop), dtype=float)
    return stop, launch, _rest_problem(problem, stop, launch, _w_prime_spent(problem, solution, stop))


@dataclass(frozen=True)
class JoinedCheck:
    """The check of a rolling engine's plan from standing: the launch joined to it, the whole re-simulated and checked.

    Called with the engine's plan of the rest of the course, it returns the
    joined plan with its check (:func:`~optivelo.ride.verify.verify_plan` with
    ``tolerances``, the engine's time, energy and speed tolerances [-, -, m/s];
    and the balance of W' to ``w_prime_rtol`` of ``W'_0`` where given), raising
    :class:`~optivelo.errors.VerificationError` where it fails.
    """

    problem: Problem
    start_m: float
    launch: np.ndarray
    tolerances: tuple[float, float, float]
    w_prime_rtol: float | None = None

    @property
    def checks_w_prime(self) -> bool:
        """Whether the check covers the balance of W' too."""
        return self.w_prime_rtol is not None

    def __call__(self, plan: Plan) -> Plan:
        """The joined plan of the engine's ``plan``, re-simulated once and checked."""
        joined = join_launch(self.problem, plan, self.start_m, self.launch)
        ride = verification_ride(joined)
        report = verify_plan(joined, *self.tolerances, ride=ride)
        if self.w_prime_rtol is not None:
            report = {**report, **check_w_prime_balance(joined, ride, self.w_prime_rtol)}
        return dataclasses.replace(joined, verification=report)


def _w_prime_spent(problem: Problem, solution: Callable[[np.ndarray], np.ndarray], stop_m: float) -> float:
    """The W' the launch spends [J] (0 for a rider without W')."""
    rider = problem.rider
    if not rider.has_w_prime:
        return 0.0
    x = np.linspace(problem.course.start_m, stop_m, _LAUNCH_SAMPLES)
    states = np.asarray(solution(x), dtype=float)
    balance = rider.w_prime_balance(states[1], rider.max_power(states[0]))
    return float(rider.w_prime_at_start_j - balance[-1])


def _rest_problem(problem: Problem, start_m: float, launch: np.ndarray, w_prime_spent_j: float) -> Problem:
    """The problem from ``start_m`` [m] at the floor, with what the launch (state ``launch``) left."""
    course = problem.course
    grid = course.distance_m
    nodes = np.concatenate(([start_m], grid[grid > start_m + 1e-6]))
    objective = problem.objective
    free = objective.free_end_speed
    if objective.kind == "min-energy":
        rest_objective = Objective.min_energy(objective.target - float(launch[1]), free_end_speed=free)
    elif objective.energy_j is not None:
        rest_objective = Objective.min_time(objective.target - float(launch[2]), free_end_speed=free)
    else:
        rest_objective = objective
    if rest_objective.target <= 0.0:
        raise InfeasibleError("the start from standing alone spends the time or energy given")
    rider = problem.rider
    if rider.has_w_prime:  # the same W'_0, and what the launch left of it: Skiba's recovery is towards W'_0
        rider = dataclasses.replace(rider, w_prime_start_j=max(rider.w_prime_at_start_j - w_prime_spent_j, 0.0))
    rest_boundary = problem.boundary.with_start(float(launch[0]))  # the floor, as the launch's event found it
    return dataclasses.replace(
        problem,
        course=dataclasses.replace(course, distance_m=nodes),
        rider=rider,
        boundary=rest_boundary,
        objective=rest_objective,
    )


def join_launch(problem: Problem, plan: Plan, start_m: float, launch: FloatArray) -> Plan:
    """The launch (full power from 0 to ``start_m``, its state there ``launch``) and the rest's ``plan`` as one plan."""
    profile = plan.profile
    x0 = problem.course.start_m
    offsets = np.asarray(launch[1:5], dtype=float)[:, None]
    rest = np.vstack([profile[key] for key in ("time_s", "energy_j", "drag_work_j", "rolling_work_j")]) + offsets
    first = np.array([[x0], [0.0], [0.0], [0.0], [0.0], [0.0], [problem.rider.max_power_at(0.0)], [1.0]])
    table = np.hstack([
        first,
        np.vstack([profile["distance_m"], profile["speed_mps"], rest, profile["power_w"], profile["power_setting"]]),
    ])  # fmt: skip
    brake = None
    if "brake_force_n" in profile:
        brake = np.concatenate(([0.0], profile["brake_force_n"]))
    joined_profile = profile_from_table(problem, table, brake)
    launch_segment = ProgramSegment(x0, start_m, np.array([x0, start_m]), np.ones(2))
    program = PowerProgram((launch_segment, *plan.program.segments))
    if problem.rider.has_w_prime:  # Skiba's equation segment by segment, as the engine's own plan has it
        joined_profile["w_prime_balance_j"] = program_w_prime_balance(problem, program, table[2], table[1])
    phases = list(plan.phases)
    if phases and phases[0].kind == "max-power":
        phases[0] = Phase("max-power", x0, phases[0].end_m)
    else:
        phases.insert(0, Phase("max-power", x0, start_m))
    solver = {
        **plan.solver,
        "standing_start": f"full power from 0 m/s to the floor {float(launch[0]):.3f} m/s over the first "
        f"{start_m - x0:.4f} m in {float(launch[1]):.3f} s (integrated in time); the rest solved from there",
    }
    if start_m - x0 <= 0.0:
        raise NotAdmissibleError("the start from standing covers no distance")
    return Plan(
        problem=problem,
        time_s=float(table[2, -1]),
        energy_j=float(table[3, -1]),
        lagrange_multiplier=plan.lagrange_multiplier,
        phases=tuple(phases),
        profile=joined_profile,
        program=program,
        solver=solver,
    )
