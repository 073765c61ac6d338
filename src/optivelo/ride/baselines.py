r"""What pacing buys: the plan against riding at a constant power and at a constant speed.

Two rides a rider could do without a plan, on the same course, rider, resistance,
wind and start speed ``v_A``, each integrated forward through the state equation
(8) (:func:`~optivelo.ride.fixed_laws.ride_fixed_law`, compiled, from standing too):

* **constant power** -- the same power ``P`` from A to B (no more than ``N(v)``),
  no brakes, the finishing speed as it comes. ``P`` is chosen so that the ride
  spends the plan's energy (the sense of Problem 2): its time, less the plan's,
  is the time the plan saves. For a critical-power rider's fastest ride (no
  energy budget) it is the highest constant power that empties W' exactly at
  the finish (Skiba's balance, :meth:`~optivelo.model.rider.Rider.w_prime_balance`):
  above ``CP`` the balance only falls, so it is least at B.
* **constant speed** -- ``v = L / t`` of the plan's time ``t`` all the way, the
  power ``R(x, v) v`` where that is positive and the brakes taking ``-R`` where
  gravity pushes harder than the resistance. Its energy is that work plus
  :math:`\tfrac12 m (v^2 - v_A^2)` (when positive) to get up to speed; its
  energy, less the plan's, is the energy the plan saves; its peak power is
  what holding the speed up the steepest climb takes.

Speed limits are not applied to either ride: they are the rider's naive
reference, not plans.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.brent import brentq
from optivelo.errors import InfeasibleError
from optivelo.model.problem import Problem
from optivelo.ride.arcs import SPEED_CAP_MPS
from optivelo.ride.fixed_laws import CONSTANT_POWER, HOLD_SPEED, ride_fixed_law
from optivelo.ride.plan import Plan
from optivelo.ride.simulate import STALL_SPEED_MPS
from optivelo.units import format_duration, format_energy, format_speed

__all__ = [
    "Baseline",
    "constant_power_for_energy",
    "constant_power_ride",
    "constant_power_to_empty_w_prime",
    "constant_speed_ride",
    "pacing_baselines",
    "pacing_summary",
    "with_baselines",
]

_POWER_RTOL = 1e-9
"""Relative tolerance of their constant power [-]."""
_ENERGY_RTOL = 1e-11
"""A step from above whose ride spends the energy to this fraction ends the search for the constant power [-]."""
_BRACKET_STEPS = 12
"""Most steps that bracket the constant power [-]."""
_OVERSHOOT = 0.05
"""How far past the secant's root the bracket's lower end is taken, of the secant's step [-]."""
_LOWEST_STEP = 0.5
"""The lower end of the bracket is at least this fraction of the upper [-]: no step to an absurd power."""


@dataclass(frozen=True)
class Baseline:
    """A ride at a constant power or a constant speed, integrated forward.

    Attributes
    ----------
    rule : str
        How the constant was chosen: ``"same energy"``, ``"empties W' at the finish"``,
        ``"same time"``.
    power_w : float or None
        The constant power [W] (constant-power ride), else ``None``.
    speed_mps : float or None
        The constant speed [m/s] (constant-speed ride), else ``None``.
    time_s : float
        Time from A to B [s].
    energy_j : float
        The rider's work [J] (for the constant speed, with getting up to speed).
    peak_power_w : float
        The highest power on the ride [W].
    end_speed_mps : float
        The speed at B [m/s].
    """

    rule: str
    power_w: float | None
    speed_mps: float | None
    time_s: float
    energy_j: float
    peak_power_w: float
    end_speed_mps: float

    def to_dict(self) -> dict[str, Any]:
        """The baseline as JSON-ready data (``power_w`` or ``speed_mps`` ``None`` where it does not apply)."""
        return dataclasses.asdict(self)


def constant_power_ride(problem: Problem, power_w: float, rule: str = "given") -> tuple[Baseline, FloatArray]:
    """Ride the course at a constant power from ``v_A``, finishing at any speed.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance, wind and ``v_A``.
    power_w : float
        ``P`` [W]; where the rider's ``N(v)`` is lower, ``N(v)``.
    rule : str
        How ``P`` was chosen (for the record).

    Returns
    -------
    baseline : Baseline
        The ride; ``time_s = inf`` if it stalls on a climb.
    state : ndarray
        ``(v, t, E, W_D, W_F)`` on the course grid, shape ``(5, n)`` (up to a stall).
    """
    rider = problem.rider
    ride = ride_fixed_law(problem, CONSTANT_POWER, power_w, floor_mps=STALL_SPEED_MPS)
    states = ride.states
    peak = float(np.max(np.minimum(power_w, rider.max_power(states[0])), initial=0.0))
    if ride.reason != "end":
        return Baseline(rule, power_w, None, math.inf, math.inf, peak, 0.0), states
    return Baseline(rule, power_w, None, float(states[1, -1]), float(states[2, -1]), peak, float(states[0, -1])), states


