"""Scenario files: a whole problem in one TOML file (or dict), SI units in the key names.

The sections and keys are the public contract (``docs/reference/scenario.rst``): ``[course]``,
``[rider]``, ``[resistance]``, ``[wind]`` (optional), ``[boundary]`` and
``[objective]``. Unknown sections or keys, missing required keys, values of the
wrong type and non-physical values (outside :mod:`optivelo.bounds`) raise
:class:`~optivelo.errors.InputError` naming the dotted key (``"rider.mass_kg"``),
the value given and what is valid. Every unknown section and key of a file is
reported at once, each with the nearest valid name ("did you mean ..."), before
any course is read.

Examples
--------
>>> problem = load_scenario({
...     "course": {"builtin": "maronski1994-fig2"},
...     "rider": {"weight_n": 750, "max_power_w": 906},
...     "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5},
...     "boundary": {"start_speed_mps": 5 / 3.6, "end_speed_mps": 55 / 3.6},
...     "objective": {"kind": "min-energy", "time_s": 3600},
... })
>>> problem.course.length_m, round(problem.rider.mass_kg, 2)
(40000.0, 76.45)
"""

from __future__ import annotations

import difflib
import math
import numbers
import os
import tomllib
from collections import OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar, cast

from optivelo.bounds import (
    DRAG_COEFFICIENT_KG_PER_M,
    ELEVATION_M,
    LENGTH_M,
    MAX_GAP_M,
    RESOLUTION_M,
    ROLLING_FORCE_N,
    WEIGHT_N,
    Bound,
)
from optivelo.budget import time_budget
from optivelo.errors import InputError
from optivelo.model.course import Course, circular_track, maronski1994_fig2
from optivelo.model.fields import Field
from optivelo.model.problem import (
    DEFAULT_MIN_SPEED_MPS,
    STANDARD_GRAVITY_MPS2,
    Boundary,
    Objective,
    ObjectiveKind,
    Problem,
    check_gravity,
)
from optivelo.model.resistance import STANDARD_AIR_DENSITY_KG_PER_M3, Resistance
from optivelo.model.rider import PowerTable, Rider
from optivelo.model.wind import Wind

if TYPE_CHECKING:
    from optivelo.ride.plan import Plan

__all__ = [
    "BUILTIN_COURSES",
    "DEFAULT_RESOLUTION_M",
    "MAX_EARLIER_OBJECTS",
    "SCHEMA",
    "EarlierObjects",
    "check_keys",
    "course_path",
    "load_scenario",
    "read_source",
    "read_toml",
    "solve_scenario",
]

ScenarioSource = str | os.PathLike[str] | Mapping[str, Any]

_T = TypeVar("_T")

DEFAULT_RESOLUTION_M = 10.0
"""Grid step of a built-in course unless ``course.resolution_m`` is given [m]."""

MAX_EARLIER_OBJECTS = 64
"""Objects an :class:`EarlierObjects` holds [-]: the course, rider, resistance and wind of 16 scenarios that share
none of them (a sweep's batch), more where they share some."""

MAX_WIND_SPEED_MPS = 40.0
"""Largest wind speed a scenario may give [m/s] (a hurricane)."""

