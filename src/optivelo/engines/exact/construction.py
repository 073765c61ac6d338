"""The exact engine: Miele's method as in the paper (Maroński 1994, Appendix), from problem to verified plan.

The optimal ride is a boundary arc out of A, the singular cruise arc
``v^2 dR/dv = lambda`` (eqs. 19, 26) and a boundary arc into B. The work is split
by job: :mod:`~optivelo.engines.exact.family` builds the candidate ride of one
multiplier, :mod:`~optivelo.engines.exact.paths` assembles its pieces,
:mod:`~optivelo.engines.exact.search` finds the multiplier that meets the target
(``t_B(lambda) = t_B`` for Problem 1, eq. 27, or ``E_B(lambda) = E_B`` for
Problem 2); this module turns the path found into a :class:`~optivelo.ride.plan.Plan`
and verifies it.

Where the cruise arc leaves the admissible controls (it would need
``eta > 1`` on a climb or ``eta < 0`` on a descent), the paper's construction
does not apply and the engine says so rather than return a plan.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from optivelo.engines.exact.family import Memory, MieleFamily, StartArcs
from optivelo.engines.exact.paths import CandidatePath, Piece
from optivelo.engines.exact.search import MultiplierSearch
from optivelo.errors import NotAdmissibleError
from optivelo.model.problem import Problem
from optivelo.ride.plan import Phase, Plan, profile_from_table
from optivelo.ride.simulate import PowerProgram, ProgramSegment
from optivelo.ride.verify import Tolerances, verify_plan
from optivelo.units import format_speed

__all__ = [
    "TOLERANCES", "ExactPath", "SpeedLimitError", "beyond_exact", "construct_exact", "construct_path", "solve_exact",
]

TOLERANCES = Tolerances(time_rtol=1e-6, energy_rtol=1e-6, speed_mps=1e-3)
"""How closely an exact plan must agree with its re-simulation: time and energy [-], speed [m/s]."""

_LIMIT_SLACK_MPS = 1e-6
"""A ride this much above the speed limit still keeps it [m/s]."""


class SpeedLimitError(NotAdmissibleError):
    """The ride the construction found exceeds the course's speed limit (a piece that does not keep it)."""


def beyond_exact(problem: Problem) -> list[str]:
    """What in a problem the exact engine does not model (empty when it applies)."""
    return [
        reason
        for applies, reason in (
            (problem.rider.has_w_prime, "does not model the critical-power rider (rider.critical_power_w, w_prime_j)"),
        )
        if applies
    ]


def solve_exact(problem: Problem) -> Plan:
    """Solve Problem 1 or 2 by Miele's method and return the verified plan.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance, wind, boundary speeds and objective.

    Returns
    -------
    Plan
        Phases, profile and multiplier; re-simulated and checked by
        :func:`~optivelo.ride.verify.verify_plan` before it is returned.

    Raises
    ------
    InfeasibleError
        The target time is shorter than the fastest possible ride, the energy is
        less than the least needed, or ``v_B`` cannot be reached; the message
        gives the limit.
    NotAdmissibleError
        The construction does not cover the case (see :func:`beyond_exact`, and
        steep stretches it cannot join to the start or finish arcs).
    """
    started = time.perf_counter()
    plan = construct_exact(problem)
    plan = dataclasses.replace(plan, verification=verify_plan(plan, tolerances=TOLERANCES))
    plan.solver["seconds"] = time.perf_counter() - started
    return plan


def construct_exact(problem: Problem) -> Plan:
    """:func:`solve_exact`'s plan before its verification (for searches that verify only the plan they keep).

    Raises as :func:`solve_exact` does, but for a failed verification.
    """
    return construct_path(problem).plan()


@dataclasses.dataclass(frozen=True)
class ExactPath:
    """Miele's path found for a problem, before its plan is built: its time and energy are the plan's."""

    problem: Problem
    family: MieleFamily
    path: CandidatePath
    seconds: float

    @property
    def time_s(self) -> float:
        """Time from A to B [s], as the plan will have it."""
        return self.path.time_s

    @property
    def energy_j(self) -> float:
        """The rider's external work from A to B [J], as the plan will have it."""
        return self.path.energy_j

    def plan(self) -> Plan:
        """The plan of the path (profile, phases, program), not verified."""
        return _plan(self.problem, self.family, self.path, self.seconds)


