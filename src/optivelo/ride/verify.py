"""Verification of every plan: re-simulate its power program and compare.

A plan is returned only if riding its power-setting program ``eta(x)`` through
the state equation (8) from ``v_A`` reproduces the plan's speeds, its time and
its energy, ends at ``v_B`` (unless the finishing speed is free) and meets the target.
The re-simulation is the verification's own (:func:`~optivelo.ride.resimulate.resimulate`:
RK4 with step doubling, from standing a launch by RK4 in the speed, the inputs from
the raw course), not any engine's integrator.
Each engine states how closely its plans must agree in a :class:`Tolerances` record.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optivelo.errors import VerificationError
from optivelo.ride.plan import Plan
from optivelo.ride.resimulate import resimulate
from optivelo.ride.simulate import Trajectory, program_w_prime_balance

__all__ = [
    "DEFAULT_TOLERANCES",
    "ENERGY_RTOL",
    "SPEED_TOLERANCE_MPS",
    "TIME_RTOL",
    "Tolerances",
    "check_w_prime_balance",
    "verify_plan",
]

TIME_RTOL = 1e-6
"""Largest relative difference in time between a plan and its re-simulation [-]."""
ENERGY_RTOL = 1e-6
"""Largest relative difference in energy [-]."""
SPEED_TOLERANCE_MPS = 1e-3
"""Largest difference in speed at any node [m/s]."""
INTEGRATION_RTOL = 1e-10
"""Relative tolerance of :func:`~optivelo.ride.simulate.simulate` where an engine checks itself with it [-]."""


@dataclass(frozen=True)
class Tolerances:
    """How closely a plan must agree with its re-simulation: one record per engine.

    Parameters
    ----------
    time_rtol : float
        Largest relative difference in time [-].
    energy_rtol : float
        Largest relative difference in energy [-].
    speed_mps : float
        Largest difference in speed at any node [m/s].
    """

    time_rtol: float = TIME_RTOL
    energy_rtol: float = ENERGY_RTOL
    speed_mps: float = SPEED_TOLERANCE_MPS


DEFAULT_TOLERANCES = Tolerances()
"""The default record: :data:`TIME_RTOL`, :data:`ENERGY_RTOL`, :data:`SPEED_TOLERANCE_MPS` (the exact engine's)."""


def verify_plan(
    plan: Plan,
    time_rtol: float | None = None,
    energy_rtol: float | None = None,
    speed_tolerance_mps: float | None = None,
    free_end_speed: bool | None = None,
    *,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    ride: Trajectory | None = None,
) -> dict[str, float]:
    """Re-simulate a plan's power program and check it against the plan.

    Parameters
    ----------
    plan : Plan
        The plan to check.
    time_rtol, energy_rtol : float, optional
        Relative tolerances on time and energy [-], in place of the record's.
    speed_tolerance_mps : float, optional
        Tolerance on the speed at every node [m/s], in place of the record's.
    free_end_speed : bool, optional
        Leave the finishing speed unchecked (it is free, as in a time trial);
        by default the objective's ``free_end_speed``.
    tolerances : Tolerances
        The engine's tolerances; an engine whose discretisation is coarser than
        the exact engine's states its own.
    ride : Trajectory, optional
        The plan's re-simulation, where the caller has ridden it already by
        :func:`verification_ride` (to check more of it, e.g. the balance of W'); by
        default it is ridden here, the same way.

    Returns
    -------
    dict
        ``time_error_s``, ``energy_error_j``, ``speed_error_mps``: the largest
        differences found.

    Raises
    ------
    VerificationError
        If the re-simulation stalls, or any difference exceeds its tolerance, or
        the plan misses ``v_B`` or its target.
    """
    time_rtol = tolerances.time_rtol if time_rtol is None else time_rtol
    energy_rtol = tolerances.energy_rtol if energy_rtol is None else energy_rtol
    speed_tolerance_mps = tolerances.speed_mps if speed_tolerance_mps is None else speed_tolerance_mps
    problem = plan.problem
    if free_end_speed is None:
        free_end_speed = problem.objective.free_end_speed
    profile = plan.profile
    if ride is None:
        ride = verification_ride(plan)
    if ride.stalled_at_m is not None:
        raise VerificationError(f"the re-simulated rider stops at {ride.stalled_at_m:.1f} m")
    if ride.distance_m.shape != profile["distance_m"].shape or np.any(ride.distance_m != profile["distance_m"]):
        raise VerificationError("the power program and the profile are not on the same distance grid")
    report = {
        "time_error_s": abs(float(ride.time_s[-1]) - plan.time_s),
        "energy_error_j": abs(float(ride.energy_j[-1]) - plan.energy_j),
        "speed_error_mps": float(np.max(np.abs(ride.speed_mps - profile["speed_mps"]))),
    }
    checks = [
        ("time", report["time_error_s"], time_rtol * plan.time_s, "s"),
        ("energy", report["energy_error_j"], energy_rtol * max(plan.energy_j, 1.0), "J"),
        ("speed", report["speed_error_mps"], speed_tolerance_mps, "m/s"),
        ("profile time", abs(profile["time_s"][-1] - plan.time_s), time_rtol * plan.time_s, "s"),
        ("profile energy", abs(profile["energy_j"][-1] - plan.energy_j), energy_rtol * max(plan.energy_j, 1.0), "J"),
    ]
    if not free_end_speed:
        end_error = abs(profile["speed_mps"][-1] - problem.boundary.end_speed_mps)
        checks.append(("end speed", end_error, speed_tolerance_mps, "m/s"))
    target = plan.time_s if problem.objective.kind == "min-energy" else plan.energy_j
    tolerance = (time_rtol if problem.objective.kind == "min-energy" else energy_rtol) * problem.objective.target
    checks.append(("target", abs(target - problem.objective.target), tolerance, "s or J"))
    for name, error, tolerance_value, unit in checks:
        if not error <= tolerance_value:
            raise VerificationError(
                f"the plan's {name} disagrees with its re-simulation by {error:.3g} {unit} "
                f"(tolerance {tolerance_value:.3g} {unit})"
            )
    return report


def verification_ride(plan: Plan) -> Trajectory:
    """The re-simulation of the plan's power program that :func:`verify_plan` checks, by the verification's RK4.

    Cells over which the plan's speed changes much are split beforehand
    (``expected`` of :func:`~optivelo.ride.resimulate.resimulate`).
    """
    profile = plan.profile
    return resimulate(plan.problem, plan.program, expected=(profile["distance_m"], profile["speed_mps"]))


def check_w_prime_balance(plan: Plan, ride: Trajectory, w_prime_rtol: float) -> dict[str, float]:
    """Check a critical-power rider's balance of W' along the plan's re-simulation ``ride``.

    Skiba's equation is integrated over the program's segments on the re-simulated
    times and speeds (:func:`~optivelo.ride.simulate.program_w_prime_balance`), from the
    rider's balance at A.

    Parameters
    ----------
    plan : Plan
        A plan of a critical-power rider, with ``profile["w_prime_balance_j"]``.
    ride : Trajectory
        Its re-simulation (:func:`verification_ride`, the ride :func:`verify_plan` checks).
    w_prime_rtol : float
        How far below 0 the balance may fall, as a fraction of ``W'_0`` [-].

    Returns
    -------
    dict
        ``w_prime_balance_min_j``, the lowest re-simulated balance [J], and
        ``w_prime_balance_error_j``, its largest difference from the plan's [J].

    Raises
    ------
    VerificationError
        If the re-simulated balance falls below ``-w_prime_rtol W'_0``.
    """
    problem = plan.problem
    w0 = problem.rider.w_prime_j
    assert w0 is not None
    balance = program_w_prime_balance(problem, plan.program, ride.time_s, ride.speed_mps)
    lowest = float(balance.min())
    if lowest < -w_prime_rtol * w0:
        where = float(ride.distance_m[int(np.argmin(balance))])
        raise VerificationError(
            f"the re-simulated balance of W' falls to {lowest:.1f} J at {where:.0f} m "
            f"(tolerance {-w_prime_rtol * w0:.1f} J, {w_prime_rtol:g} of W'_0 = {w0:g} J)"
        )
    return {
        "w_prime_balance_min_j": lowest,
        "w_prime_balance_error_j": float(np.max(np.abs(balance - plan.profile["w_prime_balance_j"]))),
    }