SCHEMA: dict[str, dict[str, str]] = {
    "course": {
        "builtin": 'the name of a built-in course, "maronski1994-fig2" or "maronski1994-fig4"',
        "file": "the path of a course file (.csv, .gpx, .fit, .tcx), relative to the scenario file; "
        "where there is none, the name of a file bundled with optivelo (korita-zbevnica.gpx, 4078723797.fit)",
        "part": "which part of a GPX, FIT or TCX file holding several far apart, counted from 1",
        "laps": "how many times to ride the loop of a GPX, FIT or TCX file, at least 1",
        "max_gap_m": "the largest gap in m between the pieces of a GPX, FIT or TCX file (a paused recording) "
        "bridged by a straight line (500 m unless given)",
        "resolution_m": "the step of the course grid in m",
        "clean_elevation": "whether to clean the elevations of a GPX, FIT or TCX file (true by default: outliers "
        "and noise removed, smooth records kept as they are); false takes the recorded elevations as they are",
        "length_m": "the length of a built-in course (of a lap for maronski1994-fig4) in m",
        "hill_height_m": "the depth of the valley of maronski1994-fig2 in m",
        "start_heading_deg": "the compass bearing at the start of maronski1994-fig4 in degrees",
    },
    "rider": {
        "mass_kg": "the mass of rider plus bicycle in kg",
        "weight_n": "the weight of rider plus bicycle in N",
        "max_power_w": "the rider's maximal power N(v) in W: a number, or a table "
        "{speed_mps = [...], power_w = [...]} (or [[speed_mps, power_w], ...]) of at least two speeds",
        "critical_power_w": "the rider's critical power CP in W, with w_prime_j",
        "w_prime_j": "the work W' the rider can do above the critical power in J, with critical_power_w",
        "brake_deceleration_mps2": "the hardest braking in m/s^2 (about 3); left out, the rider does not brake",
        "lateral_acceleration_mps2": "the highest lateral acceleration v^2/r the rider corners at in m/s^2 "
        "(about 4); gives a course with positions speed limits in its corners",
    },
    "resistance": {
        "drag_coefficient_kg_per_m": "the drag coefficient d = rho C_D S / 2 in kg/m (the paper uses 0.189)",
        "cda_m2": "the drag area C_D S in m^2",
        "air_density_kg_per_m3": "the air density in kg/m^3, used with cda_m2",
        "rolling_force_n": "the rolling and bearing resistance in N (the paper uses 5)",
        "crr": "the rolling resistance coefficient (times the weight)",
        "rolling_force_speed_slope_n_s_per_m": "the growth of the rolling and bearing resistance with the speed "
        "dF/dv in N s/m, at least 0 (eq. 28)",
        "gravity_mps2": "the gravitational acceleration in m/s^2",
    },
    "wind": {
        "along_mps": "a constant wind along the route in m/s, positive when assisting",
        "speed_mps": "the speed of a constant wind vector in m/s",
        "from_deg": "the compass bearing the wind blows from in degrees",
    },
    "boundary": {
        "start_speed_mps": "the speed at the start in m/s, 0 for a standing start",
        "end_speed_mps": "the speed at the finish in m/s (for a critical-power rider optional: left out, it is free)",
        "min_speed_mps": "the floor of the admissible speeds in m/s",
    },
    "objective": {
        "kind": '"min-energy" (with time_s) or "min-time" (with energy_j, or without for a critical-power rider)',
        "time_s": "the time to ride the course in s",
        "energy_j": "the external energy to spend in J",
    },
}
"""The sections of a scenario, and of each its keys with what they mean."""

REQUIRED_SECTIONS = ("course", "rider", "boundary", "objective")

BUILTIN_COURSES: dict[str, tuple[Callable[..., Course], dict[str, str]]] = {
    "maronski1994-fig2": (maronski1994_fig2, {"length_m": "length_m", "hill_height_m": "hill_height_m"}),
    "maronski1994-fig4": (circular_track, {"length_m": "lap_length_m", "start_heading_deg": "start_heading_deg"}),
}
"""Per built-in course: its function and, per scenario key, the function's parameter."""

COURSE_PARAMETERS = ("length_m", "hill_height_m", "start_heading_deg")
TRACK_PARAMETERS = ("part", "laps", "max_gap_m")
"""Keys of ``[course]`` for a GPX, FIT or TCX file only."""
COURSE_FORMATS = (".csv", ".gpx", ".fit", ".tcx")