def construct_path(problem: Problem, start_arcs: StartArcs | None = None, memory: Memory | None = None) -> ExactPath:
    """The path of :func:`construct_exact` without its plan: for searches over problems that build only the one kept.

    ``start_arcs`` are boundary arcs from A shared with other problems on the same
    course, rider, resistance and wind (:data:`~optivelo.engines.exact.family.StartArcs`):
    a search over the finishing speed integrates them once, and starts each search where the last one ended
    (``memory``, :class:`~optivelo.engines.exact.family.Memory`). Raises as :func:`construct_exact` does.
    """
    beyond = beyond_exact(problem)
    if beyond:
        raise NotAdmissibleError(f'the exact engine {" and ".join(beyond)}: use method = "collocation" (or "auto")')
    if problem.objective.free_end_speed:
        raise NotAdmissibleError(
            "Miele's construction needs the finishing speed boundary.end_speed_mps; a free one is solved by "
            "optivelo.solve(problem, method='exact') (engines.exact.free_finish)"
        )
    started = time.perf_counter()
    family = MieleFamily(problem, start_arcs, memory)
    path = MultiplierSearch(family).solve()
    family.memory.multiplier_w = path.multiplier_w
    _check_speed_limit(problem, path)
    return ExactPath(problem, family, path, time.perf_counter() - started)


def _segment(piece: Piece) -> ProgramSegment:
    """The program of one piece: its power setting and brake force (the piece's own control laws where it has them)."""
    return ProgramSegment(
        piece.start_m,
        piece.end_m,
        piece.distance_m,
        piece.power_setting,
        piece.setting_function,
        piece.brake_force_n,
        piece.brake_function,
    )


def _check_speed_limit(problem: Problem, path: CandidatePath) -> None:
    """Raise :class:`SpeedLimitError` where the ride found exceeds the course's speed limit (eq. 29).

    The final guard: the limit phases (:mod:`optivelo.engines.exact.limits`) hold the limit where
    the cruise would exceed it and coasting descents ride under it (:mod:`optivelo.engines.exact.descents`),
    but the start and finish arcs and the excursions at full power know nothing of it.
    """
    limit = problem.course.speed_limit_mps
    if limit is None:
        return
    for piece in path.pieces:
        excess = piece.state[0] - limit(piece.distance_m)
        if excess.max() > _LIMIT_SLACK_MPS:
            i = int(np.argmax(excess))
            x = float(piece.distance_m[i])
            raise SpeedLimitError(
                f"the exact ride reaches {format_speed(float(piece.state[0, i]))} at "
                f"{x:.0f} m, above the limit course.speed_limit_mps = {format_speed(float(limit.at(x)))}; the exact "
                "construction holds limits on the cruise and on coasting descents, not on the start and finish arcs "
                'or at full power (method "collocation" or "auto" plans such courses)',
                x,
            )




def _plan(problem: Problem, family: MieleFamily, path: CandidatePath, seconds: float) -> Plan:
    """Assemble the profile, phases and program of a path."""
    pieces = path.pieces
    table = np.empty((9, 1 + sum(piece.distance_m.size - 1 for piece in pieces)))  # x, state, P, eta, B
    table[8] = 0.0  # the brake force where no piece brakes; the pieces write the other rows in full
    offset = np.zeros((5, 1))  # what the pieces before add to t, E, W_D, W_F (not to v)
    end = 0
    for k, piece in enumerate(pieces):
        first = 0 if k == 0 else 1  # a piece's first node is the last one's end
        columns = table[:, end : end + piece.distance_m.size - first]
        columns[0] = piece.distance_m[first:]
        np.add(piece.state[:, first:], offset, out=columns[1:6])  # the state from A, written where it is kept
        np.multiply(piece.power_setting[first:], problem.rider.max_power(columns[1]), out=columns[6])
        columns[7] = piece.power_setting[first:]
        if piece.brake_force_n is not None:
            columns[8] = piece.brake_force_n[first:]
        end += columns.shape[1]
        offset = piece.state[:, -1:] + offset
        offset[0] = 0.0
    phases = tuple(Phase(p.kind, p.start_m, p.end_m) for p in pieces)
    segments = tuple(_segment(p) for p in pieces)
    profile = profile_from_table(problem, table[:-1], table[-1], family.inputs_at(table[0]))
    multiplier = path.multiplier_w if problem.objective.kind == "min-energy" else 1.0 / path.multiplier_w
    solver = {
        "method": "exact",
        "seconds": seconds,
        "multiplier_evaluations": family.evaluations,
        "lagrange_multiplier_w": path.multiplier_w,
        "grid_points": int(family.grid.size),
    }
    return Plan(
        problem,
        float(profile["time_s"][-1]),
        float(profile["energy_j"][-1]),
        multiplier,
        phases,
        profile,
        PowerProgram(segments),
        solver,
    )
