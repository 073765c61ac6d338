"""The result of a solve: the optimal ride, its phases and its profile along the course.

The JSON form is the public contract of ``docs/reference/plan-json.rst``: ``time_s``,
``energy_j``, ``lagrange_multiplier``, ``phases``, ``profile`` (arrays on one
distance grid including both ends) and ``solver``.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.model.problem import CourseInputs, Problem
from optivelo.ride.simulate import PowerProgram
from optivelo.units import format_duration, format_energy, format_speed

__all__ = [
    "OPTIONAL_PROFILE_KEYS",
    "PROFILE_KEYS",
    "Phase",
    "Plan",
    "json_text",
    "profile_from_table",
    "write_atomically",
]

PhaseKind = Literal["max-power", "cruise", "coast", "brake", "limit"]

PROFILE_KEYS = (
    "distance_m",
    "speed_mps",
    "time_s",
    "power_w",
    "power_setting",
    "elevation_m",
    "grade",
    "energy_j",
    "drag_work_j",
    "rolling_work_j",
    "potential_energy_j",
    "kinetic_energy_j",
    "drag_coefficient_kg_per_m",
    "rolling_force_n",
    "wind_tail_mps",
    "wind_cross_mps",
)
"""Arrays of a plan's profile, all on one distance grid [SI units in the names].

``energy_j`` is the rider's external work so far (eq. 10); it equals
``drag_work_j + rolling_work_j + potential_energy_j + kinetic_energy_j``
(the work against drag and rolling resistance, ``m g (h - h_A)`` and
``m (v^2 - v_A^2) / 2``): the split of eq. (12).
"""

OPTIONAL_PROFILE_KEYS = (
    "w_prime_balance_j",
    "brake_force_n",
    "brake_work_j",
    "speed_limit_mps",
    "rolling_force_speed_slope_n_s_per_m",
)
"""Arrays a plan's profile has only for some problems, on the same grid [SI units in the names].