def load_scenario(source: ScenarioSource, earlier: EarlierObjects | None = None) -> Problem:
    """Read a scenario into a :class:`~optivelo.model.problem.Problem`.

    Parameters
    ----------
    source : str, path-like or mapping
        A TOML file, or its content as a dict of sections. A relative course
        file is taken from the scenario file's directory (from the current
        directory for a dict).
    earlier : EarlierObjects, optional
        The course, rider, resistance and wind of scenarios read before: one
        built from the same sections is taken again (see :class:`EarlierObjects`).

    Raises
    ------
    InputError
        Naming the dotted key at fault, the value given and what is valid.
    """
    data, base = read_source(source)
    sections = _sections(data)
    keep = _build if earlier is None else earlier.take
    resistance = sections["resistance"]
    gravity_mps2 = resistance.number("gravity_mps2")
    gravity_mps2 = STANDARD_GRAVITY_MPS2 if gravity_mps2 is None else gravity_mps2
    check_gravity(gravity_mps2)
    rider = keep(("rider", _key(data, "rider"), gravity_mps2), lambda: _rider(sections["rider"], gravity_mps2))
    course_key = ("course", _key(data, "course"), str(base), rider.lateral_acceleration_mps2)
    course = keep(course_key, lambda: _limited_course(sections["course"], base, rider))
    boundary, free_end_speed = _boundary(sections["boundary"], rider)
    objective = _objective(sections["objective"], free_end_speed)
    objective.check_rider(rider)
    resistance_key = ("resistance", _key(data, "resistance"), course_key, rider.mass_kg)
    problem = Problem(
        course=course,
        rider=rider,
        resistance=keep(resistance_key, lambda: _resistance(resistance, course, rider.mass_kg, gravity_mps2)),
        boundary=boundary,
        objective=objective,
        wind=keep(("wind", _key(data, "wind")), lambda: _wind(sections["wind"])),
        gravity_mps2=gravity_mps2,
    )
    _ = problem.wind_fields  # a wind vector on a course without a heading fails here, not in the solver
    return problem


class EarlierObjects:
    """The course, rider, resistance and wind of the scenarios read before, by the sections they were built from.

    Scenarios that differ in a few keys (a sweep's variants) build equal objects from
    their other sections: :func:`load_scenario` takes an earlier scenario's own
    instead, which spares building them again (a course of 4,000 points and its
    checks) and lets the exact engine find the inputs and boundary arcs it made for
    them (:mod:`~optivelo.engines.exact.shared`, which finds them by identity). An
    object is taken again only for the same sections (equal ``repr``) and, for the
    course and the resistance, the same sections of the objects they depend on: the
    problem is the same as read afresh. The :data:`MAX_EARLIER_OBJECTS` objects used
    last are held, the least recently used dropped first, so one may serve scenario
    after scenario (a sweep's worker keeps one for all its variants).
    """

    def __init__(self) -> None:
        self._objects: OrderedDict[tuple[Any, ...], Any] = OrderedDict()

    def take(self, key: tuple[Any, ...], build: Callable[[], _T]) -> _T:
        """The object built for ``key``, built by ``build`` the first time (or again once dropped)."""
        objects = self._objects
        if key in objects:
            objects.move_to_end(key)
        else:
            objects[key] = build()
            while len(objects) > MAX_EARLIER_OBJECTS:
                objects.popitem(last=False)
        kept: _T = objects[key]
        return kept


def _build(key: tuple[Any, ...], build: Callable[[], _T]) -> _T:
    """Build the object, with nothing kept (``key`` unused): :meth:`EarlierObjects.take` without earlier objects."""
    return build()


def _key(data: Mapping[str, Any], name: str) -> str:
    """What identifies a section's content: its ``repr`` (``""`` when absent)."""
    return repr(data.get(name, ""))


def _limited_course(section: _Section, base: Path, rider: Rider) -> Course:
    """The course of ``[course]``, with its speed limits in the corners when the rider gives a lateral acceleration."""
    course = _course(section, base)
    if rider.lateral_acceleration_mps2 is None:
        return course
    from optivelo.io.corners import with_corner_limits  # the readers only where used

    return with_corner_limits(course, rider.lateral_acceleration_mps2)


def _resistance(section: _Section, course: Course, mass_kg: float, gravity_mps2: float) -> Resistance:
    """The resistance of ``[resistance]`` on the course, for the rider's mass [kg] and the gravity [m/s^2]."""
    return Resistance(
        _drag(section, course),
        _rolling(section, course, mass_kg, gravity_mps2),
        _rolling_slope(section),
        _given(section),
    )


