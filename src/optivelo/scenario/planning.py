r"""A course file and a rider file into a :class:`~optivelo.model.problem.Problem` (what ``optivelo plan`` solves).

The rider file holds the ``[rider]`` and ``[resistance]`` sections of a
scenario, and may hold ``[wind]`` and ``[boundary]``, and two sections of its own:

``[atmosphere]``
    ``temperature_c``, ``relative_humidity`` (0 to 1), ``sea_level_pressure_pa``:
    the day's weather. With ``resistance.cda_m2`` given without
    ``air_density_kg_per_m3``, the drag coefficient follows the air density
    along the course's elevation (:func:`~optivelo.model.atmosphere.drag_coefficient_field`),
    by the standard atmosphere for what the section does not give.
``[[surface]]``
    ``start_m``, ``end_m``, ``crr``: stretches of another rolling resistance
    (gravel, cobbles) than ``resistance.crr``, which it then needs
    (:func:`~optivelo.model.atmosphere.rolling_force_field`).

A real course is ridden with brakes: without ``rider.brake_deceleration_mps2`` the
rider brakes at up to :data:`DEFAULT_BRAKE_DECELERATION_MPS2` (scenarios of
``optivelo solve`` keep the paper's rider, who does not brake), and corners at
up to ``rider.lateral_acceleration_mps2``, by default
:data:`~optivelo.io.corners.DEFAULT_LATERAL_ACCELERATION_MPS2`: a course with
positions gets speed limits in its corners (:func:`~optivelo.io.corners.with_corner_limits`).

Defaults of ``[boundary]`` where neither the rider file nor the command line
gives one (a time trial): ``start_speed_mps = 0``, a standing start, and a free
finish -- the plan ends at whatever speed is best (``Objective.free_end_speed``),
no braking into an imposed speed. ``end_speed_mps`` then only carries a
placeholder, the average speed (``length / time``; for an energy the steady
speed in still air that spends it,
:math:`E = (\bar d v^2 + \bar F) L + m g (h_B - h_A) + \tfrac12 m (v^2 - v_A^2)`),
which sets the floor ``v_min`` no higher than it. The exact engine solves a
free finish as the best of its fixed-finish plans
(:mod:`optivelo.engines.exact.free_finish`); collocation leaves it free.

A target time shorter than the full-power ride from the start (no ride is
faster) is refused before any engine runs, with that shortest possible time.
The fastest ride (``objective = None``) needs a critical-power rider: without
``critical_power_w`` and ``w_prime_j`` it would hold ``max_power_w``, a sprint
figure, from start to finish.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from optivelo.bounds import SPEED_MPS
from optivelo.budget import time_budget
from optivelo.errors import InfeasibleError, InputError, NotAdmissibleError
from optivelo.model.atmosphere import SEA_LEVEL_PRESSURE_PA, Surface, drag_coefficient_field, rolling_force_field
from optivelo.model.course import Course
from optivelo.model.fields import Field
from optivelo.model.problem import DEFAULT_MIN_SPEED_MPS, Boundary, Objective, Problem
from optivelo.model.resistance import Resistance
from optivelo.model.wind import Wind
from optivelo.scenario.loader import SCHEMA, check_keys, load_scenario, read_toml
from optivelo.units import format_duration, parse_duration, parse_energy

if TYPE_CHECKING:  # the engines, readers and rides are imported where used: a rider file is checked without them
    from optivelo.engines.collocation.warm import WarmStart
    from optivelo.io.courses import ImportedCourse
    from optivelo.ride.plan import Plan

__all__ = [
    "DEFAULT_BRAKE_DECELERATION_MPS2",
    "RIDER_SCHEMA",
    "RIDER_SECTIONS",
    "STANDING_START_MPS",
    "build_problem",
    "check_rider_file",
    "check_target_time",
    "energy_objective",
    "parse_target",
    "parse_wind",
    "plan_course",
    "read_rider_file",
    "solve_planned",
    "time_objective",
]

RIDER_SECTIONS = ("rider", "resistance", "wind", "boundary", "atmosphere", "surface")
"""The sections a rider file may hold."""

ATMOSPHERE_KEYS = {
    "temperature_c": "the air temperature along the course in degC",
    "relative_humidity": "the relative humidity, from 0 (dry) to 1 (saturated)",
    "sea_level_pressure_pa": "the air pressure reduced to sea level (QNH) in Pa",
}
SURFACE_KEYS = ("start_m", "end_m", "crr")
RIDER_SCHEMA: dict[str, tuple[str, ...]] = {
    **{name: tuple(SCHEMA[name]) for name in ("rider", "resistance", "wind", "boundary")},
    "atmosphere": tuple(ATMOSPHERE_KEYS),
    "surface": SURFACE_KEYS,
}
"""The sections of a rider file and their keys."""

DEFAULT_BRAKE_DECELERATION_MPS2 = 3.0
"""The hardest braking of a rider on a real course unless ``rider.brake_deceleration_mps2`` says [m/s^2]:
firm braking on a dry road."""

STANDING_START_MPS = 0.0
"""The start speed unless the rider file or the command line gives one [m/s]: a time trial starts from standing."""

_PLACEHOLDER_COURSE = {"builtin": "maronski1994-fig2", "resolution_m": 40_000.0}
"""A two-point built-in course that carries a rider file through the scenario loader; replaced by the real course."""

_WIND = re.compile(r"\s*([0-9]*\.?[0-9]+)\s*(m/s|km/h)?\s*@\s*(-?[0-9]*\.?[0-9]+)\s*", re.IGNORECASE)


def parse_wind(text: str) -> tuple[float, float]:
    """``"5@270"`` (m/s), ``"18km/h@270"`` or ``"5 m/s @ 270"`` to (speed [m/s], bearing it blows from [deg]).

    Examples
    --------
    >>> parse_wind("5@270")
    (5.0, 270.0)
    >>> parse_wind("18km/h@90")
    (5.0, 90.0)
    """
    match = _WIND.fullmatch(text)
    if match is None:
        raise InputError("--wind", f"must be SPEED@FROM_DEG, e.g. 5@270 (m/s) or 18km/h@270, got {text!r}")
    speed, unit, bearing = match.groups()
    scale = 1.0 / 3.6 if (unit or "").lower() == "km/h" else 1.0
    return float(speed) * scale, float(bearing)


def build_problem(
    imported: ImportedCourse,
    rider_file: Mapping[str, Any],
    objective: Objective | None,
    wind: Wind | None = None,
    air_density_kg_per_m3: Field | None = None,
    *,
    start_speed_mps: float | None = None,
    end_speed_mps: float | None = None,
) -> Problem:
    """The problem of a course and a rider file (see the module for the defaults).

    Parameters
    ----------
    imported : ImportedCourse
        The course.
    rider_file : mapping
        The rider file's sections.
    objective : Objective or None
        What to optimise; ``None`` for the fastest ride (a critical-power rider's).
    wind : Wind, optional
        The wind along the course (a forecast's); the rider file must then give none.
    air_density_kg_per_m3 : Field, optional
        The air density along the course (a forecast's), for a drag area
        ``resistance.cda_m2``; a density the rider file fixes is kept.
    start_speed_mps, end_speed_mps : float, optional
        ``v_A`` and ``v_B`` [m/s] in place of the rider file's ``[boundary]``; by
        default a standing start and a free finish.

    Raises
    ------
    InputError
        Naming the key at fault; for the fastest ride of a rider without W'.
    InfeasibleError
        For a target time shorter than the shortest possible time.
    """
    from optivelo.io.corners import DEFAULT_LATERAL_ACCELERATION_MPS2, with_corner_limits

    given_boundary = dict(rider_file.get("boundary", {}))
    for key, value in (("start_speed_mps", start_speed_mps), ("end_speed_mps", end_speed_mps)):
        if value is not None:
            given_boundary[key] = value
    loaded = _placeholder_problem(
        rider_file, objective, given_boundary, {"lateral_acceleration_mps2": DEFAULT_LATERAL_ACCELERATION_MPS2}
    )
    course = imported.course
    if loaded.rider.lateral_acceleration_mps2 is not None:
        course = with_corner_limits(course, loaded.rider.lateral_acceleration_mps2)
    resistance = _resistance(loaded, rider_file, course, air_density_kg_per_m3)
    problem = dataclasses.replace(loaded, course=course, resistance=resistance)
    if wind is not None:
        if "wind" in rider_file:
            raise InputError(
                "wind", "the forecast gives the wind: drop [wind] from the rider file (or --wind), or --weather"
            )
        problem = dataclasses.replace(problem, wind=wind)
    free = "end_speed_mps" not in given_boundary
    if free:
        end = min(_average_speed_mps(problem, objective), SPEED_MPS.high)  # a placeholder: not imposed
        if course.speed_limit_mps is not None:  # a finish in a corner: arrive at its limit
            end = min(end, course.speed_limit_mps.at(course.end_m))
        start = problem.boundary.start_speed_mps
        floor = given_boundary.get("min_speed_mps")
        if floor is None:  # the placeholder finish does not lower the floor: a slow target would lower its own limit
            floor = min(DEFAULT_MIN_SPEED_MPS, start) if start > 0.0 else DEFAULT_MIN_SPEED_MPS
        boundary = Boundary(start, max(end, floor), floor)
        objective_free = dataclasses.replace(problem.objective, free_end_speed=True)
        problem = dataclasses.replace(problem, boundary=boundary, objective=objective_free)
    _ = problem.wind_fields  # a wind vector on a course without a heading fails here, naming the key
    if objective is not None:
        check_target_time(problem)
    return problem


def check_target_time(problem: Problem) -> None:
    """Refuse a target time shorter than the shortest possible time: full power from the start all the way.

    No ride is faster anywhere than full power from ``v_A`` (solutions of the
    state equation do not cross), whatever the finishing speed, brakes or W'.

    Raises
    ------
    InfeasibleError
        Saying the shortest possible time (``limit``, [s]); also when full power
        cannot carry the rider to the finish.
    """
    from optivelo.engines.fastest import full_power_time_s

    objective = problem.objective
    if objective.kind != "min-energy":
        return
    try:
        shortest = full_power_time_s(problem)
    except NotAdmissibleError:  # faster than the model covers: no bound to give
        return
    if objective.target < shortest:
        extra = " (the rider's W' makes it longer still)" if problem.rider.has_w_prime else ""
        raise InfeasibleError(
            f"the target time {format_duration(objective.target)} is shorter than the shortest possible time on "
            f"this course, {format_duration(shortest)} at full power all the way from the start{extra}; "
            "give a longer time, or plan the fastest ride",
            limit=shortest,
        )


def check_rider_file(rider_file: Mapping[str, Any], objective: Objective | None) -> None:
    """Check the values of a rider file's sections (and, for the fastest ride, W'), before any course is read.

    What :func:`build_problem` checks first, without the engines, the readers
    or a course: ``optivelo plan`` says what is wrong with a rider file at once.

    Raises
    ------
    InputError
        Naming the key at fault.
    """
    _placeholder_problem(rider_file, objective, dict(rider_file.get("boundary", {})), {})


def _placeholder_problem(
    rider_file: Mapping[str, Any],
    objective: Objective | None,
    given_boundary: dict[str, Any],
    rider_defaults: dict[str, float],
) -> Problem:
    """The rider file's problem on a placeholder course (:data:`_PLACEHOLDER_COURSE`), its values checked.

    The rider brakes at :data:`DEFAULT_BRAKE_DECELERATION_MPS2` and takes
    ``rider_defaults`` unless the file says otherwise; the boundary is
    ``given_boundary``, a standing start by default.
    """
    sections = {name: table for name, table in rider_file.items() if name not in ("atmosphere", "surface", "boundary")}
    if isinstance(sections["rider"], Mapping):  # otherwise the scenario loader names the bad section
        sections["rider"] = {
            "brake_deceleration_mps2": DEFAULT_BRAKE_DECELERATION_MPS2,
            **rider_defaults,
            **sections["rider"],
        }
    start = given_boundary.get("start_speed_mps", STANDING_START_MPS)
    placeholder = start if isinstance(start, int | float) and start > 0.0 else DEFAULT_MIN_SPEED_MPS
    scenario = {
        **sections,
        "course": _PLACEHOLDER_COURSE,
        "boundary": {"start_speed_mps": start, "end_speed_mps": placeholder, **given_boundary},
        "objective": {"kind": "min-energy", "time_s": 1.0} if objective is None else _objective_table(objective),
    }
    loaded = load_scenario(scenario)
    if objective is None:
        _check_fastest_rider(loaded)
    return loaded


def _check_fastest_rider(problem: Problem) -> None:
    """Refuse the fastest ride of a rider without critical power and W' (it would ride ``max_power_w`` throughout)."""
    rider = problem.rider
    if rider.has_w_prime:
        return
    raise InputError(
        "rider.critical_power_w",
        "the fastest ride needs the rider's critical power and W': give critical_power_w [W] and w_prime_j [J] "
        "in the [rider] section of the rider file (the optivelo fitness command fits them to your rides' power "
        "files); without them it would hold max_power_w, a sprint figure, from start to finish",
    )


def read_rider_file(path: str | Path) -> dict[str, Any]:
    """The sections of a rider file, checked for their names.

    Parameters
    ----------
    path : str or Path
        A TOML file with ``[rider]`` and ``[resistance]`` (and optionally ``[wind]``,
        ``[boundary]``, ``[atmosphere]``, ``[[surface]]``).

    Raises
    ------
    InputError
        For a missing file, bad TOML, a missing section, or unknown sections or keys (all of them at
        once, with the nearest valid names).
    """
    path = Path(path)
    data = read_toml(path, "no such rider file; give a TOML file with [rider] and [resistance]")
    check_keys(data, RIDER_SCHEMA, f"the rider file {str(path)!r}")
    for name in ("rider", "resistance"):
        if name not in data:
            raise InputError(name, f"the rider file {str(path)!r} needs a [{name}] section")
    return data


def parse_target(text: str) -> Objective | None:
    """A target as riders write it: ``"1:05:00"`` (a time), ``"900kJ"`` (an energy) or ``"fastest"``.

    Returns
    -------
    Objective or None
        Problem 1 for a time, Problem 2 for an energy, ``None`` for the fastest ride.

    Examples
    --------
    >>> parse_target("1:05:00").target
    3900.0
    >>> parse_target("900kJ").kind
    'min-time'
    >>> parse_target("fastest") is None
    True
    """
    stripped = text.strip()
    if stripped.lower() == "fastest":
        return None
    if ":" in stripped:
        return time_objective(stripped, "target")
    try:
        parse_energy(stripped, "target")
    except InputError:  # neither a time nor an energy: say all three forms, not only the energy's
        forms = "a time H:MM:SS (1:05:00), an energy with J, kJ, MJ or kcal (900kJ) or 'fastest'"
        raise InputError("target", f"must be {forms}, got {text!r}") from None
    return energy_objective(stripped, "target")


def time_objective(text: str, key: str) -> Objective:
    """Problem 1 for a duration ``H:MM:SS`` given under ``key``."""
    time_s = parse_duration(text, key)
    if time_s <= 0.0:
        raise InputError(key, f"must be a positive duration, got {text!r}")
    return Objective.min_energy(time_s)


def energy_objective(text: str, key: str) -> Objective:
    """Problem 2 for an energy such as ``900kJ`` given under ``key``."""
    energy_j = parse_energy(text, key)
    if energy_j <= 0.0:
        raise InputError(key, f"must be a positive energy, got {text!r}")
    return Objective.min_time(energy_j)


def plan_course(
    course: ImportedCourse | str | Path,
    rider_file: Mapping[str, Any] | str | Path,
    objective: Objective | None,
    *,
    method: str = "auto",
    wind: tuple[float, float] | None = None,
    max_seconds: float | None = None,
    start_speed_mps: float | None = None,
    end_speed_mps: float | None = None,
    warm: WarmStart | None = None,
    preview: bool = False,
) -> Plan:
    """Plan a course for a rider: the verified plan ``optivelo plan`` prints.

    Parameters
    ----------
    course : ImportedCourse, str or Path
        The course, or a GPX/FIT/TCX/CSV file read at the default resolution.
    rider_file : mapping, str or Path
        The rider file's sections, or the path of the file.
    objective : Objective or None
        What to optimise; ``None`` for the fastest ride (:func:`~optivelo.engines.fastest.solve_fastest`).
    method : {"auto", "exact", "collocation"}
        The engine.
    wind : (float, float), optional
        A wind of this speed [m/s] from this bearing [deg], in place of the file's ``[wind]``.
    max_seconds : float, optional
        A time budget [s] for reading and solving (:func:`~optivelo.budget.time_budget`); none by default.
    start_speed_mps, end_speed_mps : float, optional
        ``v_A`` and ``v_B`` [m/s] (see :func:`build_problem`): a standing start and a free finish by default.
    warm : WarmStart, optional
        The previous plan's of this course and rider with another target of the same kind, to start
        the collocation engine from (:func:`~optivelo.engines.dispatch.solve_warm`); the plan is the same.
    preview : bool
        With ``warm``, a preview (the web page's slider while dragged): re-planned to a looser IPOPT
        tolerance, verified as any plan, without the baselines.

    Returns
    -------
    Plan
        The verified plan, with its :mod:`~optivelo.ride.baselines` (constant power, constant speed).
    """
    from optivelo.engines.dispatch import solve_warm
    from optivelo.io.courses import ImportedCourse, import_course
    from optivelo.ride.baselines import with_baselines

    with time_budget(max_seconds, "the plan"):
        sections = dict(read_rider_file(rider_file) if isinstance(rider_file, str | Path) else rider_file)
        imported = course if isinstance(course, ImportedCourse) else import_course(course)
        if wind is not None:
            sections["wind"] = {"speed_mps": wind[0], "from_deg": wind[1]}
        problem = build_problem(
            imported, sections, objective, start_speed_mps=start_speed_mps, end_speed_mps=end_speed_mps
        )
        if objective is None or warm is None:
            plan = solve_planned(problem, method, fastest=objective is None)
        else:
            plan = solve_warm(problem, method, warm, preview)
        return plan if preview else with_baselines(plan)


def solve_planned(problem: Problem, method: str, fastest: bool) -> Plan:
    """The verified plan of a problem of :func:`build_problem` by ``method``.

    The fastest ride (:func:`~optivelo.engines.fastest.solve_fastest`) where ``fastest``
    (a problem built without an objective), else :func:`~optivelo.engines.dispatch.solve`.
    """
    from optivelo.engines.dispatch import solve
    from optivelo.engines.fastest import solve_fastest

    return solve_fastest(problem, method) if fastest else solve(problem, method)


def _objective_table(objective: Objective) -> dict[str, Any]:
    """The ``[objective]`` section of a scenario for an objective."""
    key = "time_s" if objective.kind == "min-energy" else "energy_j"
    return {"kind": objective.kind, key: objective.target}


def _resistance(
    problem: Problem, rider_file: Mapping[str, Any], course: Course, air_density_kg_per_m3: Field | None
) -> Resistance:
    """``d(x)`` from the weather along the course when the rider gives a drag area; ``F(x)`` with surfaces."""
    given = rider_file["resistance"]
    drag = problem.resistance.drag_coefficient_kg_per_m
    atmosphere = _table(rider_file, "atmosphere", tuple(ATMOSPHERE_KEYS))
    free_density = "cda_m2" in given and "air_density_kg_per_m3" not in given
    if air_density_kg_per_m3 is not None and free_density:
        if atmosphere:
            raise InputError("atmosphere", "the forecast gives the air: drop [atmosphere] from the rider file")
        x = course.distance_m
        drag = Field.from_samples(x, 0.5 * float(given["cda_m2"]) * air_density_kg_per_m3(x))
    elif free_density:
        drag = drag_coefficient_field(
            float(given["cda_m2"]),
            course,
            _number(atmosphere, "temperature_c"),
            _number(atmosphere, "relative_humidity") or 0.0,
            _number(atmosphere, "sea_level_pressure_pa") or SEA_LEVEL_PRESSURE_PA,
        )
    elif atmosphere:
        raise InputError("atmosphere", "applies with resistance.cda_m2 only (without resistance.air_density_kg_per_m3)")
    rolling = problem.resistance.rolling_force_n
    surfaces = rider_file.get("surface", [])
    if surfaces:
        if "crr" not in given:
            raise InputError("surface", "needs resistance.crr, the rolling resistance coefficient off the surfaces")
        rolling = rolling_force_field(
            float(given["crr"]), problem.rider.mass_kg, problem.gravity_mps2, _surfaces(surfaces)
        )
    return Resistance(drag, rolling, problem.resistance.rolling_force_speed_slope_n_s_per_m, problem.resistance.given)


def _table(data: Mapping[str, Any], name: str, keys: tuple[str, ...]) -> dict[str, Any]:
    """A section of the rider file (empty when absent), its keys checked."""
    table = data.get(name, {})
    if not isinstance(table, Mapping):
        raise InputError(name, f"must be a table of keys ([{name}]), got {table!r}")
    for key in table:
        if key not in keys:
            raise InputError(f"{name}.{key}", f"unknown key; valid keys of [{name}]: {', '.join(keys)}")
    return dict(table)


def _number(table: Mapping[str, Any], key: str, section: str = "atmosphere") -> float | None:
    """A finite number of a section, ``None`` when absent."""
    if key not in table:
        return None
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{section}.{key}", f"must be a finite number, got {value!r}")
    return float(value)


def _surfaces(tables: Any) -> list[Surface]:
    """The ``[[surface]]`` tables as surfaces."""
    if not isinstance(tables, list):
        raise InputError("surface", f"must be an array of tables ([[surface]]), got {tables!r}")
    surfaces = []
    for table in tables:
        checked = _table({"surface": table}, "surface", SURFACE_KEYS)
        values = [_number(checked, key, "surface") for key in SURFACE_KEYS]
        if any(value is None for value in values):
            raise InputError("surface", f"each [[surface]] needs {', '.join(SURFACE_KEYS)}; got {table!r}")
        start_m, end_m, crr = (float(value) for value in values if value is not None)
        surfaces.append(Surface(start_m, end_m, crr))
    return surfaces


def _average_speed_mps(problem: Problem, objective: Objective | None) -> float:
    """The default finishing speed: the average speed of the ride asked for [m/s] (see the module)."""
    course = problem.course
    if objective is None:
        return problem.boundary.start_speed_mps or DEFAULT_MIN_SPEED_MPS
    if objective.kind == "min-energy":
        return course.length_m / objective.target
    x = course.distance_m
    inputs = problem.inputs(x)
    mass = problem.rider.mass_kg
    start = problem.boundary.start_speed_mps
    climb = mass * problem.gravity_mps2 * float(inputs.elevation_m[-1] - inputs.elevation_m[0])
    spare = objective.target - float(np.mean(inputs.rolling_force_n)) * course.length_m - climb + 0.5 * mass * start**2
    if spare <= 0.0:
        raise InputError(
            "--energy",
            f"{objective.target / 1000.0:.1f} kJ does not cover the rolling resistance and the climb of this course "
            f"at any speed ({(objective.target - spare) / 1000.0:.1f} kJ before the air resistance)",
        )
    return math.sqrt(spare / (float(np.mean(inputs.drag_coefficient_kg_per_m)) * course.length_m + 0.5 * mass))
