r"""The least energy of any ride of a course, the time free; and Problem 2 near it, solved through Problem 1.

Problem 2 (the least time for the energy ``E_B``) has no ride where ``E_B`` lies
below the least energy ``E_min`` that any ride of the course needs, the time free
(every speed above the floor ``v_min`` and within the limits, the brakes and the
boundary speeds as the problem has them). :func:`~optivelo.engines.bounds.least_energy_j`
bounds ``E_min`` from below by the work-energy balance, but not closely on a hilly
course (the bundled 57.6 km FIT ride: 970.6 kJ against 1,050 kJ): an energy between
the two is infeasible, and the direct solve of Problem 2 there runs to IPOPT's
iteration limit (some 2 minutes) without a word of why.

:func:`least_energy_ride` computes ``E_min`` by its own construction: the program of
Problem 1 with the time constraint dropped (``Transcription.time_price_w`` = 0) solved
by IPOPT on the course grid, then again on the engine's refined mesh (graded towards
the switches of the first solve), the launch from standing added. It is a converged
optimum of the transcription (IPOPT's, a local one), not a bound, and a refusal below
it says so (:func:`check_least_energy`). Measured on the bundled FIT ride (2026-12-18,
load 3): 1,050.07 kJ in 6:32:42; from starts at 10, 20 and 30 km/h the same to 1e-8.

Near ``E_min`` Problem 2 is ill-conditioned: ``dt_B/dE_B = 1/lambda`` (eq. 26) grows
without bound as ``lambda`` falls to 0 at ``T*``. By corollary 1 its answer is the
plan of Problem 1 at the time ``T`` whose least energy ``E(T)`` is ``E_B``; that plan
also minimises ``W(B) + lambda t(B)``, the time free, with ``lambda`` its multiplier
(eq. 19), and ``E`` falls monotonically as ``lambda`` grows from 0.
:func:`solve_min_time_near_least` finds that ``lambda`` by the secant rule on
``log(E - E_min)`` against ``log(lambda)`` (slope 2 at ``lambda -> 0``: ``E(T)`` is a
parabola at ``T*``), each solve warm from the previous one and kept inside a
bracket, without a time constraint whose multiplier vanishes; the plan that meets
``E_B`` is verified (re-simulated, its mesh repaired where it fails) as a plan of
Problem 2.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from typing import Any

from optivelo.arrays import FloatArray
from optivelo.engines.collocation import options as settings
from optivelo.engines.collocation.options import SEARCH_TOLERANCE, TOLERANCES, CollocationOptions
from optivelo.engines.collocation.solve import (
    check_before_solving,
    initial_mesh,
    refined_search_mesh,
    solve_collocation,
    verified_plan,
)
from optivelo.engines.collocation.transcription import IpoptStopError, Solution, Transcription
from optivelo.engines.collocation.warm import recording
from optivelo.engines.launch import JoinedCheck, solve_from_standing, standing_launch
from optivelo.errors import InfeasibleError, SolverError
from optivelo.model.problem import Objective, Problem
from optivelo.ride.plan import Plan
from optivelo.ride.verify import verify_plan
from optivelo.units import format_duration, format_energy, format_speed

__all__ = [
    "NEAR_BOUND",
    "SETTLED",
    "LeastEnergy",
    "check_least_energy",
    "collocation_plan",
    "least_energy_ride",
    "solve_min_time",
    "solve_min_time_near_least",
]

NEAR_BOUND = 1.2
"""Below this multiple of :func:`~optivelo.engines.bounds.least_energy_j`, Problem 2 computes ``E_min`` first [-].

