r"""``optivelo plan COURSE_FILE --rider RIDER.toml (--time H:MM:SS | --energy 900kJ | --fastest)``.

The everyday command: plan a real course for a rider. The course file is GPX,
FIT, TCX or CSV (:func:`~optivelo.io.import_course`: resampled, elevation
cleaned, headings along the route). The rider file and the defaults are those of
:mod:`optivelo.scenario.planning`.

The ride starts from standing and finishes at whatever speed is best (a time
trial) unless ``--start-speed`` / ``--finish-speed`` or the rider file's
``[boundary]`` say otherwise; the exact engine plans a free finish as the best
of its fixed-finish plans (:mod:`optivelo.engines.exact.free_finish`), the
collocation engine a standing start after the launch at full power
(:mod:`optivelo.engines.launch`). A ``--time`` shorter than the full-power ride
from the start is refused with the shortest possible time.

``--fastest`` plans the shortest time of a critical-power rider
(``critical_power_w`` and ``w_prime_j`` in the rider file): Problem 2 with no
energy budget, the balance of W' kept non-negative, the finishing speed free,
solved by collocation. A rider without them is refused: full power
(``max_power_w``, a sprint figure) from start to finish is no ride to plan.

``--method`` is ``exact``, ``collocation`` or ``auto`` (the exact engine where
it applies, the collocation engine otherwise); by default ``auto``: real courses
have stretches (steep sections against the start or the finish, chattering
between power and coasting, descents inside speed limits) that the exact
construction refuses, and a critical-power rider is modelled by collocation only.

Damaged and unusual course files: ``--max-gap M`` joins the pieces of a paused
recording across gaps of up to M metres; ``--ignore-crc`` reads a FIT file failing its
checksum (with a note); ``--flat`` makes a file without elevations a flat course, at
``--altitude M`` (sea level unless given; the altitude sets the air density). What
was done to the file is printed as notes under the course. The rider file's names are
checked first, all of them at once, before the course is read. The whole command runs
under ``--max-seconds`` (:data:`~optivelo.budget.DEFAULT_MAX_SECONDS` unless given).


``--weather FILE.json --start T`` plans in the wind and the air of an Open-Meteo
forecast at each point's time of passage (:mod:`optivelo.scenario.weather`);
``--weather forecast`` fetches the forecast for the route.

The segments of the report, the FIT workout and the FIT course are those of the
pace card (:func:`~optivelo.outputs.pacecard.pace_card`), printed after the plan.

Every plan is compared with two rides forward-simulated on the same course
(:mod:`optivelo.ride.baselines`): at a constant power spending the plan's energy
(the time the plan saves) and at a constant speed in the plan's time (the energy
it saves, and the peak power holding that speed takes); the plan's JSON holds
them under ``baselines``.

Outputs (``--json``, ``--report``, ``--fit``, ``--fit-course``, ``--gpx``, ``--csv``) are written
only after a successful, verified solve.

A GPS course file is read and cleaned in a forked child process while the command
loads the engines (:class:`~optivelo.commands.overlap.ForkedCall`): on the 41 km
Edge 810 ride the reading took 0.43 s of processor time, the engines' loading as
long, one after the other on one core before. The child hands back the course's
samples (the same numbers); where it fails, the command reads the file itself, and
says what is wrong with it as before. The wait also sets numba's compiler up
(:func:`~optivelo.model.kernels.load_compiler`, 0.17 s of processor time that the
first compiled ride would otherwise spend after the course is read) and imports the
collocation engine with CasADi and the course modules (0.02-0.03 s, which the child's
reading usually outlasts).
"""

from __future__ import annotations

import argparse
import gc
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from optivelo.budget import add_max_seconds
from optivelo.defaults import DEFAULT_MAX_GAP_M, DEFAULT_RESOLUTION_M, METHODS
from optivelo.errors import InputError
from optivelo.units import parse_speed

if TYPE_CHECKING:
    from optivelo.commands.overlap import ForkedCall
    from optivelo.io.courses import CourseSamples, ImportedCourse
    from optivelo.model.problem import Objective, Problem
    from optivelo.ride.plan import Plan