def solve_scenario(source: ScenarioSource, method: str = "exact", max_seconds: float | None = None) -> Plan:
    """Read a scenario and solve it into a verified plan.

    Parameters
    ----------
    source : str, path-like or mapping
        As for :func:`load_scenario`.
    method : {"exact", "collocation", "auto"}
        The engine (see :meth:`~optivelo.model.problem.Problem.solve`).
    max_seconds : float, optional
        A time budget [s] for reading and solving (:func:`~optivelo.budget.time_budget`); none by default.

    Raises
    ------
    InputError
        For a bad scenario or method.
    InfeasibleError, NotAdmissibleError, VerificationError
        When the solve fails.
    BudgetExceededError
        When it takes longer than ``max_seconds``.
    """
    from optivelo.engines.dispatch import solve  # the engines only where used: a scenario is checked without them

    with time_budget(max_seconds, "the scenario"):
        return solve(load_scenario(source), method)


@dataclass(frozen=True)
class _Section:
    """One table of a scenario, with typed access to its keys."""

    name: str
    values: Mapping[str, Any]

    def key(self, key: str) -> str:
        """Give the dotted key, e.g. ``"rider.mass_kg"``."""
        return f"{self.name}.{key}"

    def has(self, key: str) -> bool:
        """Tell whether the key is given."""
        return key in self.values

    def meaning(self, key: str) -> str:
        """Say what the key means, with its unit."""
        return SCHEMA[self.name][key]

    def number(
        self, key: str, above: float | None = None, at_least: float | None = None, bound: Bound | None = None
    ) -> float | None:
        """Read a finite number (not a boolean), ``None`` when absent; optionally above, at least, or within a bound."""
        if key not in self.values:
            return None
        value = self.values[key]
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
            raise InputError(self.key(key), f"must be a finite number, {self.meaning(key)}; got {value!r}")
        if (above is not None and value <= above) or (at_least is not None and value < at_least):
            limit = f"above {above:g}" if above is not None else f"at least {at_least:g}"
            raise InputError(self.key(key), f"must be {limit}, {self.meaning(key)}; got {value!r}")
        return float(value) if bound is None else bound.check(self.key(key), float(value))

    def required_number(
        self, key: str, above: float | None = None, at_least: float | None = None, bound: Bound | None = None
    ) -> float:
        """Read a finite number that must be given; optionally above, at least, or within a bound."""
        value = self.number(key, above, at_least, bound)
        if value is None:
            raise InputError(self.key(key), f"is required: {self.meaning(key)}")
        return value

    def boolean(self, key: str) -> bool | None:
        """Read ``true`` or ``false``, ``None`` when absent."""
        value = self.values.get(key)
        if value is not None and not isinstance(value, bool):
            raise InputError(self.key(key), f"must be true or false, {self.meaning(key)}; got {value!r}")
        return value

    def string(self, key: str) -> str | None:
        """Read a string, ``None`` when absent."""
        value = self.values.get(key)
        if value is not None and not isinstance(value, str):
            raise InputError(self.key(key), f"must be a string, {self.meaning(key)}; got {value!r}")
        return value

    def path(self, key: str) -> Path | None:
        """Read a file path (a string, or a path-like in a dict), ``None`` when absent."""
        value = self.values.get(key)
        if value is not None and not isinstance(value, str | os.PathLike):
            raise InputError(self.key(key), f"must be a string, {self.meaning(key)}; got {value!r}")
        return None if value is None else Path(value)


def read_source(source: ScenarioSource) -> tuple[Mapping[str, Any], Path]:
    """Read the scenario's sections and the directory that relative course files are taken from."""
    if isinstance(source, Mapping):
        return source, Path.cwd()
    path = Path(source)
    return read_toml(path, "no such scenario file; give the path of a TOML scenario"), path.parent


def read_toml(path: Path, missing: str) -> dict[str, Any]:
    """Read a TOML file; :class:`~optivelo.errors.InputError` naming the path, with ``missing`` where there is none."""
    try:
        with path.open("rb") as stream:
            return tomllib.load(stream)
    except FileNotFoundError:
        raise InputError(str(path), missing) from None
    except tomllib.TOMLDecodeError as error:
        raise InputError(str(path), f"is not valid TOML: {error}") from None
    except UnicodeDecodeError as error:
        byte = error.object[error.start : error.start + 1]
        raise InputError(
            str(path), f"is not UTF-8 text, as TOML must be: byte {error.start} is {byte!r} (a binary file, or UTF-16?)"
        ) from None
    except IsADirectoryError:
        raise InputError(str(path), "is a directory, not a TOML file") from None
    except OSError as error:
        raise InputError(str(path), f"cannot be read: {error}") from None
    except (ValueError, RecursionError, MemoryError) as error:
        raise InputError(str(path), f"is not valid TOML ({type(error).__name__}: {error})") from None