Above it the direct solve runs first, and the least-energy ride only where it fails
(:func:`solve_min_time`). On the bundled FIT ride ``E_min`` is 1.082 times the bound."""
GUESS_SPEED_OVER_FLOOR = 2.0
"""The least-energy solve's start and time scale: this multiple of the floor, constant [-]."""
ENERGY_MATCH = 0.03 * settings.ENERGY_RTOL
"""How close ``E(T)`` must come to ``E_B`` [-, of ``E_B``]: near ``E_min`` the time moves by ``1/lambda`` s a joule,
so that at 3e-5 a flat 2 km plan took 1.5e-4 less time than the direct solve (spending 2.4e-5 more)."""
SETTLED = 1e-3
"""How far below the first least-energy solve an energy must lie to be refused from it, unrefined [-]."""
ROOT_SOLVES = 16
"""Most re-plans of Problem 1 in the search for ``T`` [-]."""
_TOLERANCES = (settings.TIME_RTOL, settings.ENERGY_RTOL, settings.SPEED_TOLERANCE_MPS)
"""The engine's time, energy and speed tolerances, as the launch's joined check takes them [-, -, m/s]."""
FIRST_CURVATURE = 0.2
"""The first step's model, ``E(T) - E_min = a E_min ((T* - T) / T*)^2``, with this ``a`` [-] (measured on the
bundled FIT ride: 0.2 at 3 h); only the first re-plan's time depends on it."""


def collocation_plan(problem: Problem, options: CollocationOptions | None = None) -> Plan:
    """The collocation engine's verified plan, from standing through the launch (:func:`solve_from_standing`)."""
    if problem.boundary.standing_start:  # the transcription starts rolling: the launch first, at full power
        rolling = partial(solve_collocation, options=options)
        # the launch joined to the engine's plan and verified as a whole inside the engine, with the balance
        # of W': one re-simulation
        w_prime_rtol = settings.W_PRIME_RTOL
        return solve_from_standing(problem, rolling, *_TOLERANCES, finishing=rolling, w_prime_rtol=w_prime_rtol)
    return solve_collocation(problem, options)


@dataclass
class _Priced:
    """The program of Problem 1 with the time free and priced (:attr:`Transcription.time_price_w`), on one mesh.

    From standing, the program is the rest of the course after the launch (:func:`standing_launch`),
    whose ``stop_m`` and ``launch`` state join the plans to it.
    """

    problem: Problem
    transcription: Transcription
    mesh: FloatArray
    stop_m: float | None
    launch: FloatArray | None
    solves: list[dict[str, Any]]

    @classmethod
    def of(cls, problem: Problem, options: CollocationOptions) -> _Priced:
        """The priced program of ``problem`` (its objective unused but for ``free_end_speed``)."""
        scale_s = problem.course.length_m / (GUESS_SPEED_OVER_FLOOR * problem.boundary.floor_mps)
        free = problem.objective.free_end_speed
        rest = replace(problem, objective=Objective.min_energy(scale_s, free_end_speed=free))
        stop_m, launch = None, None
        if problem.boundary.standing_start:
            stop_m, launch, rest = standing_launch(rest)
        check_before_solving(rest)
        transcription = Transcription(rest, options)
        return cls(problem, transcription, initial_mesh(rest, options), stop_m, launch, [])

    def refine(self, solution: Solution, options: CollocationOptions) -> None:
        """Grade the mesh towards the switches of ``solution``, split where its fixed controls lie, as the engine does.

        The engine's refined solve's mesh (:func:`~optivelo.engines.collocation.solve.refined_search_mesh`).
        """
        refined = refined_search_mesh(self.transcription.problem, solution, options)
        if refined is not None:
            self.mesh = refined

    def solve(self, price_w: float, guess: Solution | None, tolerance: float) -> Solution:
        """The ride of least ``W(B) + price_w t(B)`` [W] from ``guess`` (or cold), IPOPT's ``tol`` ``tolerance``.

        Raises
        ------
        SolverError
            If IPOPT stops without a solution.
        """
        transcription = self.transcription
        transcription.time_price_w = price_w
        transcription.ipopt_settings = {"ipopt.tol": tolerance}
        started = time.perf_counter()
        try:
            solution = transcription.solve(self.mesh, None if guess is None else guess.on(self.mesh))
        except IpoptStopError as stop:
            raise SolverError(f"IPOPT found no ride of least energy, the time free and priced at {price_w:g} W "
                              f"({stop.status})", stop.status) from None  # fmt: skip
        self.solves.append({"intervals": int(self.mesh.size - 1), "iterations": solution.iterations,
                            "status": solution.status, "time_price_w": price_w,
                            "seconds": time.perf_counter() - started})  # fmt: skip
        return solution

    def plan(self, solution: Solution, price_w: float, objective: Callable[[float, float], Objective]) -> Plan:
        """The verified plan of ``solution`` (its mesh repaired where it fails), a plan of ``objective(time, energy)``.

        The price stays the transcription's for the repairs; the plan's multiplier is the price (``lambda`` [W],
        or ``lambda_2 = 1 / lambda`` [s/J] for ``min-time``).
        """
        transcription = self.transcription
        transcription.time_price_w = price_w
        transcription.ipopt_settings = {}
        launch_s, launch_j = (0.0, 0.0) if self.launch is None else (float(self.launch[1]), float(self.launch[2]))

        def accept(plan: Plan) -> Plan:
            own = objective(launch_s + plan.time_s, launch_j + plan.energy_j)
            multiplier = price_w if own.kind == "min-energy" else (1.0 / price_w if price_w > 0.0 else math.inf)
            whole = replace(self.problem, objective=own)
            plan = replace(plan, problem=replace(plan.problem, objective=own), lagrange_multiplier=multiplier)
            if self.stop_m is not None and self.launch is not None:  # the launch joined, the whole ride checked
                plan = JoinedCheck(whole, self.stop_m, self.launch, _TOLERANCES)(plan)
            else:
                plan = replace(plan, verification=verify_plan(plan, tolerances=TOLERANCES))
            plan.solver["lagrange_multiplier_w"] = price_w
            return plan

        return verified_plan(transcription, solution, self.solves, time.perf_counter(), accept)


