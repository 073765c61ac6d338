"""Warm re-plans: the same course, rider and kind of objective, another target, from the last solution.

The page's target-time slider asks for plan after plan that differ only in the
target time (or energy). :func:`resolve` solves such a problem on the mesh of
the previous plan (graded again around its switches, :func:`_regraded`), IPOPT
started from that plan's primal and dual values near the end of the barrier's path
(:data:`WARM_IPOPT`), and checks the plan as the engine does
(:func:`~optivelo.engines.collocation.solve.verified_plan`: re-simulated, its
mesh repaired where it fails). A plan is a plan of the new target to the engine's
tolerances (its time and energy within :data:`~optivelo.engines.collocation.options.TIME_RTOL`
and :data:`~optivelo.engines.collocation.options.ENERGY_RTOL` of a cold plan's): IPOPT
converges to the same tolerance on either mesh, both fine enough for the re-simulation.

What a re-plan starts from is a :class:`WarmStart`, kept from any collocation
solve run inside :func:`recording` (a cold plan or a re-plan). Where the warm
start gives no verified plan -- IPOPT stops (the target beyond the reach of the
ride), the re-simulation disagrees, a check before the solve refuses the target --
:func:`resolve` raises :class:`WarmStartError`, and the caller plans cold, which
gives the cold path's answer, whatever it is.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.engines.collocation.mesh import graded_around
from optivelo.engines.collocation.options import (
    ENERGY_RTOL,
    SPEED_TOLERANCE_MPS,
    TIME_RTOL,
    CollocationOptions,
)
from optivelo.engines.collocation.program import switch_estimates
from optivelo.engines.collocation.solve import SOLVED, acceptance, check_before_solving, verified_plan
from optivelo.engines.collocation.transcription import Duals, Guess, IpoptStopError, Solution, Transcription
from optivelo.engines.launch import solve_from_standing
from optivelo.errors import BudgetExceededError, OptiveloError
from optivelo.model.problem import Problem
from optivelo.ride.plan import Plan

__all__ = [
    "PREVIEW_GRADING",
    "PREVIEW_IPOPT",
    "PREVIEW_TOLERANCE",
    "WARM_IPOPT",
    "WARM_MAX_ITERATIONS",
    "Recording",
    "WarmStart",
    "WarmStartError",
    "recording",
    "resolve",
]

_PUSH = 1e-6
"""IPOPT's initial barrier parameter and its pushes of the warm start's primal and dual values off their bounds [-]."""
WARM_MAX_ITERATIONS = 150
"""IPOPT's iteration limit of a re-plan [-]: beyond it the target is far from the previous one, and a cold plan
is the surer way (measured on the 41 km Edge 810 recording: 34 to 42 iterations for a minute either way)."""
WARM_IPOPT: dict[str, Any] = {
    "ipopt.mu_strategy": "monotone",
    "ipopt.mu_init": _PUSH,
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": _PUSH,
    "ipopt.warm_start_bound_frac": _PUSH,
    "ipopt.warm_start_slack_bound_push": _PUSH,
    "ipopt.warm_start_slack_bound_frac": _PUSH,
    "ipopt.warm_start_mult_bound_push": _PUSH,
    "ipopt.max_iter": WARM_MAX_ITERATIONS,
}
"""IPOPT's options for a re-plan, set over the engine's.

With ``warm_start_init_point`` IPOPT pushes the start off the bounds by its
``warm_start_*`` options (1e-3 by default), not by ``bound_push``: at 1e-3 a warm
start on the 41 km Edge 810 recording (12,062 intervals) took 55 to 61
iterations for a minute either side of 1:30:00, as many as a cold solve. At 1e-6,
with the monotone rule from ``mu = 1e-6``: 35 (a minute slower) and 40 (faster);
the adaptive rule from 1e-9 took 22 and 75, from 1e-6 30 and 45.

The engine's tolerance (1e-10) is kept: its barrier passes 1e-6, 1e-9 and 1e-11, some
12 iterations each, and a looser ``tol`` saves some (measured 2026-12-18, 12,264 intervals, a minute
either side of 1:30:00: 38 and 37 iterations; ``tol`` 1e-8 from ``mu`` 1e-7, 24 and 24; 1e-7, 20 and 20,
the energy within 1.5e-6 of 1e-10's), but it leaves controls up to 1e-3 off their bounds: the
plan's phases change (on 1:31:00, 52 switches of the kind of control at 1e-10, 269 at 1e-8, 143 at 1e-7;
braking on 140, 262 and 453 intervals), and the next re-plan grades its mesh around each of them.
Pushes of 1e-7 or 1e-9 in place of 1e-6, and ``mu`` from 1e-9 or 1e-11, took as many iterations or more.