def _sections(data: Mapping[str, Any]) -> dict[str, _Section]:
    """Check the names of sections and keys and the required sections; give every section, empty when absent."""
    check_keys(data, {name: tuple(keys) for name, keys in SCHEMA.items()})
    for name in REQUIRED_SECTIONS:
        if name not in data:
            raise InputError(name, f"the section [{name}] is required, with keys among {', '.join(SCHEMA[name])}")
    return {name: _Section(name, data.get(name, {})) for name in SCHEMA}


def check_keys(data: Mapping[str, Any], schema: Mapping[str, tuple[str, ...]], what: str = "a scenario") -> None:
    """Check every section and key name at once against ``schema``, suggesting the nearest valid name.

    Parameters
    ----------
    data : mapping
        The file's sections.
    schema : mapping of str to tuple of str
        The valid sections, and for each its valid keys; a section may be an array of such tables.
    what : str
        What the file is, for the message.

    Raises
    ------
    InputError
        Naming every unknown section or key (the field lists them all), each with "did you mean" when
        a valid name is close, or a section that is not a table.

    Examples
    --------
    >>> try:
    ...     check_keys({"rider": {"mas_kg": 80, "max_pwer_w": 900}}, {"rider": ("mass_kg", "max_power_w")})
    ... except InputError as error:
    ...     print(error.field)
    ...     print(str(error).split(": ", 2)[2].split("; ")[0])
    rider.mas_kg, rider.max_pwer_w
    unknown key rider.mas_kg = 80 (did you mean rider.mass_kg?)
    """
    unknown: list[tuple[str, str]] = []  # (field, what is wrong with it)
    sections_seen: set[str] = set()
    for name, table in data.items():
        if name not in schema:
            unknown.append((f"[{name}]", f"unknown section [{name}]{_did_you_mean(str(name), list(schema), '[{}]')}"))
            continue
        tables = table if isinstance(table, list) and all(isinstance(t, Mapping) for t in table) else [table]
        for number, entry in enumerate(tables, start=1):
            if not isinstance(entry, Mapping):
                raise InputError(str(name), f"must be a table of keys ([{name}]), got {_short(entry)}")
            where = name if tables is not table else f"{name}[{number}]"
            for key in entry:
                if key not in schema[name]:
                    sections_seen.add(name)
                    hint = _did_you_mean(str(key), list(schema[name]), f"{where}.{{}}")
                    unknown.append((f"{where}.{key}", f"unknown key {where}.{key} = {_short(entry[key])}{hint}"))
    if not unknown:
        return
    valid = [f"valid keys of [{name}]: {', '.join(schema[name])}" for name in sorted(sections_seen)]
    if any(field.startswith("[") for field, _ in unknown):
        valid.append(f"valid sections: {', '.join(schema)}")
    listing = "; ".join(problem for _, problem in unknown)
    heading = "" if len(unknown) == 1 else f"{len(unknown)} unknown names in {what}: "
    raise InputError(", ".join(field for field, _ in unknown), f"{heading}{listing}; {'; '.join(valid)}")


