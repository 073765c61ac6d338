"""The collocation engine's entry: solve, assemble the plan, verify it, repair the mesh where it fails."""

from __future__ import annotations

import time
from collections.abc import Callable
from contextvars import ContextVar
from dataclasses import replace
from typing import Any

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.engines.collocation.diagnosis import check_unbraked_finish, check_unbraked_limit, ipopt_failure
from optivelo.engines.collocation.mesh import (
    aligned_mesh,
    coarsened,
    graded_around,
    graded_mesh,
    limit_ramp_ends,
    refined_mesh,
    repaired_mesh,
    split_parts,
)
from optivelo.engines.collocation.options import (
    CORNER_SEARCH_TOLERANCE,
    ENERGY_RTOL,
    FASTEST_COARSE_SHARE,
    FASTEST_COARSE_STEP_M,
    FASTEST_IPOPT,
    MESH_REPAIRS,
    SEARCH_TOLERANCE,
    TOLERANCES,
    W_PRIME_MAX_STEP_M,
    W_PRIME_RTOL,
    CollocationOptions,
)
from optivelo.engines.collocation.program import (
    brake_samples,
    build_program,
    fixed_intervals,
    nodal,
    switch_estimates,
    switching_points,
)
from optivelo.engines.collocation.transcription import Guess, IpoptStopError, Solution, Transcription, critical_power
from optivelo.engines.launch import JoinedCheck
from optivelo.errors import InfeasibleError, VerificationError
from optivelo.model.problem import Objective, Problem
from optivelo.ride.domain import check_slowest_time
from optivelo.ride.plan import Plan, profile_from_table
from optivelo.ride.simulate import program_w_prime_balance
from optivelo.ride.verify import check_w_prime_balance, verification_ride, verify_plan
from optivelo.units import format_energy

SOLVED: ContextVar[Callable[[Transcription, Solution], None] | None] = ContextVar("solved", default=None)
"""Told of the transcription and the last solution of each plan the engine returns, where set
(:func:`~optivelo.engines.collocation.warm.recording`: a warm start of the next plan)."""


def _plan(problem: Problem, solution: Solution, solves: list[dict[str, Any]], seconds: float) -> Plan:
    """Assemble the profile, phases and program of the last solve."""
    phases, program = build_program(problem, solution)
    x, v = solution.distance_m, solution.speed_mps
    segments = program.segments
    setting = nodal(segments, lambda segment: segment.power_setting)
    drag, rolling, _ = problem.forces(problem.inputs(x), v)
    step = np.diff(x)
    drag_work = np.concatenate([[0.0], np.cumsum(0.5 * step * (drag[1:] + drag[:-1]))])
    rolling_work = np.concatenate([[0.0], np.cumsum(0.5 * step * (rolling[1:] + rolling[:-1]))])
    power = setting * problem.rider.max_power(v)
    table = np.vstack([x, v, solution.time_s, solution.energy_j, drag_work, rolling_work, power, setting])
    by_time = problem.objective.kind == "min-energy"
    solver: dict[str, Any] = {
        "method": "collocation",
        "seconds": seconds,
        "scheme": "trapezoidal",
        "intervals": int(step.size),
        "smallest_step_m": float(step.min()),
        "largest_step_m": float(step.max()),
        "ipopt_status": solution.status,
        "solves": solves,
    }
    if by_time or (np.isfinite(problem.objective.target) and solution.multiplier > 0.0):
        solver["lagrange_multiplier_w"] = solution.multiplier if by_time else 1.0 / solution.multiplier
    profile = profile_from_table(problem, table, nodal(segments, brake_samples))
    if solution.balance_j is not None and solution.above_w is not None and solution.below_w is not None:
        profile["w_prime_balance_j"] = program_w_prime_balance(problem, program, solution.time_s, v)
        _, w0 = critical_power(problem)
        charged = np.minimum(solution.balance_j[1:], solution.balance_j[:-1]) > W_PRIME_RTOL * w0
        overlap = np.minimum(solution.above_w, solution.below_w)[charged]
        solver["w_prime"] = {
            "formulation": "power split above and below CP, both non-negative; no smoothing",
            # The program's b against Skiba's equation integrated exactly for the plan's power [J].
            "program_balance_error_j": float(np.max(np.abs(solution.balance_j - profile["w_prime_balance_j"]))),
            # Power both above and below CP on one interval where W' is left [W]: zero where the lifting is exact.
            "largest_overlap_w": float(overlap.max()) if overlap.size else 0.0,
        }
    return Plan(problem, float(solution.time_s[-1]), float(solution.energy_j[-1]), solution.multiplier,
                phases, profile, program, solver)


