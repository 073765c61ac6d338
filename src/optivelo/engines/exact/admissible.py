r"""Whether Miele's construction can cover a problem, decided before any shooting (in milliseconds).

The exact engine's refusals (:class:`~optivelo.errors.NotAdmissibleError`) come
late: after it has bracketed the multiplier and shot excursions around steep
sections for each one tried, often tens of seconds. :func:`exact_refusal`
foresees them from what the construction is made of, at the cruise the target
suggests (:func:`outlook`):

* the cruise speed ``V(x)`` of the multiplier ``lambda = v^2 dR/dv`` at the steady
  speed that meets the target (the average for a time, the speed an energy pays
  for along the course, eq. 12);
* the steep sections at ``V`` (paper, section 4): holding it needs ``eta > 1`` (a
  climb) or ``eta < 0`` (a descent), by eq. 8 solved for ``eta`` on the grid;
* where the boundary arcs meet the cruise: full power (or coasting) from ``v_A``,
  and into ``v_B``, by a coarse integration on the grid from each end.

A case is left to the general engine where the construction, as built, does not
join its pieces: more than :data:`MOST_SECTIONS` steep sections (each joined by
shooting, for every multiplier tried); a steep section the start arc runs into
before it meets the cruise, or one that reaches the finish arc (other than a
short descent a rider with brakes brakes down into B, :data:`MOST_BRAKED_DESCENT_S`);
steep stretches that take more than :data:`MOST_STEEP_TIME_S` to ride at the
cruise (long excursions at a slow cruise, where its shooting exhausts its
budget); a finish that coasting backwards from ``v_B`` cannot join to the cruise
for a rider without brakes; and a recorded course (a grid with latitudes) with any steep section
(its profile's noise makes many short ones). These thresholds are measured, not proved: a case admitted here may still
be refused by the engine, which then hands over as before; a case refused here
is one the construction was seen to fail on or to spend tens of seconds on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.engines.exact.cruise import cruise_speed
from optivelo.errors import NotAdmissibleError
from optivelo.model.problem import CourseInputs, Problem
from optivelo.units import format_speed

__all__ = ["MOST_BRAKED_DESCENT_S", "MOST_SECTIONS", "MOST_STEEP_TIME_S", "Outlook", "exact_refusal", "outlook"]

MOST_SECTIONS = 2
"""Most steep sections the construction is trusted to join to the cruise [-] (three failed on every course tried)."""
MOST_STEEP_TIME_S = 650.0
"""Most time at the cruise speed across the steep sections [s]: the longest of the cases the exact engine's own
tests plan is the paper's route at 6 % (600 s, planned in about 10 s); the Fig. 2 valley at 15-18 km/h (1800-2300 s)
exhausted the shooting's budget after 20-30 s, a 7 km descent before a climb into B (700 s) and an 11 km descent
(990 s) ran for more than a minute, and Fig. 2 with a 3 m/s tail wind (850 s) took 19 s to plan."""
MOST_BRAKED_DESCENT_S = 150.0
"""Longest steep descent into B, in time at the cruise, the construction is trusted to coast and brake down [s]:
1 km of 3 % at 32 km/h (100 s) is planned, in 25-60 s; 3 km of 3 % and 3 km of 9 % (330-340 s) were refused after
5-50 s."""
_FIRST_SPEED_MPS = 20.0
"""Where Newton's method for the steady speed an energy pays for starts [m/s] (doubled until above the root)."""
_NEWTON_STEPS = 30
"""Most Newton steps for that speed [-]."""
_MOST_ARC_M = 5000.0
"""Farthest the boundary arcs are followed before they count as not meeting the cruise [m]."""
_MOST_SUBSTEPS = 50
"""Most substeps of the arcs' integration within one grid interval [-]."""


@dataclass(frozen=True)
class Outlook:
    """The construction at the cruise the target suggests, without shooting.

    Attributes
    ----------
    speed_mps : float
        The steady speed that meets the target [m/s].
    multiplier_w : float
        ``lambda`` of the cruise at that speed [W] (the median of ``v^2 dR/dv`` on the grid).
    cruise_mps : ndarray
        ``V(x)`` on the course grid [m/s].
    sections : list of (float, float, float)
        The steep sections at ``V``: start [m], end [m] and the power setting around them (1 climb, 0 descent).
    entry_m, exit_m : float or None
        Where the arc from A meets the cruise, and the arc into B [m]; ``None`` where it does not.
    """

    speed_mps: float
    multiplier_w: float
    cruise_mps: FloatArray
    sections: list[tuple[float, float, float]]
    entry_m: float | None
    exit_m: float | None

    @property
    def steep_time_s(self) -> float:
        """The time at the cruise across the steep sections [s]."""
        x = self.cruise_mps
        return float(sum((b - a) / max(float(np.min(x)), 1e-3) for a, b, _ in self.sections))


