"""What the web page and the HTTP API do, without the web: read a course, plan it, render the files.

The planning is the command line's (``optivelo plan``): the course is read by
:func:`~optivelo.io.import_course`, the rider file checked and turned into a
:class:`~optivelo.problem.Problem` by the same builder, solved by the same
engines, and the files written by :func:`~optivelo.exports.write_outputs`.
Only the target is given as one text (``"1:05:00"``, ``"900kJ"`` or
``"fastest"``) instead of three options.
"""

from __future__ import annotations

import functools
import importlib
import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from optivelo.engines.dispatch import METHODS
from optivelo.errors import InputError
from optivelo.io.courses import COURSE_SUFFIXES, ImportedCourse, import_course
from optivelo.io.fit import IGNORE_CRC_HINT
from optivelo.model.problem import Objective, Problem
from optivelo.outputs.exports import route_track, write_outputs
from optivelo.outputs.pacecard import format_pace_card, pace_card
from optivelo.outputs.segments import headline
from optivelo.ride.plan import Plan
from optivelo.scenario import planning

if TYPE_CHECKING:  # the collocation package imports CasADi
    from optivelo.engines.collocation.warm import WarmStart

__all__ = [
    "FORMATS",
    "MAX_GRID_POINTS",
    "MAX_VIEW_POINTS",
    "WARM_MODULES",
    "CourseOptions",
    "FileFormat",
    "goal",
    "import_upload",
    "plan_course",
    "plan_in_weather",
    "render",
    "view_dict",
    "warm_up",
]

WARM_MODULES = (
    "optivelo.outputs.report",
    "optivelo.outputs.plotting",
    "optivelo.engines.collocation",
    "gpxpy.gpx",
    "fitdecode",
    "pandas",
)
"""Modules the solves and the renderers import when first used: imported once by the server (:func:`warm_up`),
so that each forked worker inherits them instead of importing them again (seconds each time)."""

MAX_VIEW_POINTS = 1500
"""Most points of the profile and the route the page is sent (every point of a coarser plan)."""
MAX_GRID_POINTS = 100_000
"""Most points of a course's grid the page plans (1,000 km at the default 10 m): a file
within the upload limit can hold a course whose solve would outlast any budget."""


@dataclass(frozen=True)
class FileFormat:
    """A file the API answers with.

    Attributes
    ----------
    media_type : str
        Its MIME type.
    filename : str
        The name it is downloaded under.
    """

    media_type: str
    filename: str


FORMATS = {
    "json": FileFormat("application/json", "plan.json"),
    "fit": FileFormat("application/vnd.ant.fit", "workout.fit"),
    "fit-course": FileFormat("application/vnd.ant.fit", "course.fit"),
    "gpx": FileFormat("application/gpx+xml", "plan.gpx"),
    "csv": FileFormat("text/csv; charset=utf-8", "plan.csv"),
    "html": FileFormat("text/html; charset=utf-8", "report.html"),
}
"""The files of a plan by the API's ``format`` name: the ``optivelo plan`` outputs, and the FIT course."""


@dataclass(frozen=True)
class CourseOptions:
    """How to read a course file, as ``optivelo plan`` takes it.

    Attributes
    ----------
    resolution_m : float or None
        Grid step [m]; the reader's default when ``None``.
    part : int or None
        Which part of a file holding several, from 1.
    laps : int
        How many times a loop is ridden.
    flat : bool
        A flat course if the file has no elevations.
    ignore_crc : bool
        Read a FIT file failing its checksum anyway (``optivelo plan --ignore-crc``).
    """

    resolution_m: float | None = None
    part: int | None = None
    laps: int = 1
    flat: bool = False
    ignore_crc: bool = False


WEB_IGNORE_CRC_HINT = 'the field ignore_crc=1 (the page\'s "read a corrupt FIT file anyway" box)'
"""What a reader's hint to read a FIT file failing its checksum says on the page and in the API."""

WARM_UP_COURSE = "distance_m,elevation_m\n0,100\n500,110\n1000,104\n1500,100\n"
"""The small course :func:`warm_up` plans (CSV): a climb and a descent of 1.5 km."""
WARM_UP_RIDER = (
    "[rider]\nmass_kg = 80\nmax_power_w = 900\nbrake_deceleration_mps2 = 3\n\n[resistance]\ncda_m2 = 0.3\ncrr = 0.004\n"
)
"""The rider file of :func:`warm_up`'s plan (the page's default rider)."""