__all__ = ["add_parser", "run"]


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
        "--rider",
        required=True,
        metavar="RIDER.toml",
        help="the rider file: [rider] and [resistance] (docs/reference/rider-file.rst)",
    )
    target = parser.add_mutually_exclusive_group(required=True)
    target.add_argument("--time", metavar="H:MM:SS", help="least energy to ride the course in this time")
    target.add_argument("--energy", metavar="ENERGY", help="least time for this energy, e.g. 900kJ")
    target.add_argument(
        "--fastest",
        action="store_true",
        help="the shortest time for a critical-power rider (critical_power_w and w_prime_j in the rider file), "
        "keeping the balance of W' >= 0",
    )
    parser.add_argument(
        "--start-speed",
        metavar="KMH",
        help="the speed at the start in km/h (or with m/s); default: the rider file's, else 0, a standing start",
    )
    parser.add_argument(
        "--finish-speed",
        metavar="KMH",
        help="the speed at the finish in km/h (or with m/s); default: the rider file's, else free (a time trial)",
    )
    parser.add_argument("--wind", metavar="SPEED@FROM_DEG", help="wind in m/s (or km/h) from a bearing, e.g. 5@270")
    parser.add_argument(
        "--resolution", type=float, metavar="M", help=f"grid step in m (default {DEFAULT_RESOLUTION_M:g}; CSV: rows)"
    )
    parser.add_argument(
        "--method",
        choices=METHODS,
        metavar="{exact,collocation,auto}",
        help="the engine; auto: exact where it applies, collocation otherwise (default: auto)",
    )
    parser.add_argument(
        "--weather",
        metavar="FILE.json",
        help="plan in the wind and air of an Open-Meteo forecast (a saved response), or 'forecast' to fetch one",
    )
    parser.add_argument(
        "--start", metavar="YYYY-MM-DDTHH:MM", help="start of the ride for --weather (the forecast's local time)"
    )
    parser.add_argument("--laps", type=int, default=1, metavar="N", help="ride a loop N times")
    parser.add_argument("--part", type=int, metavar="N", help="which part of a file holding several, from 1")
    parser.add_argument("--flat", action="store_true", help="a flat course if the file has no elevations")
    parser.add_argument(
        "--altitude", type=float, metavar="M", help="altitude in m of a --flat course, for the air density (default 0)"
    )
    parser.add_argument(
        "--max-gap",
        type=float,
        default=DEFAULT_MAX_GAP_M,
        metavar="M",
        help="join the pieces of a file (a paused recording) across gaps up to M metres (default %(default)g)",
    )
    parser.add_argument("--ignore-crc", action="store_true", help="read a FIT file failing its checksum anyway")
    add_max_seconds(parser)
    parser.add_argument(
        "--no-clean",
        action="store_true",
        help="take the file's elevations as they are (by default outliers and noise are removed; smooth records "
        "pass unchanged)",
    )
    for option, what in (("json", "the plan as JSON"), ("report", "an HTML report"), ("fit", "a FIT workout"),
                         ("fit-course", "a FIT course (route, timed for the virtual partner, with course points)"),
                         ("gpx", "a GPX track"), ("csv", "the profile as CSV")):  # fmt: skip
        parser.add_argument(f"--{option}", metavar="OUT", help=f"write {what} to OUT")
    parser.set_defaults(command=run)
    return parser


def run(args: argparse.Namespace) -> None:
    """Run ``optivelo plan``: read the course and the rider, solve, print the plan, write the outputs.

    Python's cyclic garbage collector is paused meanwhile (:func:`_collector_paused`).

    Raises
    ------
    InputError
        For a bad course file, rider file or option.
    InfeasibleError, NotAdmissibleError, VerificationError
        When the solve fails.
    """
    with _collector_paused():
        _run(args)