def steady_speed_mps(problem: Problem, inputs: CourseInputs) -> float:
    """The constant speed that meets the target [m/s]: ``L / t_B``, or the speed an energy pays for.

    For an energy ``E``: ``E = int (D + F)(x, v) dx + m g (h_B - h_A) + m (v_B^2 - v_A^2) / 2``
    (eq. 12 at a constant ``v``, in the course's wind; the trapezoidal rule on the
    grid), by Newton's method from above (the work grows and is convex in ``v``);
    the floor when even it costs more.
    """
    objective, boundary, x = problem.objective, problem.boundary, inputs.distance_m
    if objective.kind == "min-energy":
        return problem.course.length_m / objective.target
    m = problem.rider.mass_kg
    fixed = m * problem.gravity_mps2 * float(inputs.elevation_m[-1] - inputs.elevation_m[0])
    fixed += 0.5 * m * (boundary.end_speed_mps**2 - boundary.start_speed_mps**2)
    weights = np.zeros(x.shape)
    weights[1:] += 0.5 * np.diff(x)
    weights[:-1] += 0.5 * np.diff(x)

    def spare(v: float) -> float:
        drag, rolling, _ = problem.forces(inputs, np.full(x.shape, v))
        return float(weights @ (drag + rolling)) + fixed - objective.target

    floor = boundary.floor_mps
    if spare(floor) >= 0.0:
        return floor
    v = _FIRST_SPEED_MPS
    while spare(v) < 0.0:
        v *= 2.0
    for _ in range(_NEWTON_STEPS):
        slope = float(weights @ problem.resistance_speed_derivative(inputs, np.full(x.shape, v)))
        step = spare(v) / slope
        v = max(v - step, floor)
        if abs(step) <= 1e-9 * v:
            break
    return v


def steep_sections(problem: Problem, inputs: CourseInputs, cruise_mps: FloatArray) -> list[tuple[float, float, float]]:
    """Runs of grid nodes where holding ``V(x)`` needs ``eta > 1`` or ``eta < 0`` (eq. 8 solved for ``eta``).

    ``eta = V (R(x, V) + m V V') / N(V)``, ``V'`` by central differences on the grid.
    """
    x = inputs.distance_m
    slope = np.gradient(cruise_mps, x) if x.size > 1 else np.zeros_like(x)
    power = cruise_mps * (problem.resistance_n(inputs, cruise_mps) + problem.rider.mass_kg * cruise_mps * slope)
    setting = power / problem.rider.max_power(cruise_mps)
    kind = np.where(setting > 1.0, 1, np.where(setting < 0.0, -1, 0))
    changes = np.flatnonzero(np.diff(kind)) + 1
    starts = np.concatenate(([0], changes))
    ends = np.concatenate((changes, [kind.size])) - 1
    return [
        (float(x[i]), float(x[j]), 1.0 if kind[i] > 0 else 0.0)
        for i, j in zip(starts.tolist(), ends.tolist(), strict=True)
        if kind[i] != 0
    ]


def arc_meets_cruise(
    problem: Problem, inputs: CourseInputs, cruise_mps: FloatArray, forward: bool, speed_mps: float
) -> float | None:
    """Where the boundary arc from A (``forward``) or into B meets ``V`` [m], by Heun's rule in ``v^2 / 2``.

    The arc is full power when it must gain speed towards the cruise (from A below
    ``V``, into B above it), coasting otherwise; each grid interval is split so that
    a step changes ``v^2 / 2`` by at most about 5 %. ``None`` where the arc falls to
    the floor first, or does not meet the cruise within :data:`_MOST_ARC_M`. A
    rough estimate: it decides nothing but the outlook.
    """
    x = inputs.distance_m
    order = np.arange(x.size) if forward else np.arange(x.size)[::-1]
    if abs(speed_mps - cruise_mps[order[0]]) <= 1e-9 * max(speed_mps, 1.0):
        return float(x[order[0]])
    below = speed_mps < cruise_mps[order[0]]
    setting = 1.0 if below == forward else 0.0
    m, floor = problem.rider.mass_kg, problem.boundary.floor_mps
    order = order[np.abs(x[order] - x[order[0]]) <= _MOST_ARC_M]
    lowest = int(order.min())  # the arc's window of the grid alone, as lists indexed from its first point
    window = slice(lowest, int(order.max()) + 1)
    order = order - lowest
    shape = x.shape

    def listed(values: FloatArray | float) -> list[float]:
        return np.broadcast_to(values, shape)[window].tolist()

    d, tail = listed(inputs.drag_coefficient_kg_per_m), listed(inputs.wind_tail_mps)
    cross2 = [w * w for w in listed(inputs.wind_cross_mps)]
    rolling, slope = listed(inputs.rolling_force_n), listed(inputs.rolling_force_speed_slope_n_s_per_m)
    weight = (m * problem.gravity_mps2 * inputs.grade[window]).tolist()
    grid, cruise = x[window].tolist(), cruise_mps[window].tolist()
    power = problem.rider.max_power_at

    def rate(k: int, v: float) -> float:
        relative = v - tail[k]
        resistance = d[k] * (relative * relative + cross2[k]) ** 0.5 * relative + rolling[k] + slope[k] * v + weight[k]
        return (setting * power(v) / max(v, floor) - resistance) / m

    v = speed_mps
    for a, b in zip(order[:-1].tolist(), order[1:].tolist(), strict=True):
        interval = grid[b] - grid[a]
        parts = int(min(_MOST_SUBSTEPS, max(1.0, abs(rate(a, v) * interval) / (0.05 * v * v + 0.1))))
        h = interval / parts
        for _ in range(parts):
            e = 0.5 * v * v
            first = rate(a, v)
            guess = max(e + h * first, 1e-9)
            v = (2.0 * max(e + 0.5 * h * (first + rate(b, (2.0 * guess) ** 0.5)), 1e-9)) ** 0.5
        if (v < cruise[b]) != below:
            return grid[b]
        if v <= floor:
            return None
    return None