@functools.cache
def warm_up() -> None:
    """Import :data:`WARM_MODULES` (those whose optional dependency is missing are left out); load the kernels.

    The numba kernels (:func:`~optivelo.model.kernels.compile_kernel`) are compiled on disk but
    loaded by each process on its first call: a forked worker of a server that never called them
    loaded them again for each plan (``build_problem`` of the 41 km Edge 810 recording took 1.0-1.1 s
    in such a worker, 0.07 s in a process that had run it; measured 2026-12-18, load 4).
    :func:`_load_kernels` plans a small course once in the server, by the exact engine (no IPOPT, whose
    threads should not run in a process that forks), so that every worker inherits them; and CasADi's
    IPOPT plug-in is loaded (a shared library: some 30 ms a worker), not run. Once a process.
    """
    for name in WARM_MODULES:
        try:
            importlib.import_module(name)
        except ImportError:
            continue
    _load_kernels()
    _load_ipopt()


def _load_ipopt() -> None:
    """Load CasADi's IPOPT plug-in (where CasADi is installed): the library only, no solve."""
    try:
        import casadi
    except ImportError:
        return
    casadi.load_nlpsol("ipopt")


def _load_kernels() -> None:
    """Plan :data:`WARM_UP_COURSE` for :data:`WARM_UP_RIDER` by the exact engine, with its view: the kernels loaded.

    What it plans is thrown away; a failure of the plan is logged and only leaves some kernels to the
    workers (the server starts all the same).
    """
    with tempfile.TemporaryDirectory(prefix="optivelo-warm-up-") as folder:
        path = Path(folder) / "course.csv"
        path.write_text(WARM_UP_COURSE, encoding="utf-8")
        try:
            imported = import_upload(path, CourseOptions())
            view_dict(plan_course(imported, WARM_UP_RIDER, "0:03:00", None, "exact", Path(folder)), imported)
        except Exception:  # the warm-up is only a head start: its failure must not stop the server
            logging.getLogger(__name__).exception("the warm-up plan failed; the workers load the kernels themselves")


def import_upload(path: Path, options: CourseOptions) -> ImportedCourse:
    """Read an uploaded course file as ``optivelo plan COURSE_FILE`` does.

    Raises
    ------
    InputError
        For a file of another kind than GPX, FIT, TCX or CSV, or one its reader refuses;
        for a course of more than :data:`MAX_GRID_POINTS` grid points (``resolution``).
    """
    if path.suffix.lower() not in COURSE_SUFFIXES:
        raise InputError("course", f"must be a {', '.join(COURSE_SUFFIXES)} file, got {path.name!r}")
    try:
        imported = import_course(
            path, options.resolution_m, laps=options.laps, part=options.part, flat_if_missing=options.flat,
            ignore_crc=options.ignore_crc,
        )  # fmt: skip
    except InputError as error:  # the reader's hint names the command line's flag: the page's field instead
        message = str(error).removeprefix(f"{error.field}: ").replace(IGNORE_CRC_HINT, WEB_IGNORE_CRC_HINT)
        raise InputError(error.field, message) from None
    points = int(imported.course.distance_m.size)
    if points > MAX_GRID_POINTS:
        length_m = imported.course.length_m
        coarsest_m = length_m / (MAX_GRID_POINTS - 1)
        raise InputError(
            "resolution",
            f"the course is {length_m / 1000.0:.1f} km: {points} points on this grid, more than the "
            f"{MAX_GRID_POINTS} the page plans; choose a resolution of at least {coarsest_m:.3g} m",
        )
    return imported