@contextmanager
def _collector_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector inside the block, resumed after it if it ran before.

    A plan loads numba, scipy and CasADi (millions of objects) as it goes, and each
    growth of the heap by a quarter set off a full collection that walked all of
    them: on the 41 km Edge 810 plan three full collections (and ~390 younger ones)
    took 0.2-0.35 s, where the run leaves some 2,000 objects in cycles (no more
    memory at its peak). Reference counting still frees everything else at once.

    At the end the objects are handed to the oldest generation unexamined
    (``gc.freeze`` then ``gc.unfreeze``, which also zeroes the youngest
    generation's count): re-enabled as it was, the collector would otherwise walk
    them all at the next allocation, 0.07-0.15 s as the command returns.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        gc.unfreeze()
        if enabled:
            gc.enable()


def _run(args: argparse.Namespace) -> None:
    """:func:`run`'s work."""
    from optivelo.scenario.planning import (
        build_problem,
        check_rider_file,
        parse_wind,
        read_rider_file,
        solve_planned,
    )

    speeds = {
        key: parse_speed(text, option)
        for key, text, option in (
            ("start_speed_mps", args.start_speed, "--start-speed"),
            ("end_speed_mps", args.finish_speed, "--finish-speed"),
        )
        if text is not None
    }
    rider_file = read_rider_file(args.rider)  # its names and values checked before the course is read
    if speeds:  # the command line's speeds in place of the rider file's
        rider_file["boundary"] = {**rider_file.get("boundary", {}), **speeds}
    if args.wind is not None:
        speed_mps, from_deg = parse_wind(args.wind)
        rider_file["wind"] = {"speed_mps": speed_mps, "from_deg": from_deg}
    if args.start is not None and args.weather is None:
        raise InputError("--start", "applies with --weather only")
    objective = _objective(args)
    check_rider_file(rider_file, objective)
    reading = _course_reading(args)  # in a child process, while the engines load here
    try:
        # the engines and the readers only now, not at the top: a mistake above is said without loading them
        from optivelo.engines.fastest import fastest_summary  # with it the engines (engines.dispatch)
        from optivelo.model.kernels import load_compiler
        from optivelo.ride.baselines import pacing_summary, with_baselines

        if reading is not None:  # while the child reads, not on the way after it:
            load_compiler()  # numba's set-up,
            import optivelo.engines.collocation  # and CasADi: auto's engine on a recorded course,
            import optivelo.io.courses  # noqa: F401  (what makes the child's samples a course)
        imported = _imported_course(args, reading)
    finally:
        if reading is not None:  # a child still running after a failure here (the time budget spent, ^C)
            reading.close()
    print(imported.summary())
    method = args.method or "auto"

    def solve_problem(problem: Problem) -> Plan:
        return solve_planned(problem, method, fastest=args.fastest)

    if args.weather is not None:
        from optivelo.scenario.weather import plan_course_in_weather  # with its HTTP client: only for --weather

        result = plan_course_in_weather(imported, rider_file, objective, args.weather, args.start, solve_problem)
        plan = result.plan  # its files start at the forecast's start (solver["weather"])
        print(result.summary())
    else:
        plan = solve_problem(build_problem(imported, rider_file, objective))
    plan = with_baselines(plan)
    print(fastest_summary(plan) if args.fastest else plan.summary())
    print(pacing_summary(plan))
    from optivelo.outputs.pacecard import pace_card_columns, pace_card_text

    card = pace_card_columns(plan)  # printed without pandas, which only the files need
    print("pace card:")
    print(pace_card_text(card))
    outputs = {key: getattr(args, key) for key in ("json", "report", "fit", "fit_course", "gpx", "csv")}
    if any(path is not None for path in outputs.values()):
        from optivelo.outputs.exports import write_outputs

        segments = None  # the JSON, GPX and CSV files need no card, nor pandas
        if any(outputs[key] is not None for key in ("report", "fit", "fit_course")):
            import pandas as pd

            segments = pd.DataFrame(card)
        for path in write_outputs(plan, **outputs, segments=segments):
            print(f"wrote {path}")


def _course_reading(args: argparse.Namespace) -> ForkedCall[CourseSamples] | None:
    """Start reading and cleaning a GPS course file in a forked child (:class:`~optivelo.commands.overlap.ForkedCall`).

    ``None`` for a CSV course (read as it is, at no cost worth a child).
    """
    if Path(args.course).suffix.lower() == ".csv":
        return None
    # needed on both sides (the elevation's banded solves; numba's BLAS): loaded once, before the fork
    import scipy.linalg  # noqa: F401

    from optivelo.commands.overlap import ForkedCall

    return ForkedCall(lambda: _course_samples(args))


def _course_samples(args: argparse.Namespace) -> CourseSamples:
    """The course file's track and samples (:func:`~optivelo.io.courses.course_samples`), before its fields."""
    from optivelo.io.courses import DEFAULT_CLEANING, course_samples, read_track

    track = read_track(args.course, args.part, args.max_gap, ignore_crc=args.ignore_crc)
    return course_samples(
        track,
        args.resolution,
        laps=args.laps,
        max_gap_m=args.max_gap,
        flat_if_missing=args.flat,
        altitude_m=args.altitude,
        cleaning=None if args.no_clean else DEFAULT_CLEANING,
    )


def _imported_course(args: argparse.Namespace, reading: ForkedCall[CourseSamples] | None) -> ImportedCourse:
    """The course of the file: the child's samples made a course, or (a CSV course) read here."""
    if reading is None:
        from optivelo.io.courses import import_course

        return import_course(args.course, args.resolution, laps=args.laps, part=args.part)
    return reading.result().imported()


def _objective(args: argparse.Namespace) -> Objective | None:
    """Problem 1 for ``--time``, Problem 2 for ``--energy``, ``None`` for ``--fastest``."""
    from optivelo.scenario.planning import energy_objective, time_objective

    if args.time is not None:
        return time_objective(args.time, "--time")
    if args.energy is not None:
        return energy_objective(args.energy, "--energy")
    return None