def outlook(problem: Problem) -> Outlook:
    """The construction's outline at the cruise the target suggests (see the module); no shooting.

    Raises
    ------
    NotAdmissibleError
        Where no cruise speed exists (a tail wind faster than the rider, :func:`~.cruise.cruise_speed`).
    """
    x = problem.course.distance_m
    inputs = problem.inputs(x)
    speed = max(steady_speed_mps(problem, inputs), problem.boundary.floor_mps)
    multiplier = float(np.median(speed**2 * problem.resistance_speed_derivative(inputs, np.full(x.shape, speed))))
    cruise = np.full(x.shape, speed) if problem.is_uniform else cruise_speed(problem, inputs, multiplier)
    boundary = problem.boundary
    entry = arc_meets_cruise(problem, inputs, cruise, True, boundary.start_speed_mps)
    free = problem.objective.free_end_speed
    exit_ = None if free else arc_meets_cruise(problem, inputs, cruise, False, boundary.end_speed_mps)
    return Outlook(speed, multiplier, cruise, steep_sections(problem, inputs, cruise), entry, exit_)


def exact_refusal(problem: Problem) -> str | None:
    """Why the exact construction is not tried, decided before any shooting; ``None`` where it is (the module).

    Returns
    -------
    str or None
        The reason, in words for ``solver["auto_reason"]``.
    """
    if not np.isfinite(problem.objective.target):
        return None  # Problem 2 for W' alone: not the exact engine's (beyond_exact says so)
    try:
        seen = outlook(problem)
    except NotAdmissibleError as error:
        return str(error)
    sections, speed = seen.sections, format_speed(seen.speed_mps)
    if not sections:
        return None
    grid = problem.course.distance_m
    step = float(np.max(np.diff(grid))) if grid.size > 1 else 0.0
    if "latitude_deg" in problem.course.columns:
        return (
            f"the recorded course has {len(sections)} steep section(s) at about {speed}, which the construction "
            "would have to join to its arcs one by one"
        )
    if len(sections) > MOST_SECTIONS:
        return (
            f"{len(sections)} steep sections at about {speed}, more than the {MOST_SECTIONS} the construction "
            "joins to its cruise arc"
        )
    first, last = sections[0], sections[-1]
    if seen.entry_m is None or first[0] <= seen.entry_m + step:
        return (
            f"the steep section at {first[0]:.0f}-{first[1]:.0f} m begins before the arc out of the start meets "
            f"the cruise at about {speed}"
        )
    finish = _finish_refusal(problem, seen, last, step)
    if finish is not None:
        return finish
    if seen.steep_time_s > MOST_STEEP_TIME_S:
        return (
            f"its steep sections take {seen.steep_time_s:.0f} s to ride at about {speed}, more than the "
            f"{MOST_STEEP_TIME_S:.0f} s its excursions are shot across"
        )
    return None


def _finish_refusal(problem: Problem, seen: Outlook, last: tuple[float, float, float], step: float) -> str | None:
    """Why the finish is not joined to the cruise: the last steep section reaches the arc into B, or no arc does.

    A short descent into B that a rider with brakes coasts and brakes down
    (:data:`MOST_BRAKED_DESCENT_S`) is the construction's braked finish; a free
    finishing speed has no arc into B to meet.
    """
    if problem.objective.free_end_speed:
        return None
    speed, end_speed = format_speed(seen.speed_mps), problem.boundary.end_speed_mps
    coasting_in = end_speed < seen.cruise_mps[-1]
    descent = last[2] == 0.0
    braked = (
        descent
        and coasting_in
        and problem.rider.has_brakes
        and (last[1] - last[0]) / float(seen.cruise_mps[-1]) <= MOST_BRAKED_DESCENT_S
    )
    finish = seen.exit_m if seen.exit_m is not None else problem.course.end_m if descent else np.inf
    if last[1] >= finish - step and not braked:
        return (
            f"the steep section at {last[0]:.0f}-{last[1]:.0f} m reaches the arc into the finish from the cruise "
            f"at about {speed}"
        )
    if seen.exit_m is None and coasting_in and not problem.rider.has_brakes:
        return (
            f"coasting backwards from the finish at {format_speed(end_speed)} falls to the floor before it meets "
            f"the cruise at about {speed}, and the rider has no brakes"
        )
    return None