def plan_course(
    imported: ImportedCourse,
    rider_toml: str,
    target: str,
    wind: str | None,
    method: str,
    folder: Path,
    warm: WarmStart | None = None,
    preview: bool = False,
    weather: Path | None = None,
    start: str | None = None,
    weather_name: str = "the weather file",
) -> Plan:
    """The verified plan of a course for a rider file's text and a goal, as ``optivelo plan`` makes it.

    Parameters
    ----------
    imported : ImportedCourse
        The course (:func:`import_upload`).
    rider_toml : str
        The rider file: ``[rider]``, ``[resistance]`` and optional sections (see ``optivelo plan``).
    target : str
        The goal: ``"1:05:00"``, ``"900kJ"`` or ``"fastest"``
        (:func:`~optivelo.scenario.planning.parse_target`).
    wind : str or None
        ``"SPEED@FROM_DEG"``, e.g. ``"5@270"`` (m/s) or ``"18km/h@270"``.
    method : {"auto", "exact", "collocation"}
        The engine.
    folder : Path
        The request's folder, where the rider file is written to be read as ``optivelo plan`` reads it.
    warm : WarmStart, optional
        The previous plan's of this course, rider file, wind and method with a goal of the same
        kind (:func:`goal`), to start the collocation engine from: the same plan, sooner
        (:func:`~optivelo.engines.dispatch.solve_warm`).
    preview : bool
        A preview of the slider while dragged, re-planned from ``warm`` to a looser IPOPT tolerance
        (:func:`~optivelo.engines.collocation.warm.resolve`): verified as any plan, without the baselines.
    weather : Path, optional
        A saved Open-Meteo forecast (JSON) to plan in, as ``optivelo plan --weather FILE``; ``wind``
        and ``warm`` are then not taken (:func:`plan_in_weather`).
    start : str, optional
        The start of the ride, ``YYYY-MM-DDTHH:MM`` in the forecast's local time (``--start``).
    weather_name : str
        What the plan's ``solver["weather"]["forecast"]`` names the weather file by (the upload's
        name, not the server's path).

    Raises
    ------
    InputError
        Naming the key at fault (``rider`` for the rider file as a whole; ``weather`` and ``start``).
    InfeasibleError, NotAdmissibleError, VerificationError, SolverError
        When the solve fails.
    """
    if method not in METHODS:
        raise InputError("method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    objective = planning.parse_target(target)
    wind_vector = None
    if wind:
        try:
            wind_vector = planning.parse_wind(wind)
        except InputError as error:
            raise InputError("wind", f"must be SPEED@FROM_DEG, e.g. 5@270 (m/s) or 18km/h@270, got {wind!r}") from error
    rider_path = folder / "rider.toml"
    rider_path.write_text(rider_toml, encoding="utf-8")
    try:
        rider_file = planning.read_rider_file(rider_path)
    except InputError as error:
        field = "rider" if error.field == str(rider_path) else error.field
        message = str(error).removeprefix(f"{error.field}: ").replace(str(rider_path), "rider")  # said once, by field
        raise InputError(field, message) from None
    if weather is not None:
        if wind_vector is not None:
            raise InputError("wind", "the weather file gives the wind: leave the wind out, or the weather file")
        return plan_in_weather(imported, rider_file, objective, method, weather, start, weather_name)
    if start is not None:
        raise InputError("start", "applies with a weather file only")
    return planning.plan_course(imported, rider_file, objective, method=method, wind=wind_vector, warm=warm,
                                preview=preview)  # fmt: skip


def plan_in_weather(
    imported: ImportedCourse, rider_file: dict[str, Any], objective: Objective | None, method: str, weather: Path,
    start: str | None, name: str = "the weather file",
) -> Plan:  # fmt: skip
    """The plan in a saved forecast's weather, as ``optivelo plan --weather FILE --start T`` makes it, with baselines.

    The plan's ``solver["weather"]["forecast"]`` is ``name``, not the server's path of the file.

    Raises
    ------
    InputError
        Keyed ``weather`` or ``start`` (the command line's ``--weather`` and ``--start``), the file named as
        "the weather file", not by the server's path.
    """
    from optivelo.ride.baselines import with_baselines
    from optivelo.scenario.weather import plan_course_in_weather

    def solve_problem(problem: Problem) -> Plan:
        return planning.solve_planned(problem, method, fastest=objective is None)

    if start is None:
        raise InputError("start", "a weather file needs the start of the ride, e.g. 2026-06-01T09:00 (its local time)")
    try:
        result = plan_course_in_weather(imported, rider_file, objective, str(weather), start, solve_problem)
    except InputError as error:
        field = error.field.removeprefix("--")
        if field.startswith(str(weather)):
            field = "weather"
        message = str(error).removeprefix(f"{error.field}: ").replace(str(weather), "the weather file")
        raise InputError(field, message.replace("--start", "start")) from None
    result.plan.solver["weather"]["forecast"] = name
    return with_baselines(result.plan)


def goal(target: str) -> tuple[str, float] | None:
    """The kind of the goal ``target`` names (``"min-energy"`` for a time, ``"min-time"`` for an energy) and its value.

    The value is the time [s] or the energy [J]. ``None`` for the fastest ride, and for a goal that
    does not parse (its plan says why).

    Examples
    --------
    >>> goal("1:05:00"), goal("fastest")
    (('min-energy', 3900.0), None)
    """
    try:
        objective = planning.parse_target(target)
    except InputError:
        return None
    return None if objective is None else (objective.kind, float(objective.target))


def render(plan: Plan, file_format: str, folder: Path) -> bytes:
    """The content of one of the plan's :data:`FORMATS`, written by ``optivelo plan``'s writer into ``folder``.

    Raises
    ------
    InputError
        For an unknown format.
    """
    if file_format not in FORMATS:
        raise InputError("format", f"must be one of {', '.join(FORMATS)}, got {file_format!r}")
    path = folder / FORMATS[file_format].filename
    written = write_outputs(
        plan,
        report=path if file_format == "html" else None,
        fit=path if file_format.startswith("fit") else None,
        gpx=path if file_format == "gpx" else None,
        csv=path if file_format == "csv" else None,
        json=path if file_format == "json" else None,
        fit_kind="course" if file_format == "fit-course" else "workout",
    )
    return written[0].read_bytes()


def view_dict(plan: Plan, imported: ImportedCourse, course_name: str | None = None) -> dict[str, Any]:
    """What the page draws: the plan's figures, its profile and route thinned to :data:`MAX_VIEW_POINTS`, the pace card.

    Parameters
    ----------
    plan : Plan
        The verified plan.
    imported : ImportedCourse
        Its course, as read.
    course_name : str, optional
        The course's name on the page (the uploaded file's), the course's own by default.

    Returns
    -------
    dict
        ``plan`` (the plan JSON without its profile), ``course`` (name, length [m],
        what reading it did), ``headline`` (label and value pairs in people's units),
        ``profile`` (``distance_m``, ``elevation_m``, ``speed_mps``, ``power_w``,
        ``time_s`` and ``w_prime_balance_j`` when the rider has W'), ``route``
        (``latitude_deg``, ``longitude_deg``, ``power_w`` and whether the positions are
        made up) and ``segments`` (``columns`` and ``rows`` of the pace card's text).
    """
    summary = plan.to_dict()  # JSON-ready: not written as text and read back
    summary.pop("profile")
    profile = plan.profile
    keep = _thinned(profile["distance_m"])
    names = ("distance_m", "elevation_m", "speed_mps", "power_w", "time_s", "w_prime_balance_j")
    track = route_track(plan)
    table = format_pace_card(pace_card(plan))
    return {
        "plan": summary,
        "course": {"name": course_name or plan.problem.course.name, "length_m": plan.problem.course.length_m,
                   "summary": imported.summary()},
        "headline": headline(plan).items(),
        "profile": {name: _rounded(profile[name][keep]) for name in names if name in profile},
        "route": {
            "latitude_deg": _rounded(track.latitude_deg[keep], 6),
            "longitude_deg": _rounded(track.longitude_deg[keep], 6),
            "power_w": _rounded(profile["power_w"][keep]),
            "synthetic": track.synthetic,
        },
        "segments": {"columns": list(table.columns), "rows": table.to_numpy().tolist()},
    }


def _thinned(distance_m: np.ndarray) -> np.ndarray:
    """Indices of at most :data:`MAX_VIEW_POINTS` points spread evenly in distance, the ends kept."""
    marks = np.linspace(distance_m[0], distance_m[-1], min(distance_m.size, MAX_VIEW_POINTS))
    return np.unique(np.clip(np.searchsorted(distance_m, marks), 0, distance_m.size - 1))


def _rounded(values: np.ndarray, digits: int = 3) -> list[float]:
    """Values as a JSON list, rounded to keep the answer small."""
    return [round(float(value), digits) for value in values]