``w_prime_balance_j``: the critical-power rider's balance of W' (Skiba et al. 2015).
``brake_force_n`` and ``brake_work_j``: for a rider with brakes, the brake force
and the work the brakes have taken so far; the split of eq. (12) then reads
``energy_j = drag_work_j + rolling_work_j + potential_energy_j + kinetic_energy_j + brake_work_j``.
``speed_limit_mps``: the course's speed limit ``v_max(x)`` (eq. 29), where it has one.
``rolling_force_speed_slope_n_s_per_m``: ``F_1`` where the rolling force grows
with the speed (eq. 28); ``rolling_force_n`` is then ``F_0``.
"""


@dataclass(frozen=True)
class Phase:
    """A stretch of the course under one kind of control.

    Attributes
    ----------
    kind : {"max-power", "cruise", "coast", "brake", "limit"}
        Full power (``eta = 1``), the singular arc, coasting (``eta = 0``),
        braking, or riding at a speed limit.
    start_m, end_m : float
        Extent [m]; the switching points of the control.
    """

    kind: PhaseKind
    start_m: float
    end_m: float


@dataclass(frozen=True)
class Plan:
    """An optimal ride, verified by re-simulation.

    Attributes
    ----------
    problem : Problem
        What was solved.
    time_s : float
        Time from A to B [s].
    energy_j : float
        The rider's external work from A to B [J] (eq. 10).
    lagrange_multiplier : float
        Problem 1: ``lambda`` of eq. (19) [W], the energy the rider would save
        per second of extra time. Problem 2: ``lambda_2`` of eq. (26) [s/J],
        its reciprocal.
    phases : tuple of Phase
        The arcs of the ride from A to B.
    profile : dict of str to ndarray
        The arrays of :data:`PROFILE_KEYS`, and those of :data:`OPTIONAL_PROFILE_KEYS` the problem has.
    program : PowerProgram
        The power-setting program ``eta(x)`` that rides the plan.
    solver : dict
        Which engine ran, how long it took [s], and what it reports.
    verification : dict
        The largest differences between the plan and its re-simulation.
    baselines : dict
        What pacing buys (:func:`~optivelo.ride.baselines.with_baselines`): per
        ``"constant_power"`` and ``"constant_speed"``, that ride's ``power_w`` or
        ``speed_mps``, ``time_s``, ``energy_j`` and more; empty until computed.
    """

    problem: Problem
    time_s: float
    energy_j: float
    lagrange_multiplier: float
    phases: tuple[Phase, ...]
    profile: dict[str, FloatArray]
    program: PowerProgram
    solver: dict[str, Any] = field(default_factory=dict)
    verification: dict[str, float] = field(default_factory=dict)
    baselines: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def average_speed_mps(self) -> float:
        """Course length over time [m/s]."""
        return self.problem.course.length_m / self.time_s

    @property
    def average_power_w(self) -> float:
        """External work over time [W]."""
        return self.energy_j / self.time_s

    def phase(self, kind: PhaseKind) -> list[Phase]:
        """The phases of one kind, in order."""
        return [p for p in self.phases if p.kind == kind]

    def to_dict(self) -> dict[str, Any]:
        """The plan as plain JSON-ready data (the contract of docs/reference/plan-json.rst); no target is ``None``."""
        return self._data(lambda values: values.tolist())

    def to_json(self, path: str | os.PathLike[str] | None = None) -> str:
        """The plan as JSON text (:func:`json_text` of :meth:`to_dict`); written atomically to ``path`` if given."""
        text = json_text(self._data(lambda values: values))
        if path is not None:
            write_atomically(Path(path), text)
        return text

    def _data(self, arrays: Callable[[FloatArray], Any]) -> dict[str, Any]:
        """The data of :meth:`to_dict`, each array of the profile given as ``arrays`` makes it of a float array."""
        target = self.problem.objective.target
        keys = (*PROFILE_KEYS, *[key for key in OPTIONAL_PROFILE_KEYS if key in self.profile])
        return {
            "time_s": self.time_s,
            "energy_j": self.energy_j,
            "lagrange_multiplier": self.lagrange_multiplier,
            "objective": {"kind": self.problem.objective.kind, "target": target if math.isfinite(target) else None},
            "average_speed_mps": self.average_speed_mps,
            "average_power_w": self.average_power_w,
            "phases": [{"kind": p.kind, "start_m": p.start_m, "end_m": p.end_m} for p in self.phases],
            "profile": {key: arrays(np.asarray(self.profile[key], dtype=float)) for key in keys},
            "solver": dict(self.solver),
            "verification": dict(self.verification),
            **({"baselines": {name: dict(value) for name, value in self.baselines.items()}} if self.baselines else {}),
        }

    def summary(self) -> str:
        """A few lines for a rider: time, energy, speeds, phases (km/h, h:mm:ss, kJ)."""
        objective = self.problem.objective
        multiplier = (
            f"lambda = {self.lagrange_multiplier:.4g} W"
            if objective.kind == "min-energy"
            else f"lambda_2 = {self.lagrange_multiplier:.4g} s/J"
        )
        lines = [
            f"{self.problem.course.name}: {self.problem.course.length_m / 1000.0:.3f} km, "
            f"{'least energy for the time' if objective.kind == 'min-energy' else 'least time for the energy'}",
            f"  time       {format_duration(self.time_s)}   average {format_speed(self.average_speed_mps)}",
            f"  energy     {format_energy(self.energy_j)}   average power {self.average_power_w:.1f} W",
            f"  multiplier {multiplier}",
            "  phases:",
        ]
        speed = self.profile["speed_mps"]
        distance = self.profile["distance_m"]
        power = self.profile["power_w"]
        for run in _summary_runs(self.phases):
            first, last = run[0], run[-1]
            inside = (distance > first.start_m) & (distance < last.end_m)
            if not np.any(inside):
                inside = (distance >= first.start_m) & (distance <= last.end_m)
            low, high = speed[inside].min() * 3.6, speed[inside].max() * 3.6
            kind = first.kind if len(run) == 1 else f"{len(run)} short"
            lines.append(
                f"    {kind:<9} {first.start_m / 1000.0:9.3f} - {last.end_m / 1000.0:9.3f} km"
                f"  ({last.end_m - first.start_m:9.1f} m)  speed {low:5.1f}-{high:5.1f} km/h"
                f"  power {power[inside].min():4.0f}-{power[inside].max():4.0f} W"
                + ("" if len(run) == 1 else f"  ({', '.join(sorted({p.kind for p in run}))})")
            )
        lines.append(
            f"  solver     {self.solver.get('method')} in {self.solver.get('seconds', float('nan')) * 1000.0:.1f} ms; "
            f"re-simulated: time off by {self.verification.get('time_error_s', float('nan')):.1e} s, "
            f"energy by {self.verification.get('energy_error_j', float('nan')):.1e} J"
        )
        return "\n".join(lines)


SHORT_PHASE_M = 5.0
"""Phases shorter than this [m] that follow one another are one line of :meth:`Plan.summary` (the plan keeps them)."""


def _summary_runs(phases: tuple[Phase, ...]) -> list[list[Phase]]:
    """The phases as :meth:`Plan.summary` prints them: each alone, or consecutive short ones together.

    Two or more consecutive phases each shorter than :data:`SHORT_PHASE_M` (the switches
    of a recorded course's corners, a few decimetres apart) make one run.
    """
    runs: list[list[Phase]] = []
    for phase in phases:
        short = phase.end_m - phase.start_m < SHORT_PHASE_M
        previous = runs[-1] if runs else None
        if short and previous is not None and all(p.end_m - p.start_m < SHORT_PHASE_M for p in previous):
            previous.append(phase)
        else:
            runs.append([phase])
    return runs


def profile_from_table(
    problem: Problem, table: FloatArray, brake_force_n: FloatArray | None = None, inputs: CourseInputs | None = None
) -> dict[str, FloatArray]:
    """A plan's profile (:data:`PROFILE_KEYS`) from the engine's rows and the problem's inputs.

    Parameters
    ----------
    problem : Problem
        The problem solved.
    table : ndarray
        Rows ``x [m], v [m/s], t [s], E [J], W_D [J], W_F [J], P [W], eta [-]`` on
        the plan's distance grid.
    brake_force_n : ndarray, optional
        The brake force at the nodes [N], for a rider with brakes (zeros by default);
        the brakes' work is what eq. (12) leaves over.
    inputs : CourseInputs, optional
        ``problem.inputs`` at the table's distances, where the engine has them
        already (evaluated once, not again here).
    """
    x, energy = table[0], table[3]
    if inputs is None:
        inputs = problem.inputs(x)
    profile = _core_profile(problem, inputs, table)
    if problem.rider.has_brakes:
        profile["brake_force_n"] = np.zeros_like(x) if brake_force_n is None else np.asarray(brake_force_n, float)
        split = ("drag_work_j", "rolling_work_j", "potential_energy_j", "kinetic_energy_j")
        profile["brake_work_j"] = energy - sum(profile[key] for key in split)
    if problem.course.speed_limit_mps is not None:
        profile["speed_limit_mps"] = problem.course.speed_limit_mps(x)
    if problem.resistance.has_speed_dependent_rolling:
        profile["rolling_force_speed_slope_n_s_per_m"] = problem.resistance.rolling_force_speed_slope_n_s_per_m(x)
    return profile


def _core_profile(problem: Problem, inputs: CourseInputs, table: FloatArray) -> dict[str, FloatArray]:
    """The arrays of :data:`PROFILE_KEYS` from the engine's rows (see :func:`profile_from_table`)."""
    x, v, t, energy, drag_work, rolling_work, power, setting = table
    m = problem.rider.mass_kg
    return {
        "distance_m": x,
        "speed_mps": v,
        "time_s": t,
        "power_w": power,
        "power_setting": setting,
        "elevation_m": inputs.elevation_m,
        "grade": inputs.grade,
        "energy_j": energy,
        "drag_work_j": drag_work,
        "rolling_work_j": rolling_work,
        "potential_energy_j": m * problem.gravity_mps2 * (inputs.elevation_m - inputs.elevation_m[0]),
        "kinetic_energy_j": 0.5 * m * (v**2 - v[0] ** 2),
        "drag_coefficient_kg_per_m": inputs.drag_coefficient_kg_per_m,
        "rolling_force_n": inputs.rolling_force_n,
        "wind_tail_mps": inputs.wind_tail_mps,
        "wind_cross_mps": inputs.wind_cross_mps,
    }


def json_text(data: dict[str, Any]) -> str:
    """JSON text of an object: a line per key, and a line per key of each object inside it.

    Each value is written compact, a float array (a ``numpy.ndarray``: an array of
    the profile) as one line, a non-finite float as ``NaN`` or ``Infinity``, each
    float as the shortest text that reads back as the same float: a float array of
    finite numbers by msgspec's encoder (ten times faster than the standard
    library's on the profile: 2.8 MB of the 41 km Edge 810 plan, 90 -> 9 ms; the
    same floats, with exponents written ``1e-9`` where Python writes ``1e-09``),
    everything else by the standard library's compiled encoder (``json.dumps``
    without ``indent``: indenting falls back to its pure-Python encoder), which
    writes the non-finite floats that msgspec would make ``null``. (orjson 3.13.0
    ended ``optivelo plan --laps 3`` in a heap corruption, glibc's ``malloc():
    invalid size``.)
    """

    def entry(key: str, value: Any, margin: str) -> str:
        return f"{margin}{json.dumps(key)}: {_value_text(value)}"

    lines = []
    for key, value in data.items():
        if isinstance(value, dict) and value:
            inner = ",\n".join(entry(k, v, "  ") for k, v in value.items())
            lines.append(f" {json.dumps(key)}: {{\n{inner}\n }}")
        else:
            lines.append(entry(key, value, " "))
    return "{\n" + ",\n".join(lines) + "\n}"


def _value_text(value: Any) -> str:
    """One value as compact JSON, a float array as the list of its numbers (see :func:`json_text`)."""
    if not isinstance(value, np.ndarray):
        return json.dumps(value, separators=(",", ":"))
    if value.dtype.kind == "f" and bool(np.isfinite(value).all()):
        import msgspec  # here: only the JSON files need it

        return msgspec.json.encode(value.tolist()).decode()
    return json.dumps(value.tolist(), separators=(",", ":"))


def write_atomically(path: str | os.PathLike[str], data: str | bytes) -> Path:
    """Write text (UTF-8) or bytes to ``path`` through a temporary file and :func:`os.replace`.

    Parent folders are created; the file gets the permissions the umask allows; on
    any error the temporary file is removed and ``path`` is left as it was, so no
    half-written file is ever left behind. Returns the path.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(payload)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return target