def _verify(plan: Plan) -> dict[str, float]:
    """Re-simulate the plan and check it (:func:`~optivelo.ride.verify.verify_plan`, then the balance of W').

    The balance of W' is integrated along the verification's own re-simulation
    (:func:`~optivelo.ride.verify.verification_ride`, the ride the other checks
    use), not the engine's.

    A free finishing speed is checked as the plan's own, and ``min-time`` for a
    critical-power rider against the energy the plan spends (a budget, not a
    target): ``verify_plan`` checks both against the problem.

    Raises
    ------
    VerificationError
        If the re-simulation disagrees, or its balance of W' falls below
        ``-W_PRIME_RTOL W'_0``.
    """
    problem = plan.problem
    checked = problem
    if problem.objective.free_end_speed:
        end_mps = float(plan.profile["speed_mps"][-1])  # a finish at the floor may round a hair below it
        checked = replace(checked, boundary=problem.boundary.with_finish(end_mps))
    if problem.objective.kind == "min-time" and problem.rider.has_w_prime:
        checked = replace(checked, objective=Objective.min_time(plan.energy_j))
    if not problem.rider.has_w_prime:
        return verify_plan(replace(plan, problem=checked), tolerances=TOLERANCES)
    ride = verification_ride(plan)  # once, for both checks
    report = verify_plan(replace(plan, problem=checked), tolerances=TOLERANCES, ride=ride)
    return {**report, **check_w_prime_balance(plan, ride, W_PRIME_RTOL)}