@dataclass(frozen=True)
class LeastEnergy:
    """The least-energy ride of a course (:func:`least_energy_ride`).

    Attributes
    ----------
    energy_j : float
        ``E_min`` [J], with the launch from standing.
    time_s : float
        ``T*``, its time [s].
    solution : Solution
        The converged solve (the start of the next).
    priced : _Priced
        The program it solved.
    refined : bool
        Whether it was solved again on the refined mesh (see ``below_j`` of :func:`least_energy_ride`).
    """

    energy_j: float
    time_s: float
    solution: Solution
    priced: _Priced
    refined: bool = True


def least_energy_ride(
    problem: Problem, options: CollocationOptions | None = None, below_j: float | None = None
) -> LeastEnergy:
    """The least energy of any ride of the course, the time free, by its own construction (see the module).

    IPOPT's converged optimum of the program of Problem 1 without its time constraint, on
    the engine's refined mesh (graded towards the switches of a first solve); the launch
    from standing added.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance, wind and boundary; its objective is not used (but
        for ``free_end_speed``). A critical-power rider's W' is not considered.
    options : CollocationOptions, optional
        The engine's settings.
    below_j : float, optional
        An energy to refuse [J]: where it lies :data:`SETTLED` below the first solve's least
        energy, that solve's is returned (the refined solve moves it by less: 7e-5 on the
        bundled FIT ride), and the refusal costs one solve, not two.

    Raises
    ------
    SolverError
        If IPOPT stops without a solution.
    """
    options = options or CollocationOptions()
    priced = _Priced.of(problem, options)
    launch_s, launch_j = (0.0, 0.0) if priced.launch is None else (float(priced.launch[1]), float(priced.launch[2]))
    solution = priced.solve(0.0, None, max(options.tolerance, SEARCH_TOLERANCE))
    first_j = launch_j + float(solution.energy_j[-1])
    refined = below_j is None or below_j >= first_j * (1.0 - SETTLED)
    if refined:
        searched = solution
        priced.refine(searched, options)
        solution = priced.solve(0.0, searched, options.tolerance)
    energy_j, time_s = launch_j + float(solution.energy_j[-1]), launch_s + float(solution.time_s[-1])
    return LeastEnergy(energy_j, time_s, solution, priced, refined)