def constant_power_for_energy(problem: Problem, energy_j: float, guess_w: float) -> Baseline | None:
    r"""The constant-power ride that spends ``energy_j`` [J]: its power found by Brent's method.

    The energy ``E(P) = P t(P)`` grows with ``P`` (``t`` falls as ``P`` grows); the
    root is bracketed by Newton-like steps from above, so that the search never
    rides a power far below it (there the rider crawls up the climbs and each ride
    is slow to integrate). From ``guess_w`` [W] (raised until it spends at least
    ``energy_j``), each step from an end ``P_k`` above the root takes

    * ``P' = E / t(P_k)``, Newton's step with the slope ``t(P_k)``, which is at least
      ``dE/dP = t + P t'``: ``P'`` still spends at least ``E`` (``t(P') >= t(P_k)``), and
    * the secant of ``E`` through ``P'`` and ``P_k``, overshot by :data:`_OVERSHOOT`
      of the last step and no lower than :data:`_LOWEST_STEP` of ``P'``: below the
      root where ``E`` is concave (``E ~ P^{2/3}`` where the drag dominates) or nearly
      linear; else it is a new upper end, and the steps go on from it.

    Each ride is compiled (:func:`~optivelo.ride.fixed_laws.ride_fixed_law`).

    Returns
    -------
    Baseline or None
        ``None`` when no constant power rides the course on that energy (each step
        halves the power at most, and the rides from :data:`_BRACKET_STEPS` steps
        still spend more, or the ride stalls on a climb).
    """
    rides: dict[float, Baseline] = {}

    def ride(power_w: float) -> Baseline:
        if power_w not in rides:
            rides[power_w] = constant_power_ride(problem, power_w, "same energy")[0]
        return rides[power_w]

    def excess(power_w: float) -> float:
        return ride(power_w).energy_j - energy_j

    high = guess_w
    for _ in range(_BRACKET_STEPS):
        if excess(high) >= 0.0:
            break
        high *= 1.5
    bracket = _newton_bracket(excess, lambda power_w: ride(power_w).time_s, energy_j, high)
    if bracket is None:
        return None
    low, high = bracket
    if low == high or excess(high) == 0.0:
        return ride(high)
    return ride(brentq(excess, low, high, rtol=_POWER_RTOL))


def _newton_bracket(
    excess: Callable[[float], float], time_s: Callable[[float], float], energy_j: float, high_w: float
) -> tuple[float, float] | None:
    """Powers ``(low, high)`` [W] about the root of ``excess`` [J], from ``high_w`` [W] above it.

    The steps of :func:`constant_power_for_energy`; ``time_s`` is ``t(P)`` [s].
    ``None`` when they do not bracket the root (or a ride stalls); ``(high, high)``
    when a step lands on it.
    """
    for _ in range(_BRACKET_STEPS):
        above = high_w
        if not math.isfinite(time_s(above)):
            return None
        high_w = min(above, energy_j / time_s(above))  # spends at least energy_j: t(P) grows as P falls
        rest = excess(high_w)
        if abs(rest) <= _ENERGY_RTOL * energy_j:  # the steps converged from above (where E is convex)
            return high_w, high_w
        if not high_w < above:  # even the raised guess spends less
            return None
        slope = (excess(above) - rest) / (above - high_w)
        secant = high_w - rest / slope if slope > 0.0 else 0.0
        low = max(secant - _OVERSHOOT * (high_w - secant), _LOWEST_STEP * high_w)
        value = excess(low)
        if not math.isfinite(value):
            return None
        if value <= 0.0:
            return low, high_w
        high_w = low
    return None