def solve_collocation(
    problem: Problem, options: CollocationOptions | None = None, finish: Callable[[Plan], Plan] | None = None
) -> Plan:
    """Solve Problem 1 or 2 by direct transcription and return the verified plan.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance, wind, boundary speeds and objective; with a
        critical-power rider, also the balance of W' (see the module).
    options : CollocationOptions, optional
        Mesh and solver settings; the defaults by default.
    finish : callable, optional
        ``Plan -> Plan``: the plan returned for the engine's plan, re-simulated and
        checked, raising :class:`~optivelo.errors.VerificationError` where it fails
        (the standing start's launch joined to it and the whole verified,
        :func:`~optivelo.engines.launch.solve_from_standing`): it replaces the check of
        the engine's own plan, so that the ride is re-simulated once, and a failure is
        repaired on the mesh as the engine's own would be. For a critical-power rider
        the engine's own check (with the balance of W') still comes first, unless
        ``finish`` checks the balance of the joined ride itself
        (:attr:`~optivelo.engines.launch.JoinedCheck.checks_w_prime`).

    Returns
    -------
    Plan
        Phases, profile and multiplier on the final mesh (with ``brake_force_n``
        and ``brake_work_j`` for a rider with brakes); re-simulated and checked
        by :func:`~optivelo.ride.verify.verify_plan` with :data:`TIME_RTOL`,
        :data:`ENERGY_RTOL` and :data:`SPEED_TOLERANCE_MPS` before it is returned,
        and, for a critical-power rider, the re-simulated balance of W' checked to
        stay above ``-W_PRIME_RTOL W'_0`` (the profile's ``w_prime_balance_j``).

    Raises
    ------
    InputError
        ``min-time`` with neither an energy nor a W' budget; a speed limit below
        the floor, ``v_A`` or ``v_B`` (naming ``course.speed_limit_mps``).
    InfeasibleError
        The target cannot be met: the time is shorter than the fastest possible
        ride (or than the critical-power rider's fastest, or the fastest within
        the speed limit) or longer than the floor allows, the energy is more than
        the fastest ride spends or too little to finish, or ``v_B`` cannot be
        reached; a rider without brakes cannot slow to ``v_B`` at the foot of a
        descent or keep to the speed limit down one.
    SolverError
        IPOPT stops without a solution for another reason; it carries IPOPT's
        return status.
    VerificationError
        The re-simulated plan disagrees with the solution beyond the tolerances,
        after up to :data:`MESH_REPAIRS` repairs of the mesh.
    """
    started = time.perf_counter()
    options = options or CollocationOptions()
    check_before_solving(problem)
    course = problem.course
    ramps = limit_ramp_ends(problem)
    ends = np.concatenate([[course.start_m, course.end_m], ramps])
    transcription = Transcription(problem, options)
    fastest = problem.rider.has_w_prime and problem.objective.kind == "min-time" and not np.isfinite(
        problem.objective.target)
    if fastest:  # the cold solve's barrier kept above the infeasibility, MUMPS's scalings off
        transcription.ipopt_settings = dict(FASTEST_IPOPT)
    solution: Solution | None = None
    solves: list[dict[str, Any]] = []
    # without W' a refined solve always follows: the first solves only search (SEARCH_TOLERANCE; looser at corners)
    search_tolerance = CORNER_SEARCH_TOLERANCE if ramps.size > CORNER_RAMPS else SEARCH_TOLERANCE
    searching = options.tolerance if problem.rider.has_w_prime else max(options.tolerance, search_tolerance)
    for _ in range(options.refinements + 1):
        clusters = ends if solution is None else np.concatenate([ends, switching_points(solution)])
        mesh = _mesh(problem, options, clusters)
        start = _coarse_start(transcription, mesh, solves) if solution is None and fastest else None
        solution = _timed_solve(transcription, mesh, solution.on(mesh) if solution is not None else start, solves,
                                tolerance=searching)
    assert solution is not None
    if problem.rider.has_w_prime:  # W': the first plan, where it passes its check, is the plan (see below)
        first = _accepted_first(transcription, solution, solves, started, acceptance(problem, finish))
        if first is not None:
            return first
    refined = refined_search_mesh(problem, solution, options)
    if refined is None and searching > options.tolerance:  # nothing to refine: converged on the same mesh
        refined = corners_regraded(problem, solution.distance_m)
    if refined is not None:
        solution = _timed_solve(transcription, refined, solution.on(refined), solves, refined=True)
    objective = problem.objective
    spent = float(solution.energy_j[-1])
    if objective.kind == "min-time" and not problem.rider.has_w_prime and spent < objective.target * (1 - ENERGY_RTOL):
        raise InfeasibleError(
            f"objective.energy_j = {objective.target:g} J ({format_energy(objective.target)}) is more than the "
            f"fastest ride spends, {spent:.1f} J ({format_energy(spent)})",
            limit=spent,
        )
    plan = verified_plan(transcription, solution, solves, started, acceptance(problem, finish))
    plan.solver["seconds"] = time.perf_counter() - started
    return plan


def check_before_solving(problem: Problem) -> None:
    """The checks of ``problem`` before any IPOPT solve: the rider for the objective, the slowest time, the brakes.

    Raises
    ------
    InputError, InfeasibleError
        As :func:`solve_collocation` says.
    """
    problem.objective.check_rider(problem.rider)
    check_slowest_time(problem)
    check_unbraked_limit(problem)
    check_unbraked_finish(problem)


def _tell_solved(transcription: Transcription, solution: Solution) -> None:
    """Tell :data:`SOLVED`, where set, of the last solution of a plan the engine returns."""
    told = SOLVED.get()
    if told is not None:
        told(transcription, solution)


def _self_verified(plan: Plan) -> Plan:
    """The plan with the report of its check (:func:`_verify`)."""
    return replace(plan, verification=_verify(plan))


def acceptance(problem: Problem, finish: Callable[[Plan], Plan] | None) -> Callable[[Plan], Plan]:
    """The check that turns the engine's plan into the plan returned (see ``finish`` of :func:`solve_collocation`)."""
    if finish is None:
        return _self_verified
    if not problem.rider.has_w_prime or (isinstance(finish, JoinedCheck) and finish.checks_w_prime):
        return finish
    return lambda plan: finish(_self_verified(plan))


