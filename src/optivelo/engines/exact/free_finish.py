"""A free finishing speed for the exact engine: the best ``v_B`` by Brent's method on Miele's plans.

With ``v_B`` free (a time trial) the optimum meets the transversality condition
that the adjoint of the speed vanishes at B. On the cruise arc it does not --
there the adjoint is the one that makes the power setting singular -- so the
ride does not simply carry its cruise on to B: it ends with a coasting arc, the
rider easing off before the line and finishing slower than the cruise, spending
the kinetic energy the cruise has (at the paper's fixed ``v_B`` it would brake
or push into it instead).

Rather than shoot on the adjoint, :func:`solve_exact_free_finish` takes the
envelope of the fixed-finish problems: Miele's exact path for each ``v_B``
(:func:`~optivelo.engines.exact.construction.construct_path`: its time and energy;
the plan is built and verified for the ``v_B`` kept only), and the ``v_B`` that
minimises its energy (Problem 1) or its time (Problem 2), found by bounded Brent
minimisation between the floor and the speed of full power from A at B. At the
optimum the cost is stationary in ``v_B``, so the finishing speed's tolerance
changes it only to second order. The plan returned is Miele's plan at that ``v_B``,
re-simulated and checked with the finishing speed free.
"""

from __future__ import annotations

import dataclasses
import math
import time

from optivelo.engines.exact.construction import ExactPath, SpeedLimitError, beyond_exact, construct_path
from optivelo.engines.exact.family import Memory, StartArcs
from optivelo.engines.exact.roots import bounded_minimum
from optivelo.errors import InfeasibleError, NotAdmissibleError
from optivelo.model.problem import Boundary, Problem
from optivelo.ride.domain import check_slowest_time
from optivelo.ride.plan import Plan
from optivelo.ride.verify import verify_plan

__all__ = ["END_SPEED_TOLERANCE_MPS", "solve_exact_free_finish"]

END_SPEED_TOLERANCE_MPS = 1e-2
"""Tolerance of the best finishing speed [m/s]: the cost is stationary there, so it changes by
``E'' dv^2 / 2``, some 0.02 J on a 10 km hilly course (``E''`` about 300 J s^2/m^2)."""


def solve_exact_free_finish(problem: Problem) -> Plan:
    """Solve a problem with a free finishing speed by Miele's method (see the module).

    Parameters
    ----------
    problem : Problem
        With ``objective.free_end_speed``; ``boundary.end_speed_mps`` is not used.

    Returns
    -------
    Plan
        Verified with the finishing speed free; ``solver["end_speed_search"]``
        says how many fixed-finish plans were solved.

    Raises
    ------
    InfeasibleError
        For a time longer than riding at the floor all the way (it holds for every ``v_B``).
    NotAdmissibleError
        Where the construction does not apply (it does not depend on ``v_B``), or no finishing
        speed gives a plan (each fixed finish's refusal bounds only its own ``v_B``).
    """
    beyond = beyond_exact(problem)
    if beyond:
        raise NotAdmissibleError(f'the exact engine {" and ".join(beyond)}: use method = "collocation" (or "auto")')
    started = time.perf_counter()
    by_time = problem.objective.kind == "min-energy"
    paths: dict[float, ExactPath] = {}
    if by_time:
        check_slowest_time(problem)  # the one refusal of a fixed finish that holds for every v_B
    errors: dict[float, InfeasibleError | SpeedLimitError] = {}
    start_arcs: StartArcs = {}  # the arcs from A do not depend on v_B: integrated once for all the candidates
    memory = Memory()  # and each candidate's searches start where the last one's ended

    def cost(end_speed_mps: float) -> float:
        try:  # a construction that does not apply (a steep section) does not depend on v_B: it propagates
            fixed = _with_end_speed(problem, end_speed_mps)
            paths[end_speed_mps] = construct_path(fixed, start_arcs, memory)  # a plan if kept
        except (InfeasibleError, SpeedLimitError) as error:  # a finish too fast for a corner before B: not a ride
            errors[end_speed_mps] = error
            return math.inf
        return _cost(paths[end_speed_mps], by_time)

    low, high = problem.boundary.floor_mps, _fastest_arrival_mps(problem, start_arcs)
    limit = problem.course.speed_limit_mps
    if limit is not None:  # no ride arrives faster than the limit at B
        high = max(min(high, float(limit.at(problem.course.end_m))), low)
    bounded_minimum(cost, low, high, xatol=END_SPEED_TOLERANCE_MPS)
    if not paths:
        raise _no_finishing_speed(errors, low, high)
    best = min(paths.values(), key=lambda path: _cost(path, by_time)).plan()
    free = dataclasses.replace(best, problem=problem)
    report = verify_plan(free, free_end_speed=True)
    solver = {
        **best.solver,
        "seconds": time.perf_counter() - started,
        "end_speed_search": f"{len(paths)} plans of Miele's method for finishing speeds between "
        f"{low:.3f} and {high:.3f} m/s; the best finishes at {best.profile['speed_mps'][-1]:.4f} m/s",
    }
    return dataclasses.replace(free, solver=solver, verification=report)


def _no_finishing_speed(
    errors: dict[float, InfeasibleError | SpeedLimitError], low_mps: float, high_mps: float
) -> NotAdmissibleError:
    """Why no finishing speed gave a plan: a limit of the construction, not a proof for a free finish.

    Each fixed finish's refusal bounds its own ``v_B`` (the least energy of a ride arriving at it, the
    slowest cruise of its construction): a free finish may arrive slower, and the collocation engine
    plans what these refuse (``--energy 1kJ`` on the 0.46 km garmin-fenix-5 recording, refused as
    needing 11.7 kJ, the energy of a ride arriving at the 16 m/s of full power). The proofs that hold
    for every ride are the dispatcher's (:func:`~optivelo.engines.bounds.check_proved_infeasible`).
    """
    if not errors:
        return NotAdmissibleError("no finishing speed gives the exact construction a plan")
    slowest = min(errors)
    return NotAdmissibleError(
        f"no finishing speed between {low_mps:.3f} and {high_mps:.3f} m/s gives the exact construction a plan "
        f"({len(errors)} tried; at {slowest:.3f} m/s: {errors[slowest]})"
    )


def _cost(path: ExactPath, by_time: bool) -> float:
    """What a plan minimises: its energy [J] for a given time, its time [s] for a given energy."""
    return path.energy_j if by_time else path.time_s


def _with_end_speed(problem: Problem, end_speed_mps: float) -> Problem:
    """The problem with the finishing speed fixed at ``end_speed_mps`` [m/s]."""
    boundary = problem.boundary
    fixed = Boundary(boundary.start_speed_mps, end_speed_mps, boundary.min_speed_mps)
    objective = dataclasses.replace(problem.objective, free_end_speed=False)
    return dataclasses.replace(problem, boundary=fixed, objective=objective)


def _fastest_arrival_mps(problem: Problem, start_arcs: StartArcs) -> float:
    """The speed at B of full power from A [m/s]: no ride arrives faster (the highest finishing speed to try).

    The arc is kept in ``start_arcs``, for the candidates' start at full power.
    """
    from optivelo.ride.arcs import BoundaryArc

    boundary = problem.boundary
    arc = BoundaryArc(problem, forward=True, power_setting=1.0).complete()
    start_arcs[(1.0, boundary.start_speed_mps, boundary.floor_mps)] = arc
    if arc.stop_reason != "end":
        raise InfeasibleError(
            f"full power from the start cannot carry the rider to the finish (it stops at {arc.stop_m:.0f} m)"
        )
    return float(arc.speed(problem.course.end_m)[0])