def _short(value: Any) -> str:
    """A value for a message, cut to 40 characters."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _did_you_mean(name: str, valid: list[str], pattern: str) -> str:
    """``" (did you mean rider.mass_kg?)"`` for the closest valid name, or nothing when none is close."""
    close = difflib.get_close_matches(name, valid, n=1, cutoff=0.6)
    return f" (did you mean {pattern.format(close[0])}?)" if close else ""


def _course(section: _Section, base: Path) -> Course:
    """Build a built-in course or read one from a file."""
    builtin = section.string("builtin")
    file = section.path("file")
    if builtin is not None and file is not None:
        raise InputError("course.file", f"{str(file)!r} given together with course.builtin = {builtin!r}; give one")
    resolution_m = section.number("resolution_m", bound=RESOLUTION_M)
    if builtin is not None:
        return _builtin_course(section, builtin, DEFAULT_RESOLUTION_M if resolution_m is None else resolution_m)
    if file is None:
        raise InputError("course", f"needs builtin = one of {_builtin_names()}, or file = a CSV path")
    return _file_course(section, base, file, resolution_m)


def _builtin_course(section: _Section, builtin: str, resolution_m: float) -> Course:
    """Build a course of :data:`BUILTIN_COURSES` with the parameters given."""
    if builtin not in BUILTIN_COURSES:
        raise InputError("course.builtin", f"unknown course {builtin!r}; valid: {_builtin_names()}")
    function, parameters = BUILTIN_COURSES[builtin]
    for key in (*COURSE_PARAMETERS, *TRACK_PARAMETERS, "clean_elevation"):
        if section.has(key) and key not in parameters:
            raise InputError(
                section.key(key),
                f"{section.values[key]!r} given, but builtin {builtin!r} takes only {', '.join(parameters)}",
            )
    bounds = {"length_m": LENGTH_M, "hill_height_m": ELEVATION_M}
    arguments = {
        name: section.number(key, bound=bounds.get(key)) for key, name in parameters.items() if section.has(key)
    }
    return function(resolution_m=resolution_m, **arguments)


def _file_course(section: _Section, base: Path, file: Path, resolution_m: float | None) -> Course:
    """Read a course from a file, ``file`` taken relative to the directory ``base`` (see :func:`course_path`)."""
    for key in COURSE_PARAMETERS:
        if section.has(key):
            raise InputError(section.key(key), f"{section.values[key]!r} given, but it goes with course.builtin only")
    suffix = file.suffix.lower()
    if suffix not in COURSE_FORMATS:
        raise InputError("course.file", f"{str(file)!r} must be a {', '.join(COURSE_FORMATS)} file")
    from optivelo.io.bundled import BUNDLED_COURSES
    from optivelo.io.csv import read_course_csv

    path = course_path(base, file)
    if not path.is_file():
        raise InputError(
            "course.file",
            f"{str(file)!r}: no such file {str(path)!r} (bundled, by name alone: {', '.join(BUNDLED_COURSES)})",
        )
    part, laps = (_whole_number(section, key, suffix) for key in ("part", "laps"))
    max_gap_m = section.number("max_gap_m", bound=MAX_GAP_M)
    clean = section.boolean("clean_elevation")
    if suffix == ".csv":
        if max_gap_m is not None:
            raise InputError("course.max_gap_m", f"{max_gap_m:g} given, but it goes with a GPX, FIT or TCX file")
        if clean is not None:
            raise InputError(
                section.key("clean_elevation"), "goes with a GPX, FIT or TCX file; a CSV course is not cleaned"
            )
        return read_course_csv(path, resolution_m=resolution_m)
    from optivelo.io.courses import DEFAULT_CLEANING, read_course
    from optivelo.io.track import DEFAULT_MAX_GAP_M

    return read_course(
        path,
        resolution_m=resolution_m,
        part=part,
        laps=1 if laps is None else laps,
        max_gap_m=DEFAULT_MAX_GAP_M if max_gap_m is None else max_gap_m,
        cleaning=None if clean is False else DEFAULT_CLEANING,
    )


def _whole_number(section: _Section, key: str, suffix: str) -> int | None:
    """Read ``part`` or ``laps`` of a GPS file: a whole number of at least 1, ``None`` when absent."""
    value = section.number(key, at_least=1.0)
    if value is None:
        return None
    if suffix == ".csv":
        raise InputError(section.key(key), f"{value:g} given, but it goes with a GPX, FIT or TCX file, not CSV")
    if not value.is_integer():
        raise InputError(section.key(key), f"must be a whole number, {section.meaning(key)}; got {value!r}")
    return int(value)


def course_path(base: Path, file: Path) -> Path:
    """Give the path of a course file: ``file`` relative to the directory ``base``, else the bundled file of that name.

    A bare name (no folder) of :data:`~optivelo.io.BUNDLED_COURSES` with no such
    file in ``base`` gives the file bundled with optivelo; any other path is
    ``base / file``, whether it exists or not.
    """
    from optivelo.io.bundled import BUNDLED_COURSES, bundled_course_path

    path = base / file
    if path.is_file() or file.parent != Path():
        return path
    return bundled_course_path(file.name) if file.name in BUNDLED_COURSES else path


def _rider(section: _Section, gravity_mps2: float) -> Rider:
    """Build the rider from exactly one of mass and weight, with the critical power and W' if given."""
    mass_kg = section.number("mass_kg")
    weight_n = section.number("weight_n", bound=WEIGHT_N)
    max_power_w = _max_power(section)
    if mass_kg is not None and weight_n is not None:
        raise InputError("rider.weight_n", f"{weight_n!r} given together with rider.mass_kg = {mass_kg!r}; give one")
    if weight_n is not None:
        mass_kg = weight_n / gravity_mps2
    if mass_kg is None:
        raise InputError("rider.mass_kg", f"is required: {section.meaning('mass_kg')}; or give rider.weight_n in N")
    if weight_n is not None and weight_n <= 0.0:
        raise InputError("rider.weight_n", f"must be a positive weight in N, got {weight_n!r}")
    return Rider(
        mass_kg,
        max_power_w,
        section.number("critical_power_w"),
        section.number("w_prime_j"),
        section.number("brake_deceleration_mps2"),
        section.number("lateral_acceleration_mps2"),
    )