def _accepted_first(
    transcription: Transcription,
    solution: Solution,
    solves: list[dict[str, Any]],
    started: float,
    accept: Callable[[Plan], Plan],
) -> Plan | None:
    """A critical-power rider's plan of the first solve if it passes ``accept`` (:func:`verified_plan`); else ``None``.

    The refined solve (graded towards the switching points, split where the
    trapezoidal rule misses the program's fixed controls) exists to make the plan
    pass its re-simulation; where the first plan already passes it -- time, energy,
    speeds and the re-simulated balance of W', to the same tolerances -- a second
    solve on a mesh of some twice the intervals would move the time by far less
    than those tolerances: measured for the fastest ride of issue 13's rider
    (83 kg, CP 410 W, W' 22 kJ), 2e-6 of the time on 10 km of rolling hills and
    8e-7 on 40 km, where it took 43 and 53 more IPOPT iterations (about as long as
    the first solve).

    Without W' the first plan is refined all the same: where it passes (Fig. 3, 4,100
    intervals) its switches lie anywhere inside their intervals of the first mesh, 4.0 m
    from the exact engine's where the refined plan's lie within 0.8 m (measured 2026-12-18).
    """
    problem = transcription.problem
    try:
        plan = accept(_plan(problem, solution, solves, time.perf_counter() - started))
    except VerificationError:
        return None
    _tell_solved(transcription, solution)
    plan.solver["seconds"] = time.perf_counter() - started
    return plan


def verified_plan(
    transcription: Transcription,
    solution: Solution,
    solves: list[dict[str, Any]],
    started: float,
    accept: Callable[[Plan], Plan] = _self_verified,
) -> Plan:
    """The verified plan of a solution: repaired (:func:`repaired_mesh`) and solved again while it fails.

    ``solves`` (one record per IPOPT solve) gains the repairs' and is the plan's ``solver["solves"]``;
    ``started`` is when the engine started (:func:`time.perf_counter` [s]). :data:`SOLVED`, where set,
    is told of the last solution. ``accept`` checks the engine's plan and returns the plan to return
    (by default the plan itself with its check, :func:`_verify`; see ``finish`` of
    :func:`solve_collocation`); a failure is repaired on the engine's own plan.

    Raises
    ------
    VerificationError
        If the plan still fails after :data:`MESH_REPAIRS` repairs, or fails where
        a repair cannot help (a stop, or a check that the repair does not make).
    """
    problem = transcription.problem
    plan = _plan(problem, solution, solves, time.perf_counter() - started)
    try:
        plan = accept(plan)
    except VerificationError:
        for repair in range(1, MESH_REPAIRS + 1):
            mesh = repaired_mesh(plan)
            if mesh is None:
                break
            solution = _timed_solve(transcription, mesh, solution.on(mesh), solves,
                                    repair=repair)
            plan = _plan(problem, solution, solves, time.perf_counter() - started)
        plan = accept(plan)
    _tell_solved(transcription, solution)
    return plan


def _coarse_start(transcription: Transcription, mesh: FloatArray, solves: list[dict[str, Any]]) -> Guess | None:
    """The start of a fastest ride's first solve on ``mesh`` [m]: the solve of its coarse mesh, or ``None``.

    The coarse mesh (:func:`coarsened` to about :data:`FASTEST_COARSE_STEP_M`) is solved cold
    where it keeps at most :data:`FASTEST_COARSE_SHARE` of the intervals; its record in
    ``solves`` is marked ``coarse=True``. Where IPOPT stops without a solution there, ``None``:
    the mesh's own solve starts cold (and is what explains a failure).
    """
    largest_m = float(np.max(np.diff(mesh)))
    coarse = coarsened(mesh, max(round(FASTEST_COARSE_STEP_M / largest_m), 1))
    if coarse.size - 1 > FASTEST_COARSE_SHARE * (mesh.size - 1):
        return None
    try:
        return _timed_solve(transcription, coarse, None, solves, explain=False, coarse=True).on(mesh)
    except IpoptStopError:
        return None