Why a re-plan takes as many iterations as a cold solve (measured 2026-12-18, load 3-6): the start is not
lost on its way to IPOPT -- a solution re-solved on its own mesh, target and multipliers takes 3
iterations from ``mu = 1e-11`` (Edge 810 1:30:00, 9,955 intervals) -- but ``mu = 1e-6`` drives it back
into the interior, and the monotone rule then takes it down again stage by stage (33 iterations from
that same solution: about 7 at 1e-6, 14 at 1e-9, 8 at 1e-11). Started from a smaller ``mu``, a new
target's start is blocked instead: a few controls that change their bound (on Edge 810 a cruise at 1 W
at 34.1 km, ``eta`` 1e-3, that becomes a coast; the speed at the limits of the corners with their
brakes) ask for steps of order one across their bound, and the fraction-to-the-boundary rule cuts the
first steps to some 1e-3 of their length (from 1e-6 too: the first 10 of the 41 iterations of 1:31:00),
so that ``mu`` from 1e-8 to 1e-11 took 38-89. Tried on re-plans a minute either side of 1:30:00 of Edge
810, 3:30:00 -> 3:32:00 of garmin-edge-500 and 0:25:00 -> 0:26:00 of 2015-10-13 (monotone 1e-6: 41, 48,
52, 27): the adaptive rule with the probing oracle from 1e-9 with pushes of 1e-9 (30, 37, 34, 24, but 81
against the monotone rule's 60 on the page's slider let go at 1:33:00 after a drag to 1:34:00, and each
iteration some 20 % dearer: the worker's CPU of ``bench_web.py``'s drag 2.06 s -> 1.98 s); with the
quality-function oracle (76, 89, 118, 18); the probing oracle from 1e-6 to 1e-10; the bound multipliers
raised to ``mu`` over their gap (44 from 1e-6, 39 from 1e-8, 105 from 1e-11, on 1:31:00);
``barrier_tol_factor`` 100 to 1e4 (43-45; 39 with a faster fall of ``mu``); a secant prediction from the
two previous plans (44 monotone, 53 probing, against 39); the start's kinetic energy re-solved at the
mesh's new nodes (:meth:`~optivelo.engines.collocation.transcription.Solution.on`: the same iterations).
"""


PREVIEW_TOLERANCE = 1e-8
"""IPOPT's ``tol`` of a preview (:func:`resolve` with ``preview``), and its barrier parameter's start [-].

A preview is the plan the web page shows while its target-time slider is dragged: a plan of that
target, re-simulated and checked with the engine's tolerances as any plan is, but IPOPT stops once
the scaled program's error is below 1e-8 instead of 1e-10. Its energy lies within some 2e-6 of the
full plan's (the check allows 1e-4); its controls may stay up to 1e-3 off their bounds, so that its
phases can hold short cruises a full plan rides at a bound. Measured 2026-12-18 (in-process, the 41 km
Edge 810 recording, a drag from 1:30:00 to 1:34:00 a minute at a time, load 8-10 so CPU only): 18-21
iterations a preview instead of 39-46 (the monotone rule from ``mu = 1e-8`` needs two barrier stages,
not four), no mesh repair, the energies 1.1e-6 to 2.2e-6 above the full re-plans'. At 1e-7 (from
``mu = 1e-7``) 15-22 iterations, but the spurious switches of its mixed controls graded the next meshes
from 13,362 to 43,963 intervals with a repair; from the first plan each time instead (not chained), a
drag 4 minutes away failed its warm start and was planned cold.
"""
PREVIEW_IPOPT: dict[str, Any] = {**WARM_IPOPT, "ipopt.tol": PREVIEW_TOLERANCE, "ipopt.mu_init": PREVIEW_TOLERANCE}
"""IPOPT's options for a preview, set over the engine's: :data:`WARM_IPOPT` to :data:`PREVIEW_TOLERANCE`."""
PREVIEW_GRADING = (0.2, 1.2)
"""The first step [m] and the growth [-] of a preview's mesh around the warm start's switches (:func:`_regraded`).