def check_least_energy(problem: Problem, least: LeastEnergy, bound_j: float | None) -> None:
    """Refuse an energy below ``E_min`` (by the verification's tolerance), saying how ``E_min`` was found.

    Raises
    ------
    InfeasibleError
        With ``E_min`` as its ``limit`` [J].
    """
    energy = problem.objective.target
    if energy >= least.energy_j * (1.0 - settings.ENERGY_RTOL):
        return
    bound = "" if bound_j is None else f"; the bound that no ride beats (work-energy balance): {format_energy(bound_j)}"
    floor = problem.boundary.floor_mps
    mesh = "on the course grid refined at its switches" if least.refined else (
        f"on the course grid; the energy lies more than {SETTLED:.1%} below it, so it was not refined")
    if problem.rider.has_w_prime:
        mesh += "; the critical power and W' left out, which only forbid rides, so the rider's own least is no lower"
    raise InfeasibleError(
        f"objective.energy_j = {energy:g} J ({format_energy(energy)}) is less than the least energy any ride of "
        f"this course needs, {least.energy_j:.1f} J ({format_energy(least.energy_j)}): the least-energy ride, the "
        f"time free (it takes {format_duration(least.time_s)}, never below the floor {format_speed(floor)}), "
        "computed by the collocation engine (IPOPT's converged optimum of the transcription without the time "
        f"constraint, {mesh}; not a bound){bound}",
        limit=least.energy_j,
    )


def solve_min_time_near_least(problem: Problem, least: LeastEnergy, options: CollocationOptions | None = None) -> Plan:
    """Problem 2 at ``E_B >= E_min`` as the ride of least ``W + lambda t`` whose energy is ``E_B`` (see the module).

    Parameters
    ----------
    problem : Problem
        Problem 2 with an energy, not below ``least``'s by more than the verification's tolerance.
    least : LeastEnergy
        The course's least-energy ride (:func:`least_energy_ride`).
    options : CollocationOptions, optional
        The engine's settings.

    Returns
    -------
    Plan
        Verified as a plan of ``problem``; ``solver["corollary_1"]`` says how it was found.

    Raises
    ------
    SolverError
        If no price within :data:`ROOT_SOLVES` solves gives ``E_B``.
    """
    options = options or CollocationOptions()
    target, floor_j, top_s = problem.objective.target, least.energy_j, least.time_s
    priced, solution, price = least.priced, least.solution, 0.0
    launch_j = 0.0 if priced.launch is None else float(priced.launch[2])
    free = problem.objective.free_end_speed
    energy = launch_j + float(solution.energy_j[-1])
    low, high, slope, last = -math.inf, math.inf, 2.0, None  # log(price): E < E_B below low, > E_B above high
    at_least = target <= floor_j  # between E_min (1 - ENERGY_RTOL) and E_min: the least-energy ride, within tolerance
    for _ in range(ROOT_SOLVES):
        if abs(energy - target) <= ENERGY_MATCH * target or at_least:
            with recording() as kept:  # the repaired mesh's solution, where the plan's check repairs it
                plan = priced.plan(solution, price, lambda _time_s, energy_j: Objective.min_time(energy_j,
                                                                                                  free_end_speed=free))
            if abs(plan.energy_j - target) <= (settings.ENERGY_RTOL if at_least else ENERGY_MATCH) * target:
                return _as_problem_2(problem, plan, price, least)
            if at_least:
                break
            if kept.last is not None:
                solution, priced.mesh = kept.last.solution, kept.last.solution.distance_m
            energy = plan.energy_j
        if price == 0.0:
            price = 2.0 / top_s * math.sqrt(FIRST_CURVATURE * floor_j * (target - floor_j))  # the parabola's lambda
        else:
            x = math.log(price)
            low, high = (x, high) if energy < target else (low, x)
            step = math.nan
            if energy > floor_j * (1.0 + ENERGY_MATCH):  # else no slope to read: the floor holds (a kink of E(T))
                y = math.log(energy - floor_j)
                if last is not None and last[0] != x:
                    slope = max((y - last[1]) / (x - last[0]), 0.1)
                last = (x, y)
                step = x + (math.log(target - floor_j) - y) / slope
            if not low < step < high:  # outside the bracket: halve it, or a step of 4 beyond its one side
                step = 0.5 * (low + high) if math.isfinite(low + high) else x + (math.log(4.0) if energy < target
                                                                                  else -math.log(4.0))
            price = math.exp(step)
        solution = priced.solve(price, solution, options.tolerance)
        energy = launch_j + float(solution.energy_j[-1])
    raise SolverError(f"no price of the time gave objective.energy_j = {format_energy(target)} within "
                      f"{ROOT_SOLVES} solves", "no_price_for_energy")  # fmt: skip