def _timed_solve(
    transcription: Transcription,
    mesh: FloatArray,
    guess: Guess | None,
    solves: list[dict[str, Any]],
    tolerance: float | None = None,
    explain: bool = True,
    **marks: Any,
) -> Solution:
    """:func:`_solve_on`, its record appended to ``solves``: intervals, iterations, status, wall and CPU seconds [s].

    ``marks`` are added to the record (``refined=True``, ``repair=k``). ``tolerance``, if
    given, is IPOPT's ``tol`` for this solve [-] (set over the transcription's
    ``ipopt_settings``), else the engine's (``options.tolerance``). Without ``explain``, an
    IPOPT stop raises :class:`IpoptStopError` as it is (no record).
    """
    wall, cpu = time.perf_counter(), time.process_time()
    settings = transcription.ipopt_settings
    if tolerance is not None:
        transcription.ipopt_settings = {**settings, "ipopt.tol": tolerance}
    try:
        solution = _solve_on(transcription, mesh, guess) if explain else transcription.solve(mesh, guess)
    finally:
        transcription.ipopt_settings = settings
    solves.append({"intervals": int(mesh.size - 1), "iterations": solution.iterations, "status": solution.status,
                   **marks, "seconds": time.perf_counter() - wall, "cpu_seconds": time.process_time() - cpu})
    return solution


def _solve_on(transcription: Transcription, mesh: FloatArray, guess: Guess | None) -> Solution:
    """One solve of the transcription on ``mesh`` [m]; an IPOPT stop explained (:func:`ipopt_failure`).

    Raises
    ------
    InfeasibleError, SolverError
        If IPOPT stops without a solution.
    """
    try:
        return transcription.solve(mesh, guess)
    except IpoptStopError as stop:
        options = transcription.options

        def fastest_s(problem: Problem) -> float:
            return solve_collocation(problem, options).time_s

        raise ipopt_failure(transcription.problem, stop.status, fastest_s) from None


