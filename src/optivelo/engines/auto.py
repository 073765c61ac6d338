"""Method ``"auto"``: the exact engine where its construction applies, the collocation engine otherwise.

Only a proved infeasibility is an answer (:func:`~optivelo.engines.bounds.check_proved_infeasible`,
run before any engine): every other refusal of the exact engine -- a case its
construction does not cover (:class:`~optivelo.errors.NotAdmissibleError`), or
a bracket edge of its search for the multiplier, which is a limit of the
construction and not of the rider, who may ride slower or brake -- hands the
problem to the collocation engine. Before any shooting,
:func:`~optivelo.engines.exact.admissible.exact_refusal` decides in milliseconds
whether the construction can cover the problem (the cruise the target suggests,
its steep sections and where the boundary arcs meet it): where it foresees a
refusal, the collocation engine runs at once.
"""

from __future__ import annotations

from collections.abc import Callable

from optivelo.engines.bounds import check_proved_infeasible
from optivelo.engines.exact.admissible import exact_refusal
from optivelo.engines.exact.construction import beyond_exact, solve_exact
from optivelo.errors import InfeasibleError, NotAdmissibleError
from optivelo.model.problem import Problem
from optivelo.ride.plan import Plan

__all__ = ["EXACT_REASON", "solve_auto"]

EXACT_REASON = (
    "The exact engine ran: Miele's construction as in the paper applies (boundary arcs, the cruise "
    "arc, full power or coasting through steep sections); it is exact to the integrator's tolerance."
)


def solve_auto(
    problem: Problem,
    collocation: Callable[[Problem], Plan],
    exact: Callable[[Problem], Plan] = solve_exact,
) -> Plan:
    """Solve by the exact engine where it applies, by ``collocation`` otherwise, and say why in ``solver``.

    Parameters
    ----------
    problem : Problem
        The problem; a proved infeasibility is refused first.
    collocation : callable
        The collocation engine, ``problem -> Plan``.
    exact : callable
        The exact engine, ``problem -> Plan`` (the dispatcher's takes a free finish too).

    Raises
    ------
    InfeasibleError
        Only when proved (:func:`~optivelo.engines.bounds.check_proved_infeasible`),
        or as the collocation engine proves it; never the exact engine's refusals
        (:class:`~optivelo.errors.NotAdmissibleError`, or a bracket edge of its
        multiplier search), which hand the problem to the collocation engine.
    """
    check_proved_infeasible(problem)
    beyond = beyond_exact(problem)
    refusal = exact_refusal(problem) if not beyond else None
    if beyond:
        reason = f"The collocation engine ran: the exact engine {' and '.join(beyond)}."
    elif refusal is not None:
        reason = f"The collocation engine ran: the exact construction does not apply ({refusal})."
    else:
        try:
            plan = exact(problem)
        except NotAdmissibleError as error:
            reason = f"The collocation engine ran: the exact construction does not apply ({error})."
        except InfeasibleError as error:
            reason = (
                "The collocation engine ran: the exact construction found no ride of its form "
                f"({error}), which does not prove that there is none."
            )
        else:
            plan.solver["auto_reason"] = EXACT_REASON
            return plan
    plan = collocation(problem)
    plan.solver["auto_reason"] = reason
    return plan
