"""Method ``"auto"``: the exact engine where its construction applies, the collocation engine otherwise.

Only a proved infeasibility is an answer (:func:`~optivelo.engines.bounds.check_proved_infeasible`,
run before the collocation engine, and where the exact engine refuses: a verified exact plan
that meets the target proves it feasible, so the full-power ride is not ridden for it, as
method ``"exact"`` does): every other refusal of the exact engine -- a case its
construction does not cover (:class:`~optivelo.errors.NotAdmissibleError`), or
a bracket edge of its search for the multiplier, which is a limit of the
construction and not of the rider, who may ride slower or brake -- hands the
problem to the collocation engine. Before any shooting,
:func:`~optivelo.engines.exact.admissible.exact_refusal` decides in milliseconds
whether the construction can cover the problem (the cruise the target suggests,
its steep sections and where the boundary arcs meet it): where it foresees a
refusal, the collocation engine runs at once.

Nor is the collocation engine's word that IPOPT finds no admissible ride an
answer (an :class:`~optivelo.errors.InfeasibleError` with ``proved=False``):
the engine runs again on a mesh of half the course grid's steps
(:data:`FINER_MESH`); where that finds no ride either, the refusal is a
:class:`~optivelo.errors.SolverError` that says it is no proof.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from optivelo.engines.bounds import check_proved_infeasible
from optivelo.engines.exact.admissible import exact_refusal
from optivelo.engines.exact.construction import beyond_exact, solve_exact
from optivelo.errors import InfeasibleError, NotAdmissibleError, OptiveloError, SolverError
from optivelo.model.problem import Problem
from optivelo.ride.plan import Plan

if TYPE_CHECKING:  # the collocation package imports CasADi
    from optivelo.engines.collocation.options import CollocationOptions

__all__ = ["EXACT_REASON", "FINER_MESH", "collocation_reason", "solve_auto"]

FINER_MESH = 0.5
"""The largest step of the collocation engine's second try, of the course grid's [-]."""

EXACT_REASON = (
    "The exact engine ran: Miele's construction as in the paper applies (boundary arcs, the cruise "
    "arc, full power or coasting through steep sections); it is exact to the integrator's tolerance."
)


def solve_auto(
    problem: Problem,
    collocation: Callable[[Problem, CollocationOptions | None], Plan],
    exact: Callable[[Problem], Plan] = solve_exact,
) -> Plan:
    """Solve by the exact engine where it applies, by ``collocation`` otherwise, and say why in ``solver``.

    Parameters
    ----------
    problem : Problem
        The problem; a proved infeasibility is refused before the collocation engine runs, and
        where the exact engine refuses (a verified exact plan proves the target feasible).
    collocation : callable
        The collocation engine, ``(problem, options) -> Plan`` (``None``: its default options).
    exact : callable
        The exact engine, ``problem -> Plan`` (the dispatcher's takes a free finish too).

    Raises
    ------
    InfeasibleError
        Only when proved (:func:`~optivelo.engines.bounds.check_proved_infeasible`),
        or as the collocation engine proves it; never the exact engine's refusals
        (:class:`~optivelo.errors.NotAdmissibleError`, or a bracket edge of its
        multiplier search), which hand the problem to the collocation engine.
    SolverError
        When the collocation engine stops without a solution; also where IPOPT
        finds no admissible ride on either mesh without a proof that none exists.
    """
    reason = collocation_reason(problem)
    if reason is None:
        try:
            plan = exact(problem)
        except (NotAdmissibleError, InfeasibleError) as error:
            check_proved_infeasible(problem)  # a proof is the answer where there is one
            reason = _refusal_reason(error)
        except OptiveloError:
            check_proved_infeasible(problem)
            raise
        else:
            plan.solver["auto_reason"] = EXACT_REASON
            return plan
    else:
        check_proved_infeasible(problem)
    plan = _collocation_plan(problem, collocation)
    plan.solver["auto_reason"] = reason
    return plan


def _refusal_reason(error: NotAdmissibleError | InfeasibleError) -> str:
    """Why the collocation engine runs after the exact engine's refusal ``error``."""
    if isinstance(error, NotAdmissibleError):
        return f"The collocation engine ran: the exact construction does not apply ({error})."
    return (
        "The collocation engine ran: the exact construction found no ride of its form "
        f"({error}), which does not prove that there is none."
    )


def collocation_reason(problem: Problem) -> str | None:
    """Why ``"auto"`` runs the collocation engine at once, before any shooting; ``None`` where it tries the exact one.

    The exact engine does not cover the problem (:func:`~optivelo.engines.exact.construction.beyond_exact`),
    or its construction is foreseen to refuse it (:func:`~optivelo.engines.exact.admissible.exact_refusal`).
    """
    beyond = beyond_exact(problem)
    if beyond:
        return f"The collocation engine ran: the exact engine {' and '.join(beyond)}."
    refusal = exact_refusal(problem)
    if refusal is not None:
        return f"The collocation engine ran: the exact construction does not apply ({refusal})."
    return None


def _collocation_plan(problem: Problem, collocation: Callable[[Problem, CollocationOptions | None], Plan]) -> Plan:
    """The collocation engine's plan; where IPOPT finds no ride without a proof, a second try on a finer mesh.

    Raises
    ------
    InfeasibleError
        Only a proved one (``proved``).
    SolverError
        Where neither try finds a ride and nothing proves that there is none.
    """
    from optivelo.engines.collocation.options import CollocationOptions

    try:
        return collocation(problem, None)
    except InfeasibleError as error:
        if error.proved:
            raise
        first = error
    step_m = FINER_MESH * float(np.max(np.diff(problem.course.distance_m)))
    try:
        plan = collocation(problem, CollocationOptions(max_step_m=step_m))
    except InfeasibleError as error:
        if error.proved:
            raise
        raise SolverError(
            f"no plan, and no proof that there is none: on the course grid and on steps of {step_m:g} m, {first}. "
            "Nothing bounds the target there (the fastest ride and the least energy allow it); try another "
            "target, or boundary.min_speed_mps",
            "no_admissible_ride",
        ) from error
    plan.solver["auto_retry"] = f"on steps of at most {step_m:g} m: on the course grid, {first}"
    return plan