A full re-plan grades them from 2 cm by 1.1 (some 65 nodes either side of each switch); a preview from
0.2 m by 1.2 (some 21): measured as :data:`PREVIEW_TOLERANCE` says, the drag's meshes 10,343 to 11,227
intervals instead of 13,362 to 17,085, none repaired (0.2 m by 1.5: one repair in four; 0.5 m by 1.3:
two). Tried without a gain: ``mu`` from 1e-9 (17-21 iterations, the same CPU within the noise); a
preview's mesh built afresh from the course grid with the corners graded from 2 m by 1.2 instead of the
warm start's (7,647 intervals, but the refined solve's splits lost: 489 phases, then repairs, 3,747 phases
and 20,689 intervals on the second preview).
"""


class WarmStartError(Exception):
    """The warm start gave no verified plan (see the module): plan cold."""


@dataclass(frozen=True)
class WarmStart:
    """What a re-plan starts from: the last solution of a collocation solve and the program it solved.

    Picklable (arrays and numbers), so that a server can keep it between the processes of its solves.

    Attributes
    ----------
    solution : Solution
        On its mesh, with IPOPT's multipliers (``duals``).
    kind : str
        The objective's kind, ``"min-energy"`` or ``"min-time"``.
    free_end_speed : bool
        Whether the speed at B was free.
    time_scale_s, energy_scale_j : float
        The scales of its program [s, J]: the multipliers are those of the scaled program.
    options : CollocationOptions
        The engine's settings it was solved with.
    """

    solution: Solution
    kind: str
    free_end_speed: bool
    time_scale_s: float
    energy_scale_j: float
    options: CollocationOptions

    @classmethod
    def of(cls, transcription: Transcription, solution: Solution) -> WarmStart:
        """The warm start of ``solution``, a solution of ``transcription``."""
        objective = transcription.problem.objective
        return cls(solution, objective.kind, objective.free_end_speed, transcription.time_scale_s,
                   transcription.energy_scale_j, transcription.options)  # fmt: skip


@dataclass
class Recording:
    """The warm starts of the collocation solves run inside :func:`recording`, the last one last."""

    kept: list[WarmStart] = field(default_factory=list)

    @property
    def last(self) -> WarmStart | None:
        """The warm start of the last solve, or ``None`` if none ran."""
        return self.kept[-1] if self.kept else None


@contextmanager
def recording() -> Iterator[Recording]:
    """Keep a :class:`WarmStart` of each plan the collocation engine returns inside the block (this thread only)."""
    kept = Recording()
    token = SOLVED.set(lambda transcription, solution: kept.kept.append(WarmStart.of(transcription, solution)))
    try:
        yield kept
    finally:
        SOLVED.reset(token)


def resolve(warm: WarmStart, problem: Problem, preview: bool = False) -> Plan:
    """The verified plan of ``problem`` from ``warm``, the last plan of the same course and rider with another target.

    Parameters
    ----------
    warm : WarmStart
        The previous plan's (from :func:`recording`).
    problem : Problem
        The same course, rider, resistance, wind and boundary as ``warm``'s problem, an objective of the
        same kind with another target; from standing, the launch (:func:`~optivelo.engines.launch.solve_from_standing`)
        first, as the engine does.
    preview : bool
        A preview: IPOPT stops at :data:`PREVIEW_TOLERANCE` (:data:`PREVIEW_IPOPT`) on a mesh graded
        by :data:`PREVIEW_GRADING`; the plan is checked as any other (``solver["preview"]`` is true).

    Returns
    -------
    Plan
        Re-simulated and checked as the engine's (``solver["warm_start"]`` says from what); inside
        :func:`recording`, its warm start is kept.

    Raises
    ------
    WarmStartError
        If ``problem`` is not such a problem, or the warm start gives no verified plan: a cold plan
        gives the answer (see the module).
    BudgetExceededError
        When the time budget (:mod:`optivelo.budget`) is spent.
    """
    objective = problem.objective
    if objective.kind != warm.kind or objective.free_end_speed != warm.free_end_speed:
        raise WarmStartError(f"a warm start of a {warm.kind} plan cannot start a {objective.kind} one")
    try:
        problem.objective.check_rider(problem.rider)
        if problem.boundary.standing_start:
            rolling = partial(_resolved, warm, preview=preview)  # the launch joined, the whole ride checked once
            return solve_from_standing(problem, rolling, TIME_RTOL, ENERGY_RTOL, SPEED_TOLERANCE_MPS, finishing=rolling)
        return _resolved(warm, problem, preview=preview)
    except BudgetExceededError:
        raise
    except OptiveloError as error:
        raise WarmStartError(f"the warm start gave no plan: {error}") from error


def _resolved(
    warm: WarmStart, problem: Problem, finish: Callable[[Plan], Plan] | None = None, preview: bool = False
) -> Plan:
    """The plan of a rolling ``problem`` on the warm start's mesh, from its solution (see :func:`resolve`).

    ``finish`` checks the plan in place of its own check, as in
    :func:`~optivelo.engines.collocation.solve.solve_collocation`.

    Raises
    ------
    WarmStartError
        If the course is not the warm start's, or IPOPT stops without a solution.
    """
    started = time.perf_counter()
    mesh = warm.solution.distance_m
    course = problem.course
    if not (np.isclose(mesh[0], course.start_m, rtol=0.0, atol=1e-9) and mesh[-1] == course.end_m):
        raise WarmStartError(f"the warm start's mesh covers {mesh[0]:g} to {mesh[-1]:g} m, the course "
                             f"{course.start_m:g} to {course.end_m:g} m")  # fmt: skip
    check_before_solving(problem)
    options = warm.options
    grading = PREVIEW_GRADING if preview else (options.first_step_m, options.growth)
    mesh = _regraded(warm, *grading)
    transcription = Transcription(problem, options)
    transcription.ipopt_settings = dict(PREVIEW_IPOPT if preview else WARM_IPOPT)
    try:
        solution = transcription.solve(mesh, _guess(warm, transcription, mesh))
    except IpoptStopError as stop:
        raise WarmStartError(f"IPOPT stopped from the warm start: {stop.status}") from None
    solves: list[dict[str, Any]] = [{"intervals": int(mesh.size - 1), "iterations": solution.iterations,
                                     "status": solution.status, "warm": True,
                                     "seconds": time.perf_counter() - started}]  # fmt: skip
    objective = problem.objective
    spent = float(solution.energy_j[-1])
    if objective.kind == "min-time" and not problem.rider.has_w_prime and spent < objective.target * (1 - ENERGY_RTOL):
        raise WarmStartError("the energy given is more than the fastest ride spends")
    plan = verified_plan(transcription, solution, solves, started, acceptance(problem, finish))
    plan.solver["seconds"] = time.perf_counter() - started
    plan.solver["warm_start"] = (
        f"re-planned on the mesh of the previous plan ({warm.kind}, target {_target_text(warm)}; graded again "
        "around its switches), "
        "IPOPT started from its primal and dual values"
        + (f"; a preview: IPOPT's tolerance {PREVIEW_TOLERANCE:g}" if preview else "")
    )
    if preview:
        plan.solver["preview"] = True
        solves[0]["preview"] = True
    return plan


def _target_text(warm: WarmStart) -> str:
    """The previous plan's target as it was met: its time [s] or its energy [J]."""
    solution = warm.solution
    if warm.kind == "min-energy":
        return f"{float(solution.time_s[-1]):.1f} s"
    return f"{float(solution.energy_j[-1]):.0f} J"