def constant_power_to_empty_w_prime(problem: Problem) -> Baseline:
    """The highest constant power whose ride leaves W' at 0 at the finish (a critical-power rider).

    Above ``CP`` the balance falls as ``W'_0 - (P - CP) t(P)`` where ``N(v) >= P``:
    the root lies near ``CP + W'_0 / t``, bracketed by the rides at ``CP`` and at the
    highest power, and is found by Brent's method, each ride compiled.

    Returns
    -------
    Baseline
        The ride (at full power all the way where even that keeps some W').

    Raises
    ------
    InfeasibleError
        When even the critical power stalls on a climb.
    """
    from scipy.optimize import brentq

    rider = problem.rider
    critical, fresh = rider.critical_power_w, rider.w_prime_j
    assert critical is not None
    assert fresh is not None
    rides: dict[float, tuple[Baseline, float]] = {}

    def ride(power_w: float) -> tuple[Baseline, float]:
        if power_w not in rides:
            baseline, states = constant_power_ride(problem, power_w)
            left = math.inf
            if math.isfinite(baseline.time_s):
                power = np.minimum(power_w, rider.max_power(states[0]))
                left = float(rider.w_prime_balance(states[1], power)[-1])
            rides[power_w] = baseline, left
        return rides[power_w]

    def left_j(power_w: float) -> float:
        return ride(power_w)[1]

    low = critical * (1.0 + 1e-9)
    if not math.isfinite(left_j(low)):
        raise InfeasibleError(f"at the critical power {critical:g} W the rider stalls on a climb of this course")
    high = float(np.max(rider.max_power(np.linspace(0.0, SPEED_CAP_MPS, 101))))
    if left_j(high) >= 0.0:
        return dataclasses.replace(ride(high)[0], rule="full power, W' never empties")
    # the linear fall of the balance: (P - CP) t(P) = W'_0 between t at CP and t at the highest power
    for near in (critical + fresh / ride(low)[0].time_s, critical + fresh / ride(high)[0].time_s):
        if low < near < high:
            low, high = (near, high) if left_j(near) > 0.0 else (low, near)
    power = float(brentq(left_j, low, high, rtol=_POWER_RTOL))
    return dataclasses.replace(ride(power)[0], rule="empties W' at the finish")


def constant_speed_ride(problem: Problem, time_s: float) -> Baseline:
    """Ride the course at the constant speed ``L / time_s``, braking where gravity would speed the rider up.

    The speed is held by the feedback law ``P = max(R(x, v) v, 0)``, ``B = max(-R(x, v), 0)``
    integrated forward from that speed (``dv/dx = 0``; :data:`~optivelo.ride.fixed_laws.HOLD_SPEED`).

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance, wind and ``v_A``.
    time_s : float
        The time [s] (the plan's).
    """
    x = problem.course.distance_m
    speed = problem.course.length_m / time_s
    states = ride_fixed_law(problem, HOLD_SPEED, start_speed_mps=speed).states
    inputs = problem.inputs(x)
    peak = float(np.max(np.maximum(problem.resistance_n(inputs, states[0]) * states[0], 0.0)))
    start = problem.boundary.start_speed_mps
    kinetic = max(0.5 * problem.rider.mass_kg * (speed**2 - start**2), 0.0)
    return Baseline("same time", None, speed, float(states[1, -1]), float(states[2, -1]) + kinetic, peak, speed)


def pacing_baselines(plan: Plan) -> dict[str, Baseline]:
    """The constant-power and constant-speed rides of a plan's problem (see the module).

    Returns
    -------
    dict
        ``"constant_power"`` (when one rides the course) and ``"constant_speed"``.
    """
    problem = plan.problem
    objective = problem.objective
    baselines: dict[str, Baseline] = {}
    if objective.kind == "min-time" and objective.energy_j is None:
        baselines["constant_power"] = constant_power_to_empty_w_prime(problem)
    else:
        found = constant_power_for_energy(problem, plan.energy_j, plan.average_power_w)
        if found is not None:
            baselines["constant_power"] = found
    baselines["constant_speed"] = constant_speed_ride(problem, plan.time_s)
    return baselines


def with_baselines(plan: Plan) -> Plan:
    """The plan with its :func:`pacing_baselines` in ``plan.baselines`` (and so in its JSON)."""
    found = {name: baseline.to_dict() for name, baseline in pacing_baselines(plan).items()}
    return dataclasses.replace(plan, baselines=found)


def pacing_summary(plan: Plan) -> str:
    """Lines for a rider: what the plan saves over constant power and constant speed (h:mm:ss, kJ, W)."""
    lines = []
    power = plan.baselines.get("constant_power")
    if power is not None:
        saved = power["time_s"] - plan.time_s
        lines.append(
            f"  constant power {power['power_w']:.0f} W ({power['rule']}) {format_duration(power['time_s'])} "
            f"-> optimal {format_duration(plan.time_s)}, {saved:.1f} s saved"
        )
    speed = plan.baselines.get("constant_speed")
    if speed is not None:
        saved = speed["energy_j"] - plan.energy_j
        lines.append(
            f"  constant speed {format_speed(speed['speed_mps'])} (same time) {format_energy(speed['energy_j'])}, "
            f"peak {speed['peak_power_w']:.0f} W -> optimal {format_energy(plan.energy_j)}, "
            f"{saved / 1000.0:.1f} kJ saved"
        )
    return "\n".join(lines)