def _max_power(section: _Section) -> float | PowerTable:
    """``N(v)``: a number, or a table of speeds and powers (:class:`~optivelo.model.rider.PowerTable`)."""
    value = section.values.get("max_power_w")
    if isinstance(value, Mapping | list):
        key = section.key("max_power_w")
        if isinstance(value, Mapping):
            unknown = sorted(set(value) - {"speed_mps", "power_w"})
            if unknown or not {"speed_mps", "power_w"} <= set(value):
                raise InputError(key, f"as a table needs exactly the keys speed_mps and power_w, got {sorted(value)}")
            speeds, powers = value["speed_mps"], value["power_w"]
        else:
            if not all(isinstance(row, list) and len(row) == 2 for row in value):
                raise InputError(key, f"as rows must be [speed_mps, power_w] pairs, got {value!r}")
            speeds, powers = [row[0] for row in value], [row[1] for row in value]
        return PowerTable.from_samples(speeds, powers, key)
    return section.required_number("max_power_w", above=0.0)


def _source(section: _Section, keys: tuple[str, str], course: Course) -> str:
    """Find which of two alternative keys, or the course file's column named like the first, gives a quantity.

    Returns the key, or ``"column"``.
    """
    given = [key for key in keys if section.has(key)]
    column = keys[0] in course.columns
    if len(given) + column > 1:
        others = [f"{section.key(key)} = {section.values[key]!r}" for key in given[1:]]
        others += [f"the {keys[0]} column of the course file"] if column else []
        raise InputError(
            section.key(given[0]),
            f"{section.values[given[0]]!r} given together with {' and '.join(others)}; give only one",
        )
    if not given and not column:
        raise InputError(
            section.key(keys[0]),
            f"is required: {section.meaning(keys[0])}; or give {section.key(keys[1])} "
            f"({section.meaning(keys[1])}), or a {keys[0]} column in a course file",
        )
    return "column" if column else given[0]


def _drag(section: _Section, course: Course) -> Field:
    """Build ``d(x)`` [kg/m]: given, from the drag area and air density, or per point from the course file."""
    source = _source(section, ("drag_coefficient_kg_per_m", "cda_m2"), course)
    density = section.number("air_density_kg_per_m3")
    if density is not None and source != "cda_m2":
        raise InputError(
            "resistance.air_density_kg_per_m3", f"{density!r} given, but it is used only with resistance.cda_m2"
        )
    if source == "column":
        return Field.from_samples(course.columns["distance_m"], course.columns["drag_coefficient_kg_per_m"])
    if source == "cda_m2":
        cda_m2 = section.required_number("cda_m2")
        density = STANDARD_AIR_DENSITY_KG_PER_M3 if density is None else density
        return Field.constant(Resistance.drag_coefficient_from_cda(cda_m2, density))
    return Field.constant(section.required_number("drag_coefficient_kg_per_m", bound=DRAG_COEFFICIENT_KG_PER_M))


