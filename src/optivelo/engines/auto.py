"""Method ``"auto"``: the exact engine where its construction applies, the collocation engine otherwise.

Only a proved infeasibility is an answer (:func:`~optivelo.engines.bounds.check_proved_infeasible`,
run before any engine): every other refusal of the exact engine -- a case its
construction does not cover (:class:`~optivelo.errors.NotAdmissibleError`), or
a bracket edge of its search for the multiplier, which is a limit of the
construction and not of the rider, who may ride slower or brake -- hands the
problem to the collocation engine. Before any shooting, :func:`exact_refusal`
decides from the course alone whether the construction can apply: a course
recorded by a GPS device (its grid carries latitudes) with steep sections at the
cruise speed goes to collocation at once, as joining many steep sections of a
noisy profile is where the construction spends its time and fails.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from optivelo.engines.bounds import check_proved_infeasible
from optivelo.engines.exact.construction import beyond_exact, solve_exact
from optivelo.errors import InfeasibleError, NotAdmissibleError
from optivelo.model.problem import Problem
from optivelo.ride.plan import Plan
from optivelo.units import format_speed

__all__ = ["EXACT_REASON", "exact_refusal", "solve_auto", "steep_sections"]

EXACT_REASON = (
    "The exact engine ran: Miele's construction as in the paper applies (boundary arcs, the cruise "
    "arc, full power or coasting through steep sections); it is exact to the integrator's tolerance."
)


def cruise_estimate_mps(problem: Problem) -> float:
    """A speed near the cruise speed [m/s]: the average of a target time, or the steady speed an energy pays for.

    For an energy ``E`` the steady speed ``v`` in still air with
    ``E = (d v^2 + F) L + m g (h_B - h_A) + m (v_B^2 - v_A^2) / 2``, the means of
    ``d`` and ``F`` over the course.
    """
    course, objective = problem.course, problem.objective
    if objective.kind == "min-energy":
        return course.length_m / objective.target
    inputs = problem.inputs(course.distance_m)
    boundary, m = problem.boundary, problem.rider.mass_kg
    fixed = m * problem.gravity_mps2 * (inputs.elevation_m[-1] - inputs.elevation_m[0])
    fixed += 0.5 * m * (boundary.end_speed_mps**2 - boundary.start_speed_mps**2)
    drag = float(np.mean(inputs.drag_coefficient_kg_per_m))
    rolling = float(np.mean(inputs.rolling_force_n))
    spare = (objective.target - fixed) / course.length_m - rolling
    return float(np.sqrt(max(spare, 0.0) / drag)) if np.isfinite(spare) else np.inf


def steep_sections(problem: Problem, speed_mps: float) -> int:
    """How many stretches of the course grid are steep at ``speed_mps`` [m/s] (paper, section 4).

    Steep up where full power cannot hold the speed (``R(x, v) v > N(v)``), steep
    down where coasting speeds the rider up (``R(x, v) < 0``); one vectorised
    evaluation of the resistance on the grid.
    """
    x = problem.course.distance_m
    speed = np.full(x.shape, speed_mps)
    resistance = problem.resistance_n(problem.inputs(x), speed)
    steep = (resistance * speed > problem.rider.max_power(speed)) | (resistance < 0.0)
    return int(np.count_nonzero(np.diff(np.concatenate([[0], steep.astype(int)])) == 1))


def exact_refusal(problem: Problem) -> str | None:
    """Why the exact construction is not tried, decided from the course alone; ``None`` where it is.

    A recorded course (a grid with ``latitude_deg``) with steep sections at the
    cruise estimate (:func:`cruise_estimate_mps`, :func:`steep_sections`) is
    refused: its many short steep sections are where the construction needs to
    shoot, and where it cannot join them to the boundary arcs.
    """
    if "latitude_deg" not in problem.course.columns:
        return None
    speed = cruise_estimate_mps(problem)
    if not np.isfinite(speed) or speed <= 0.0:
        return None
    count = steep_sections(problem, speed)
    if count == 0:
        return None
    return (
        f"the recorded course has {count} steep section(s) at about {format_speed(speed)}, which the construction "
        "would have to join to its arcs one by one"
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
        or as the collocation engine proves it.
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
