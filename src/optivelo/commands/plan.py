r"""``optivelo plan COURSE_FILE --rider RIDER.toml (--time H:MM:SS | --energy 900kJ | --fastest)``.

The everyday command: plan a real course for a rider. The course file is GPX,
FIT, TCX or CSV (:func:`~optivelo.io.import_course`: resampled, elevation
cleaned, headings along the route). The rider file holds the ``[rider]`` and
``[resistance]`` sections of a scenario (INTERFACE.md), and may hold ``[wind]``
and ``[boundary]``, and two sections of its own:

``[atmosphere]``
    ``temperature_c``, ``relative_humidity`` (0 to 1), ``sea_level_pressure_pa``:
    the day's weather. With ``resistance.cda_m2`` given without
    ``air_density_kg_per_m3``, the drag coefficient follows the air density
    along the course's elevation (:func:`~optivelo.atmosphere.drag_coefficient_field`),
    by the standard atmosphere for what the section does not give.
``[[surface]]``
    ``start_m``, ``end_m``, ``crr``: stretches of another rolling resistance
    (gravel, cobbles) than ``resistance.crr``, which it then needs
    (:func:`~optivelo.atmosphere.rolling_force_field`).

A real course is ridden with brakes: without ``rider.brake_deceleration_mps2`` the
rider brakes at up to :data:`DEFAULT_BRAKE_DECELERATION_MPS2` (scenarios of
``optivelo solve`` keep the paper's rider, who does not brake).

Defaults of ``[boundary]`` where the rider file gives none (a time trial):
``start_speed_mps`` is the paper's 5 km/h (a standing start), and
``end_speed_mps`` the average speed -- the paper's engine needs a finishing
speed, and the average is where an optimal ride on a long course arrives
(riding on at the cruise speed, without a final arc): ``length / time`` for
``--time``; for ``--energy`` the steady speed in still air that spends that energy,
:math:`E = (\bar d v^2 + \bar F) L + m g (h_B - h_A) + \tfrac12 m (v^2 - v_A^2)`.

``--fastest`` plans the shortest time, the finishing speed free
(:func:`~optivelo.fastest.solve_fastest`): full power all the way from the
start (the upper border of the admissible domain), integrated exactly, with
``lagrange_multiplier = 0`` (no time or energy is prescribed); it fails, saying
where, if full power stalls on a climb, and is refused on a course with a speed
limit that full power would pass. For a critical-power rider it is Problem 2
with no energy budget, the balance of W' kept non-negative, solved by
collocation.

``--method`` is ``exact``, ``collocation`` or ``auto`` (the exact engine where
it applies, the collocation engine otherwise); by default ``auto``: real courses
have stretches (steep sections against the start or the finish, chattering
between power and coasting, descents inside speed limits) that the exact
construction refuses, and a critical-power rider is modelled by collocation only.

Outputs (``--json``, ``--report``, ``--fit``, ``--gpx``, ``--csv``) are written
only after a successful, verified solve.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..atmosphere import SEA_LEVEL_PRESSURE_PA, Surface, drag_coefficient_field, rolling_force_field
from ..course import Course
from ..errors import InputError
from ..fastest import fastest_summary, solve_fastest
from ..io.courses import DEFAULT_RESOLUTION_M, ImportedCourse, import_course
from ..problem import DEFAULT_MIN_SPEED_MPS, METHODS, Boundary, Objective, Problem
from ..resistance import Resistance
from ..scenario import load_scenario, read_toml
from ..units import parse_duration, parse_energy

__all__ = ["DEFAULT_BRAKE_DECELERATION_MPS2", "RIDER_SECTIONS", "add_parser", "build_problem", "parse_wind", "run"]

RIDER_SECTIONS = ("rider", "resistance", "wind", "boundary", "atmosphere", "surface")
"""The sections a rider file may hold."""

ATMOSPHERE_KEYS = {
    "temperature_c": "the air temperature along the course in degC",
    "relative_humidity": "the relative humidity, from 0 (dry) to 1 (saturated)",
    "sea_level_pressure_pa": "the air pressure reduced to sea level (QNH) in Pa",
}
SURFACE_KEYS = ("start_m", "end_m", "crr")

DEFAULT_BRAKE_DECELERATION_MPS2 = 3.0
"""The hardest braking of a rider on a real course unless ``rider.brake_deceleration_mps2`` says [m/s^2]:
firm braking on a dry road."""

_PLACEHOLDER_COURSE = {"builtin": "maronski1994-fig2", "resolution_m": 40_000.0}
"""A two-point built-in course that carries a rider file through the scenario loader; replaced by the real course."""

_WIND = re.compile(r"\s*([0-9]*\.?[0-9]+)\s*(m/s|km/h)?\s*@\s*(-?[0-9]*\.?[0-9]+)\s*", re.IGNORECASE)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> argparse.ArgumentParser:
    """Add the ``plan`` command to the command line's subcommands.

    Parameters
    ----------
    subparsers : argparse subparsers
        What ``ArgumentParser.add_subparsers`` returned.

    Returns
    -------
    argparse.ArgumentParser
        The command's parser, with ``command = run`` as its default.
    """
    parser = subparsers.add_parser(
        "plan",
        help="plan a real course (GPX, FIT, TCX, CSV) for a rider",
        description="Plan the speed and power along a course for a rider: least energy for a time, "
        "or least time for an energy.",
    )
    parser.add_argument("course", metavar="COURSE_FILE", help="the course: a .gpx, .fit, .tcx or .csv file")
    parser.add_argument(
        "--rider", required=True, metavar="RIDER.toml", help="[rider] and [resistance] (see INTERFACE.md)"
    )
    target = parser.add_mutually_exclusive_group(required=True)
    target.add_argument("--time", metavar="H:MM:SS", help="least energy to ride the course in this time")
    target.add_argument("--energy", metavar="ENERGY", help="least time for this energy, e.g. 900kJ")
    target.add_argument(
        "--fastest",
        action="store_true",
        help="the shortest time, finishing at any speed: full power all the way (critical-power rider: by collocation)",
    )
    parser.add_argument("--wind", metavar="SPEED@FROM_DEG", help="wind in m/s (or km/h) from a bearing, e.g. 5@270")
    parser.add_argument(
        "--resolution", type=float, metavar="M", help=f"grid step in m (default {DEFAULT_RESOLUTION_M:g}; CSV: rows)"
    )
    parser.add_argument(
        "--method",
        choices=METHODS,
        metavar="{exact,collocation,auto}",
        help="the engine; auto: exact where it applies, collocation otherwise "
        "(default: auto)",
    )
    parser.add_argument("--laps", type=int, default=1, metavar="N", help="ride a loop N times")
    parser.add_argument("--part", type=int, metavar="N", help="which part of a file holding several, from 1")
    parser.add_argument("--flat", action="store_true", help="a flat course if the file has no elevations")
    for option, what in (("json", "the plan as JSON"), ("report", "an HTML report"), ("fit", "a FIT workout"),
                         ("gpx", "a GPX track"), ("csv", "the profile as CSV")):  # fmt: skip
        parser.add_argument(f"--{option}", metavar="OUT", help=f"write {what} to OUT")
    parser.set_defaults(command=run)
    return parser


def run(args: argparse.Namespace) -> None:
    """Run ``optivelo plan``: read the course and the rider, solve, print the plan, write the outputs.

    Raises
    ------
    InputError
        For a bad course file, rider file or option.
    InfeasibleError, NotAdmissibleError, VerificationError
        When the solve fails.
    """
    imported = import_course(args.course, args.resolution, laps=args.laps, part=args.part, flat_if_missing=args.flat)
    rider_file = _read_rider_file(Path(args.rider))
    if args.wind is not None:
        speed_mps, from_deg = parse_wind(args.wind)
        rider_file["wind"] = {"speed_mps": speed_mps, "from_deg": from_deg}
    print(imported.summary())
    problem = build_problem(imported, rider_file, _objective(args))
    method = args.method or "auto"
    if args.fastest:
        plan = solve_fastest(problem, method)
        print(fastest_summary(plan))
    else:
        plan = problem.solve(method)
        print(plan.summary())
    outputs = {key: getattr(args, key) for key in ("json", "report", "fit", "gpx", "csv")}
    if any(path is not None for path in outputs.values()):
        from ..exports import write_outputs

        for path in write_outputs(plan, **outputs):
            print(f"wrote {path}")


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


def build_problem(imported: ImportedCourse, rider_file: Mapping[str, Any], objective: Objective | None) -> Problem:
    """The problem of a course and a rider file (see the module for the defaults).

    Parameters
    ----------
    imported : ImportedCourse
        The course.
    rider_file : mapping
        The rider file's sections.
    objective : Objective or None
        What to optimise; ``None`` for the fastest ride (the boundary then as for a time trial).

    Raises
    ------
    InputError
        Naming the key at fault.
    """
    sections = {name: table for name, table in rider_file.items() if name not in ("atmosphere", "surface")}
    if isinstance(sections["rider"], Mapping):  # otherwise the scenario loader names the bad section
        sections["rider"] = {"brake_deceleration_mps2": DEFAULT_BRAKE_DECELERATION_MPS2, **sections["rider"]}
    given_boundary = dict(sections.pop("boundary", {}))
    start = given_boundary.get("start_speed_mps", DEFAULT_MIN_SPEED_MPS)
    scenario = {
        **sections,
        "course": _PLACEHOLDER_COURSE,
        "boundary": {"start_speed_mps": start, "end_speed_mps": start, **given_boundary},
        "objective": {"kind": "min-energy", "time_s": 1.0} if objective is None else _objective_table(objective),
    }
    loaded = load_scenario(scenario)
    course = imported.course
    resistance = _resistance(loaded, rider_file, course)
    problem = dataclasses.replace(loaded, course=course, resistance=resistance)
    if "end_speed_mps" not in given_boundary:
        end = _average_speed_mps(problem, objective)
        boundary = Boundary(problem.boundary.start_speed_mps, end, given_boundary.get("min_speed_mps"))
        problem = dataclasses.replace(problem, boundary=boundary)
    _ = problem.wind_fields  # a wind vector on a course without a heading fails here, naming the key
    return problem


def _read_rider_file(path: Path) -> dict[str, Any]:
    """The sections of a rider file, checked for their names."""
    data = read_toml(path, "no such rider file; give a TOML file with [rider] and [resistance]")
    for name in data:
        if name not in RIDER_SECTIONS:
            raise InputError(str(name), f"unknown section [{name}] of a rider file; valid: {', '.join(RIDER_SECTIONS)}")
    for name in ("rider", "resistance"):
        if name not in data:
            raise InputError(name, f"the rider file {str(path)!r} needs a [{name}] section")
    return data


def _objective(args: argparse.Namespace) -> Objective | None:
    """Problem 1 for ``--time``, Problem 2 for ``--energy``, ``None`` for ``--fastest``."""
    if args.time is not None:
        time_s = parse_duration(args.time, "--time")
        if time_s <= 0.0:
            raise InputError("--time", f"must be a positive duration, got {args.time!r}")
        return Objective.min_energy(time_s)
    if args.energy is not None:
        energy_j = parse_energy(args.energy, "--energy")
        if energy_j <= 0.0:
            raise InputError("--energy", f"must be a positive energy, got {args.energy!r}")
        return Objective.min_time(energy_j)
    return None


def _objective_table(objective: Objective) -> dict[str, Any]:
    """The ``[objective]`` section of a scenario for an objective."""
    key = "time_s" if objective.kind == "min-energy" else "energy_j"
    return {"kind": objective.kind, key: objective.target}


def _resistance(problem: Problem, rider_file: Mapping[str, Any], course: Course) -> Resistance:
    """``d(x)`` from the weather along the course when the rider gives a drag area; ``F(x)`` with surfaces."""
    given = rider_file["resistance"]
    drag = problem.resistance.drag_coefficient_kg_per_m
    atmosphere = _table(rider_file, "atmosphere", tuple(ATMOSPHERE_KEYS))
    if "cda_m2" in given and "air_density_kg_per_m3" not in given:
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
    return Resistance(drag, rolling, problem.resistance.rolling_force_speed_slope_n_s_per_m)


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
        return problem.boundary.start_speed_mps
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
