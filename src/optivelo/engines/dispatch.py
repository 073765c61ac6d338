"""Solve a :class:`~optivelo.model.problem.Problem` into a verified :class:`~optivelo.ride.plan.Plan`.

Each engine says what it handles: the exact engine lists what a problem asks
beyond Miele's construction (:func:`~optivelo.engines.exact.construction.beyond_exact`)
and refuses with :class:`~optivelo.errors.NotAdmissibleError` where its construction
does not reach; the collocation engine handles every problem the model states.
:func:`solve` dispatches on ``method``; no engine imports this module, and the
problem never imports an engine.
"""

from __future__ import annotations

import math
from functools import partial
from typing import TYPE_CHECKING

from optivelo.defaults import METHODS
from optivelo.engines.auto import collocation_reason, solve_auto
from optivelo.engines.bounds import check_proved_infeasible, full_power_sweep, least_energy_j
from optivelo.engines.exact.construction import solve_exact
from optivelo.engines.exact.free_finish import solve_exact_free_finish
from optivelo.errors import InfeasibleError, InputError, OptiveloError
from optivelo.model.problem import Problem
from optivelo.ride.plan import Plan

if TYPE_CHECKING:  # the collocation package imports CasADi
    from optivelo.engines.collocation.options import CollocationOptions
    from optivelo.engines.collocation.warm import WarmStart

__all__ = ["METHODS", "solve", "solve_warm"]


def solve(problem: Problem, method: str = "exact") -> Plan:
    """Solve the problem into a verified plan.

    Parameters
    ----------
    problem : Problem
        The paper's data set: course, rider, resistance, wind, boundary, objective.
    method : {"exact", "collocation", "auto"}
        ``"exact"``: Miele's construction as in the paper (boundary arcs at
        full power or coasting, and the singular cruise arc); a free finishing
        speed at the best one (:mod:`~optivelo.engines.exact.free_finish`).
        ``"collocation"``: direct transcription on a graded mesh, solved by
        IPOPT through CasADi; it also solves the critical-power rider and a
        free finishing speed.
        ``"auto"``: the exact engine where its construction applies, the
        collocation engine otherwise (a critical-power rider, a case the
        construction is foreseen not to cover before any shooting,
        :mod:`optivelo.engines.exact.admissible`, or any refusal of the exact
        engine that is not a proof, :mod:`optivelo.engines.auto`). Only a
        proved infeasibility is an answer. ``solver["method"]`` names the engine
        that ran and ``solver["auto_reason"]`` says why.
        Every method refuses a target that the full-power ride from A
        proves infeasible (:func:`~optivelo.engines.bounds.check_proved_infeasible`):
        the collocation method before it solves, and auto before it runs the
        collocation engine; the exact method (and auto's exact engine) where its
        engine refuses, since a verified exact plan that meets the target proves
        it feasible (the proof's refusal then replaces the engine's).
        A free finishing speed is Miele's at the best one
        (:mod:`~optivelo.engines.exact.free_finish`).

    Returns
    -------
    Plan
        A plan re-simulated through the state equation (eq. 8) and checked.

    Raises
    ------
    InputError
        For an unknown method, or ``min-time`` with neither an energy nor a W' budget.
    InfeasibleError, NotAdmissibleError
        When the target cannot be met, or the construction does not apply
        (``"exact"`` on a problem only the collocation engine solves, too).
    SolverError
        When IPOPT stops without a solution (``"collocation"``, ``"auto"``).
    """
    if method not in METHODS:
        raise InputError("method", f'must be "exact", "collocation" or "auto", got {method!r}')
    problem.objective.check_rider(problem.rider)
    if method == "auto":
        return solve_auto(problem, _collocation, _exact)
    if method == "collocation":
        check_proved_infeasible(problem)
        return _collocation(problem)
    try:
        return _exact(problem)
    except OptiveloError:
        proved = _proved_infeasible(problem)
        if proved is not None:  # a proof of infeasibility is the answer where there is one
            raise proved from None
        raise


def solve_warm(problem: Problem, method: str, warm: WarmStart | None, preview: bool = False) -> Plan:
    """:func:`solve`, from the warm start of the previous plan where the collocation engine would run.

    That is for ``"collocation"``, and for ``"auto"`` where it runs the collocation engine
    before any shooting (:func:`~optivelo.engines.auto.collocation_reason`), once the target
    is not proved infeasible. Where the warm start gives no plan
    (:class:`~optivelo.engines.collocation.warm.WarmStartError`), or there is none, the plan
    is :func:`solve`'s, and so is any error: the answer is the cold path's.

    Parameters
    ----------
    problem, method
        As :func:`solve`'s.
    warm : WarmStart or None
        The previous plan's of the same course and rider, with an objective of the same kind
        (:func:`~optivelo.engines.collocation.warm.recording`).
    preview : bool
        Re-plan from ``warm`` as a preview (:func:`~optivelo.engines.collocation.warm.resolve`): a
        verified plan of the target to a looser IPOPT tolerance. Without a warm start, the plan is
        :func:`solve`'s.
    """
    if warm is None or method not in ("auto", "collocation"):
        return solve(problem, method)
    problem.objective.check_rider(problem.rider)
    if _proved_infeasible(problem) is not None:
        return solve(problem, method)
    reason = collocation_reason(problem) if method == "auto" else None
    if method == "auto" and reason is None:
        return solve(problem, method)
    from optivelo.engines.collocation.warm import WarmStartError, resolve

    try:
        plan = resolve(warm, problem, preview=preview)
    except WarmStartError:
        return solve(problem, method)
    if reason is not None:
        plan.solver["auto_reason"] = reason
    return plan


def _proved_infeasible(problem: Problem) -> InfeasibleError | None:
    """The refusal of :func:`~optivelo.engines.bounds.check_proved_infeasible`, or ``None`` where it proves nothing."""
    try:
        check_proved_infeasible(problem)
    except InfeasibleError as proved:
        return proved
    return None


def _exact(problem: Problem) -> Plan:
    """Miele's construction; with a free finishing speed, at the best one (:mod:`.exact.free_finish`)."""
    return solve_exact_free_finish(problem) if problem.objective.free_end_speed else solve_exact(problem)


def _collocation(problem: Problem, settings: CollocationOptions | None = None) -> Plan:
    """Run the collocation engine with ``settings`` (its defaults by default; CasADi imported only here).

    Problem 2 with an energy goes through :func:`~optivelo.engines.collocation.least.solve_min_time`:
    near the least energy of any ride, or where the direct solve fails, that least energy is computed
    first, an energy below it refused and one above it planned through Problem 1 (corollary 1).
    """
    from optivelo.engines.collocation.least import collocation_plan, solve_min_time

    objective = problem.objective
    if objective.kind == "min-time" and math.isfinite(objective.target):
        bound_j = least_energy_j(problem, full_power_sweep(problem))
        return solve_min_time(problem, settings, partial(collocation_plan, options=settings), bound_j)
    return collocation_plan(problem, settings)