def _regraded(warm: WarmStart, first_step_m: float, growth: float) -> FloatArray:
    """The warm start's mesh [m], graded again around its switching points from ``first_step_m`` [m] by ``growth``.

    The engine's refined mesh grades its switches from ``switch_first_step_m`` by
    ``switch_growth`` (0.2 m by 1.5), fine for some 20 m either side; a new target moves the
    switches further, onto the coarse mesh, and the re-plan then misses its re-simulation
    and repairs its mesh. Graded as A and B are (2 cm by 1.1), the fine mesh reaches some
    100 m either side. Measured on the web page's slider (``bench_web.py``, the 41 km Edge
    810 recording, 2026-12-18, load 5-7): on the warm start's mesh as it was, 2 of the 4
    re-plans of the drag took two mesh repairs each (the worker's CPU 5.9 s median); graded
    again, none (38-43 iterations, 3.6 s median; 3.5 s before the refined mesh's grading
    changed, one repair in 4).

    The gradings of earlier re-plans stay in the mesh, so that it grows with every re-plan of a
    drag, and each iteration with it (measured 2026-12-18: Edge 810 from 9,955 intervals to
    13,362, 14,725, 16,048, 17,226 and 18,548 over five re-plans a minute apart; the 92.6 km
    garmin-edge-500 recording from 29,328 to 43,753 on the first).
    """
    solution = warm.solution
    mesh = solution.distance_m
    graded = [graded_around(mesh, switch, first_step_m, growth) for switch in switch_estimates(solution).tolist()]
    return np.unique(np.concatenate([mesh, *graded]))


def _guess(warm: WarmStart, transcription: Transcription, mesh: FloatArray) -> Guess:
    """The warm start's solution on ``mesh`` [m], its multipliers rescaled to ``transcription``'s program.

    The scales of the program follow the target (:class:`~optivelo.engines.collocation.transcription.Transcription`).
    A cost multiplied by ``a`` multiplies every multiplier by ``a``, a constraint multiplied by ``c``
    divides its own by ``c``: the cost is scaled by the energy (``min-energy``) or the time
    (``min-time``), the state equation's defects and the energy constraint by the energy, the time
    constraint by the time; the bounds and the defects of W' keep theirs.
    """
    guess = warm.solution.on(mesh)
    duals = guess.duals
    if duals is None:
        return guess
    energy = transcription.energy_scale_j / warm.energy_scale_j
    time_ratio = transcription.time_scale_s / warm.time_scale_s
    cost = 1.0 / energy if warm.kind == "min-energy" else 1.0 / time_ratio
    rows = duals.intervals["defects"] * cost
    rows[:, 0] *= energy
    intervals = {name: values * cost for name, values in duals.intervals.items() if name != "defects"}
    target = cost * (time_ratio if warm.kind == "min-energy" else energy)
    return replace(guess, duals=Duals({name: values * cost for name, values in duals.nodes.items()},
                                      {**intervals, "defects": rows}, duals.target * target))