def _as_problem_2(problem: Problem, plan: Plan, price_w: float, least: LeastEnergy) -> Plan:
    """The verified plan of the energy it spends as a plan of ``problem``, whose energy it meets (corollary 1)."""
    plan = replace(plan, problem=problem)
    plan.solver["corollary_1"] = (
        f"Problem 2 solved as Problem 1 at its own time {format_duration(plan.time_s)} (corollary 1): the ride "
        f"of least energy plus {price_w:.4g} W times its time, the price found so that its energy is the energy "
        f"given, from the least-energy ride ({format_energy(least.energy_j)} in {format_duration(least.time_s)})"
    )
    return plan


def solve_min_time(
    problem: Problem, options: CollocationOptions | None, direct: Callable[[Problem], Plan], bound_j: float | None
) -> Plan:
    """Problem 2 with an energy: directly, or near ``E_min`` through Problem 1 (see the module).

    Below :data:`NEAR_BOUND` times ``bound_j`` (:func:`~optivelo.engines.bounds.least_energy_j`),
    and wherever the direct solve ``direct`` fails without a proof, the least-energy ride is
    computed first: an energy below it is refused (:func:`check_least_energy`), one above it
    is planned by :func:`solve_min_time_near_least`. For a critical-power rider the least
    energy is that of the same rider without W' (:func:`_without_w_prime`), which bounds the
    rider's own from below: an energy below it is refused, one above it planned directly
    (its failure, unproved, re-raised).

    Raises
    ------
    InfeasibleError
        Below ``E_min`` (proved as :func:`check_least_energy` says), or as ``direct`` proves it.
    SolverError
        As :func:`solve_min_time_near_least` says.
    """
    failure: InfeasibleError | SolverError | None = None
    if bound_j is None or problem.objective.target >= NEAR_BOUND * bound_j:
        try:
            return direct(problem)
        except InfeasibleError as error:
            if error.proved:
                raise
            failure = error
        except SolverError as error:
            failure = error
    least = least_energy_ride(_without_w_prime(problem), options, below_j=problem.objective.target)
    check_least_energy(problem, least, bound_j)
    if not problem.rider.has_w_prime:
        return solve_min_time_near_least(problem, least, options)
    if failure is not None:  # above the least without W': W' may still forbid the energy, unproved
        raise failure
    return direct(problem)


def _without_w_prime(problem: Problem) -> Problem:
    """``problem`` for a rider without critical power and W': its least energy is no more than the rider's own.

    Skiba's balance only forbids rides (those that would spend more than ``W'_0`` above CP); without it every
    ride of the critical-power rider is still admissible, so the least energy can only be lower.
    """
    rider = problem.rider
    if not rider.has_w_prime:
        return problem
    return replace(problem, rider=replace(rider, critical_power_w=None, w_prime_j=None, w_prime_start_j=None))