CORNER_RAMPS = 20
"""Beyond this many ends of a speed limit's steep ramps, the mesh is graded towards them from a coarser step [-]."""
CORNER_FIRST_STEP_M = 1.0
"""First step of the mesh at the ends of a speed limit's ramps beyond :data:`CORNER_RAMPS` of them [m], for a
critical-power rider (growing by ``options.growth``), whose first plan is the plan where it passes its check.

No refined solve grades such a plan's switches (where it brakes onto a corner and leaves it), so its time rests
on the steps near the corners: graded more coarsely, the plan still passes its check in one solve, but it is
slower. Measured 2026-12-18 for issue 13's fastest ride (one solve each, IPOPT's CPU, load 2-5; the time
against the plan on a 1.25 m mesh, before -> coarser): Edge 810 8,350 intervals, 62 iterations, 3.4 s,
+1.3e-7 -> from 0.5 m by 1.5 6,159, 61, 2.4 s, +6.1e-5 (the whole command: CPU 0.80x, paired); by 1.3 +4.2e-5;
by 1.2 7,535, 64, 3.3 s, +1.9e-5; from 1 m by 1.5 5,607, 57, 2.1 s, +8.1e-5. The 2015-10-13 recording
3,548 intervals, +9.3e-5 -> from 0.5 m by 1.5 2,326, +1.9e-4; by 1.2 +1.5e-4; by 1.15 3,707, +9.8e-5;
from 1 m by 1.15 3,088, +1.3e-4; from 2 m by 1.1 +1.4e-4. Against the 2.5 m mesh's plan, from 0.5 m by 1.5:
garmin-edge-500 +5.4e-5 (before -1.2e-5), korita part 1 +7.3e-5 (+2.8e-5; a refined solve either way)."""
SEARCH_CORNER_FIRST_STEP_M = 1.0
"""First step of the mesh at the ends of a speed limit's ramps beyond :data:`CORNER_RAMPS` of them [m], without W'
(the search solve, which a refined solve follows; see :data:`SEARCH_CORNER_GROWTH` and
:data:`REFINED_CORNER_FIRST_STEP_M`)."""
REFINED_CORNER_FIRST_STEP_M = 0.25
"""First step at the ends of a speed limit's ramps beyond :data:`CORNER_RAMPS` of them on the refined mesh [m],
without W' (growing by :data:`SEARCH_CORNER_GROWTH`; :func:`corners_regraded`).

The search solve only finds where the rider brakes onto a corner and leaves it, so its mesh is graded
towards the ramps from :data:`SEARCH_CORNER_FIRST_STEP_M` = 1 m; the refined mesh, made from the search's,
is graded towards them again from this finer step, where the rider leaves a corner along the limit's ramp
at full power. Measured 2026-12-18 (Problem 1 at 20, 28 and 36 km/h on the eight recorded courses of
the corpus and the package: Edge 810, the same four times over, garmin-edge-500, 2015-10-13, fenix-5,
4078723797, korita parts 1 and 2; in-process, two such runs side by side; before, from 0.5 m and no
second grading -> now): 59.4 s -> 51.9 s for the 24 plans, 53 -> 52 IPOPT solves (the mesh repairs of
garmin-edge-500 and 4078723797 at 20 km/h gone, one of 4078723797 at 36 km/h new), Edge 810 at 28 km/h
0.97 -> 0.93 s (5,607 + 7,801 intervals, 23 + 24 iterations, against 6,159 + 7,617, 25 + 26); the
energies within 2.5e-5 of before, Edge 810's at 1:30:00 closer to a 1.25 m mesh's (2.6e-5 above it
before). From 1 m by 1.5 without the second grading, the 166 km and garmin-edge-500 plans needed mesh
repairs at corners' exits (the re-simulated rider behind the plan by 0.0101-0.017 m/s, where holding the
limit's ramp inside a 0.5 m interval asks for more than full power)."""
SEARCH_CORNER_GROWTH = 1.5
"""Ratio of neighbouring steps away from the ends of a speed limit's ramps beyond :data:`CORNER_RAMPS` of them,
without W' [-].

From :data:`SEARCH_CORNER_FIRST_STEP_M` by 1.5 the steps reach the grid's 10 m some 21 m either side of a
corner's ramp (some 25 m from 0.5 m, before :data:`REFINED_CORNER_FIRST_STEP_M`), by A's and B's growth of
1.1 from 1 m (as before, and still for a critical-power rider) some 90 m away. Without W' the search
solve only finds where the rider brakes onto a corner's limit and leaves it: the refined mesh, made from
the search's, grades those switches from ``switch_first_step_m`` (:func:`refined_mesh`), and
:func:`corners_regraded` grades the ramps again. Measured 2026-12-18 with the search's grading from 0.5 m
(Problem 1, in-process, IPOPT's CPU of the solves, load 6-13, so single runs; before -> then): the 41 km
Edge 810 recording at 1:30:00 8,350 + 9,955 intervals, 28 + 29 iterations, 1.73 s -> 6,159 + 7,664, 26 + 27, 1.09 s; at
28 km/h 1.58 -> 1.14 s; the ride four times over (166 km, 28 km/h) 7.72 -> 5.14 s (two solves each);
garmin-edge-500 5.32 -> 3.42 s; 4078723797 6.36 -> 3.54 s; 2015-10-13 0.60 -> 0.36 s; korita part 1
3.60 s (one mesh repair) -> 2.83 s (two), part 2 1.60 s -> 1.59 s (one repair, none before). The energy
of Edge 810's plan is 2.6e-5 above that on a 2.5 m mesh (by 1.1 from 1 m: 2.7e-6), at 1:30:00 and at
28 km/h. From 1 m by 1.5 the energy stayed within 3e-7 of 1.1's, but the 166 km and garmin-edge-500
plans then needed a mesh repair (the speed 0.012 m/s off at a corner's exit); from 0.5 m by 1.4, korita
part 2 one (1.93 s); by 1.3 from 1 m, the energy 1.9e-5 above the 2.5 m mesh's and korita's repairs.
"""