def _rolling(section: _Section, course: Course, mass_kg: float, gravity_mps2: float) -> Field:
    """Build ``F(x)`` [N]: given, from the rolling coefficient, or per point from the course file."""
    source = _source(section, ("rolling_force_n", "crr"), course)
    if source == "column":
        return Field.from_samples(course.columns["distance_m"], course.columns["rolling_force_n"])
    if source == "crr":
        return Field.constant(Resistance.rolling_force_from_crr(section.required_number("crr"), mass_kg, gravity_mps2))
    return Field.constant(section.required_number("rolling_force_n", bound=ROLLING_FORCE_N))


def _given(section: _Section) -> dict[str, float]:
    """The numbers of a section as the user gave them (checked by the readers that use them)."""
    numbers = {key: value for key, value in section.values.items() if not isinstance(value, bool)}
    return {key: float(value) for key, value in numbers.items() if isinstance(value, int | float)}


def _rolling_slope(section: _Section) -> Field:
    """``F_1 = dF/dv`` [N s/m] (eq. 28); zero unless given."""
    return Field.constant(section.number("rolling_force_speed_slope_n_s_per_m", at_least=0.0) or 0.0)


def _wind(section: _Section) -> Wind:
    """Build still air, a wind along the route, or a wind vector."""
    along_mps = section.number("along_mps")
    vector = [key for key in ("speed_mps", "from_deg") if section.has(key)]
    if along_mps is not None:
        if vector:
            raise InputError(
                "wind.along_mps",
                f"{along_mps!r} given together with wind.{vector[0]}; give along_mps, or speed_mps and from_deg",
            )
        if abs(along_mps) > MAX_WIND_SPEED_MPS:
            limit = f"{MAX_WIND_SPEED_MPS:g}"
            raise InputError("wind.along_mps", f"must lie in [-{limit}, {limit}] m/s, got {along_mps!r}")
        return Wind.along(along_mps)
    if not vector:
        return Wind.still()
    if len(vector) == 1:
        missing = "from_deg" if vector[0] == "speed_mps" else "speed_mps"
        raise InputError(section.key(missing), f"is required with wind.{vector[0]}: {section.meaning(missing)}")
    return Wind.vector(section.required_number("speed_mps"), section.required_number("from_deg"))


def _boundary(section: _Section, rider: Rider) -> tuple[Boundary, bool]:
    """Build the start and finish speeds and the floor, and tell whether the finishing speed is free.

    A critical-power rider may leave ``end_speed_mps`` out; it is then free, and the
    boundary's end speed (not imposed) is set to the start speed.
    """
    start_speed_mps = section.required_number("start_speed_mps")
    end_speed_mps = section.number("end_speed_mps")
    if end_speed_mps is None and not rider.has_w_prime:
        raise InputError(
            "boundary.end_speed_mps",
            f"is required: {section.meaning('end_speed_mps')}; it may be left out only with "
            "rider.critical_power_w and rider.w_prime_j",
        )
    free = end_speed_mps is None
    if end_speed_mps is None:  # not imposed: a placeholder the boundary accepts
        end_speed_mps = start_speed_mps if start_speed_mps > 0.0 else DEFAULT_MIN_SPEED_MPS
    return Boundary(start_speed_mps, end_speed_mps, section.number("min_speed_mps")), free


def _objective(section: _Section, free_end_speed: bool) -> Objective:
    """Build Problem 1 or 2 with its target, and whether the finishing speed is free."""
    kind = section.string("kind")
    if kind is None:
        raise InputError("objective.kind", f"is required: {section.meaning('kind')}")
    return Objective(
        cast(ObjectiveKind, kind), section.number("time_s"), section.number("energy_j"), free_end_speed=free_end_speed
    )


def _builtin_names() -> str:
    """List the names of the built-in courses."""
    return ", ".join(map(repr, BUILTIN_COURSES))