def _mesh(problem: Problem, options: CollocationOptions, clusters_m: FloatArray) -> FloatArray:
    """The mesh of one solve [m]: the course grid (:func:`aligned_mesh`) unless a coarser step is asked for.

    The largest step is the course over ``options.intervals``, or
    ``options.max_step_m`` (:data:`W_PRIME_MAX_STEP_M` for a critical-power
    rider), whichever is less; at most the grid's step, the grid is the mesh.
    Beyond :data:`CORNER_RAMPS` ends of a speed limit's ramps (the corners of a
    recorded course), the mesh is graded towards those from :data:`SEARCH_CORNER_FIRST_STEP_M` by
    :data:`SEARCH_CORNER_GROWTH` (for a critical-power rider from :data:`CORNER_FIRST_STEP_M` by
    ``options.growth``).
    """
    course = problem.course
    grid = course.distance_m
    grid_step = float(np.max(np.diff(grid)))
    max_step = grid_step if options.intervals is None else course.length_m / options.intervals
    if options.max_step_m is not None or problem.rider.has_w_prime:
        max_step = min(max_step, W_PRIME_MAX_STEP_M if options.max_step_m is None else options.max_step_m)
    if max_step <= grid_step * (1.0 + 1e-9):
        ramps = limit_ramp_ends(problem)
        if ramps.size <= CORNER_RAMPS:
            return aligned_mesh(grid, clusters_m, options.first_step_m, options.growth, max_step)
        # many ramps (the corners of a recorded course): graded towards them from a coarser first step
        rest = np.concatenate([[course.start_m, course.end_m], clusters_m[~np.isin(clusters_m, ramps)]])
        mesh = aligned_mesh(grid, rest, options.first_step_m, options.growth, max_step)
        first_m, growth = ((CORNER_FIRST_STEP_M, options.growth) if problem.rider.has_w_prime
                           else (SEARCH_CORNER_FIRST_STEP_M, SEARCH_CORNER_GROWTH))
        return _graded_towards(mesh, ramps, first_m, growth)
    return graded_mesh(course.start_m, course.end_m, clusters_m, options.first_step_m, options.growth, max_step)


def corners_regraded(problem: Problem, mesh_m: FloatArray) -> FloatArray:
    """The refined ``mesh_m`` [m] graded again at a speed limit's ramp ends (:data:`REFINED_CORNER_FIRST_STEP_M`).

    Only beyond :data:`CORNER_RAMPS` ramp ends and without W' (where the search's mesh was graded
    towards them from the coarser :data:`SEARCH_CORNER_FIRST_STEP_M`); else ``mesh_m`` itself.
    """
    ramps = limit_ramp_ends(problem)
    if problem.rider.has_w_prime or ramps.size <= CORNER_RAMPS:
        return mesh_m
    return _graded_towards(mesh_m, ramps, REFINED_CORNER_FIRST_STEP_M, SEARCH_CORNER_GROWTH)


def refined_search_mesh(problem: Problem, solution: Solution, options: CollocationOptions) -> FloatArray | None:
    """The mesh of the refined solve after a search solve ``solution`` [m]; ``None`` where nothing needs refining.

    The search's mesh split where the trapezoidal rule misses the ride of the fixed controls
    (:func:`split_parts`), graded at the estimated switches (:func:`refined_mesh`) and at a
    recorded course's corners (:func:`corners_regraded`): the refined mesh of :func:`solve_collocation`
    and of :mod:`~optivelo.engines.collocation.least`'s priced solves.
    """
    parts = split_parts(problem, solution, fixed_intervals(solution))
    refined = refined_mesh(solution, parts, switch_estimates(solution), options.switch_first_step_m,
                           options.switch_growth)  # fmt: skip
    return None if refined is None else corners_regraded(problem, refined)


def _graded_towards(mesh_m: FloatArray, ends_m: FloatArray, first_m: float, growth: float) -> FloatArray:
    """``mesh_m`` [m] with nodes graded towards each of ``ends_m`` [m] from ``first_m`` [m] by ``growth`` [-]."""
    graded = [graded_around(mesh_m, end, first_m, growth) for end in ends_m.tolist()]
    return np.unique(np.concatenate([mesh_m, *graded]))


def initial_mesh(problem: Problem, options: CollocationOptions | None = None) -> FloatArray:
    """The mesh of the engine's first solve of ``problem`` [m] (graded towards A, B and a speed limit's ramps)."""
    course = problem.course
    ends = np.concatenate([[course.start_m, course.end_m], limit_ramp_ends(problem)])
    return _mesh(problem, options or CollocationOptions(), ends)
