"""``optivelo sweep SCENARIO.toml --vary KEY=VALUES ...``: a scenario solved for a grid or a table of variants.

``--vary wind.from_deg=0:360:15`` varies a key over a half-open range like
Python's ``range`` (``START:STOP:STEP``, floats allowed); ``--vary
rider.mass_kg=70,75,80`` over a list; several ``--vary`` make a Cartesian grid,
the last varying fastest. ``--rows VARIANTS.csv`` reads a table of variants, one
column per dotted key (an empty cell keeps the scenario's value); with
``--vary`` too, every row is solved at every point of the grid. Values are
numbers where they parse as numbers, strings otherwise.

The sweep runs on all cores (``--jobs N``; 1 for none) or on a Dask cluster
(``--scheduler tcp://ADDRESS``), with a progress bar on stderr. A short table of
results is printed; ``--csv`` and ``--parquet`` write the whole table, ``--plot``
draws the objective's result against the one or two inputs that vary (a polar
plot for a direction in degrees). Outputs are written atomically, after the
sweep.

The scenario's course may be a real one: ``[course] file`` a GPX, FIT or TCX
file (with ``part`` and ``laps``), or the name of a file bundled with optivelo.
The time of a time trial against the wind's direction, on a compass, is then
one command (``examples/korita-time-trial.toml``)::

    optivelo sweep examples/korita-time-trial.toml --vary wind.from_deg=0:360:30 --method auto --plot wind.png

``--method auto`` runs the exact engine where its construction applies and the
collocation engine otherwise (real courses' steep sections often need it).

Examples
--------
>>> parse_vary("wind.from_deg=0:360:90")
('wind.from_deg', [0, 90, 180, 270])
>>> parse_vary("course.builtin=maronski1994-fig2,maronski1994-fig4")
('course.builtin', ['maronski1994-fig2', 'maronski1994-fig4'])
"""

from __future__ import annotations

import argparse
import contextlib
import math
import time
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from optivelo.defaults import METHODS
from optivelo.errors import InputError
from optivelo.units import format_duration, format_energy, format_speed

if TYPE_CHECKING:  # pandas, rich and the sweep are imported where used: --help starts without them
    from pathlib import Path

    import pandas as pd
    from rich.console import Console

    from optivelo.studies.sweep import Row

    SubParsers = argparse._SubParsersAction[argparse.ArgumentParser]

__all__ = ["MAX_PRINTED_ROWS", "PLOT_OUTPUTS", "add_parser", "parse_values", "parse_vary", "run"]

MAX_PRINTED_ROWS = 20
"""Rows of results printed; the files hold them all."""

UNBOUNDED_WIDTH = 160
"""Characters per line of the printed table when the output is not a terminal."""

PLOT_OUTPUTS = ("time_s", "energy_j", "average_power_w", "average_speed_mps", "lagrange_multiplier")
"""Results ``--plot-output`` may draw."""


def add_parser(subparsers: SubParsers) -> argparse.ArgumentParser:
    """Add ``optivelo sweep`` to the subcommands of the command line.

    Parameters
    ----------
    subparsers : argparse subparsers action
        What :meth:`argparse.ArgumentParser.add_subparsers` returned.

    Returns
    -------
    argparse.ArgumentParser
        The subcommand's parser; its ``command`` default is :func:`run`.
    """
    parser = subparsers.add_parser(
        "sweep",
        help="solve a scenario for a grid or a table of variants, on all cores or a Dask cluster",
        description="Solve a scenario for many variants of its inputs; one row of results per variant.",
    )
    parser.add_argument("scenario", metavar="SCENARIO.toml", help="the scenario (docs/reference/scenario.rst)")
    parser.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="KEY=VALUES",
        help="a dotted key and its values: START:STOP:STEP (half-open, as range) or A,B,C; repeat for a grid",
    )
    parser.add_argument("--rows", metavar="VARIANTS.csv", help="a table of variants, one column per dotted key")
    parser.add_argument(
        "--method",
        default="exact",
        choices=METHODS,
        metavar="{exact,collocation,auto}",
        help="the engine; auto: exact where it applies, collocation otherwise (default: %(default)s)",
    )
    parser.add_argument("--jobs", type=int, metavar="N", help="processes (default: all cores; 1: this one only)")
    parser.add_argument("--scheduler", metavar="tcp://ADDRESS", help="solve on the Dask cluster of this scheduler")
    parser.add_argument("--batch-size", type=int, metavar="N", help="variants per task (default: chosen)")
    parser.add_argument("--csv", metavar="OUT", help="write the table of results as CSV to OUT")
    parser.add_argument("--parquet", metavar="OUT", help="write the table of results as Parquet to OUT")
    parser.add_argument(
        "--plot", metavar="PNG", help="draw a result against the varied inputs into PNG (polar for a direction)"
    )
    parser.add_argument(
        "--plot-output",
        choices=PLOT_OUTPUTS,
        metavar="NAME",
        help="the result to draw: one of %(choices)s (default: what the objective minimises)",
    )
    parser.set_defaults(command=run)
    return parser


def run(args: argparse.Namespace) -> None:
    """Run ``optivelo sweep``: check the arguments, sweep, print a short table, then write the outputs.

    Parameters
    ----------
    args : argparse.Namespace
        The arguments of :func:`add_parser`.

    Raises
    ------
    InputError
        For bad ``--vary`` or ``--rows``, options that need a package not
        installed, or a bad scenario.
    """
    from pathlib import Path

    from rich.console import Console

    from optivelo.forking import keep_freed_memory
    from optivelo.ride.plan import write_atomically
    from optivelo.studies.sweep import sweep, variants

    _check_arguments(args)
    keep_freed_memory()  # the command's process solves too (--jobs 1, the first variant) and ends with the sweep
    table = _variants(args.vary, args.rows)
    plot_inputs = _plot_inputs(variants(table)) if args.plot is not None else ()
    console = Console()
    if not console.is_terminal:  # a file or a pipe: no need to fit a window
        console.width = max(console.width, UNBOUNDED_WIDTH)
    start = time.perf_counter()
    frame = sweep(
        args.scenario,
        table,
        n_jobs=args.jobs,
        client=args.scheduler,
        method=args.method,
        batch_size=args.batch_size,
        progress=True,
    )
    _print_table(console, frame)
    _print_summary(console, frame, time.perf_counter() - start)
    if args.csv is not None:
        write_atomically(args.csv, frame.to_csv(index=False))
        print(f"wrote {args.csv}")
    if args.parquet is not None:
        write_atomically(args.parquet, frame.to_parquet(None, engine="pyarrow", index=False))
        print(f"wrote {args.parquet}")
    if args.plot is not None:
        from optivelo.outputs.plotting import plot_sweep

        plot_sweep(frame, args.plot_output or _objective_output(Path(args.scenario)), plot_inputs, args.plot)
        print(f"wrote {args.plot}")


def parse_vary(text: str) -> tuple[str, list[Any]]:
    """Parse one ``--vary KEY=VALUES``.

    Parameters
    ----------
    text : str
        ``KEY=START:STOP:STEP`` or ``KEY=A,B,C``, the key dotted (``rider.mass_kg``).

    Returns
    -------
    tuple of str and list
        The key and its values.

    Raises
    ------
    InputError
        Naming ``--vary`` and the text, for a missing ``=``, a key that is not
        ``SECTION.KEY``, or bad values.
    """
    key, equals, spec = (part.strip() for part in text.partition("="))
    if not equals or key.count(".") != 1 or not all(key.split(".")):
        raise InputError("--vary", f"{text!r} must be SECTION.KEY=VALUES, e.g. rider.mass_kg=70,75,80")
    return key, parse_values(spec, text)


def parse_values(spec: str, text: str | None = None) -> list[Any]:
    """Parse the values of ``--vary``: a half-open range ``START:STOP:STEP`` or a list ``A,B,C``.

    Parameters
    ----------
    spec : str
        The values. A range gives ``START + i STEP`` while short of ``STOP``, as
        Python's ``range`` (computed in decimal, so ``0:1:0.1`` gives 0.3, not
        0.30000000000000004); integers if all three are. A list gives each item
        as an integer, else a float, else a string.
    text : str, optional
        The whole argument, for the error message.

    Raises
    ------
    InputError
        Naming ``--vary``: for an empty value, a range whose parts are not
        numbers, a zero step, or a range with no values.

    Examples
    --------
    >>> parse_values("0:1:0.25"), parse_values("10:0:-5"), parse_values("70, 75.5,fast")
    ([0.0, 0.25, 0.5, 0.75], [10, 5], [70, 75.5, 'fast'])
    """
    given = repr(spec if text is None else text)
    if ":" in spec:
        return _range(spec, given)
    items = [item.strip() for item in spec.split(",")]
    if not all(items):
        raise InputError("--vary", f"{given}: give VALUES as A,B,C or START:STOP:STEP, without empty items")
    return [_value(item) for item in items]


def _range(spec: str, given: str) -> list[int | float]:
    """Give the values of a half-open range ``START:STOP:STEP``."""
    from decimal import Decimal, InvalidOperation

    parts = spec.split(":")
    malformed = InputError("--vary", f"{given}: a range must be START:STOP:STEP, three numbers")
    if len(parts) != 3:
        raise malformed
    try:
        start, stop, step = (Decimal(part.strip()) for part in parts)
    except InvalidOperation:
        raise malformed from None
    if not all(number.is_finite() for number in (start, stop, step)) or step == 0:
        raise InputError("--vary", f"{given}: a range needs finite numbers and a STEP other than 0")
    count = math.ceil((stop - start) / step)
    if count <= 0:
        raise InputError("--vary", f"{given}: the range is empty (STOP must lie beyond START in the direction of STEP)")
    integral = all(isinstance(_value(part), int) for part in parts)
    return [int(value) if integral else float(value) for value in (start + i * step for i in range(count))]


def _value(text: str) -> int | float | str:
    """Give a value as an integer, else a finite float, else the string itself (``"nan"`` stays a string)."""
    for number in (int, float):
        with contextlib.suppress(ValueError):
            value = number(text)
            if math.isfinite(value):
                return value
    return text.strip()


def _variants(vary: Sequence[str], rows_path: str | None) -> list[Row] | pd.DataFrame:
    """Build the variants: the grid of ``--vary``, or each row of ``--rows`` at every point of it.

    The grid alone is a list, not a table: the sweep imports pandas later, while its workers solve.
    """
    from pathlib import Path

    from optivelo.studies.sweep import variants

    grid: dict[str, list[Any]] = {}
    for text in vary:
        key, values = parse_vary(text)
        if key in grid:
            raise InputError("--vary", f"{key} is varied twice; give its values in one --vary")
        grid[key] = values
    points = variants(grid)
    if rows_path is None:
        if not grid:
            raise InputError("--vary", "give at least one --vary KEY=VALUES, or --rows VARIANTS.csv")
        return points
    import pandas as pd

    table = _read_rows(Path(rows_path))
    shared = [key for key in grid if key in table.columns]
    if shared:
        raise InputError("--vary", f"{shared[0]} is also a column of --rows {rows_path}; vary it in one place")
    return table.merge(pd.DataFrame(points, columns=list(grid)), how="cross") if grid else table


def _read_rows(path: Path) -> pd.DataFrame:
    """Read a table of variants from a CSV file, one column per dotted key."""
    import pandas as pd

    try:
        table = pd.read_csv(path, skipinitialspace=True)
    except FileNotFoundError:
        raise InputError("--rows", f"{str(path)!r}: no such file") from None
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        raise InputError("--rows", f"{str(path)!r} cannot be read as CSV: {error}") from None
    if table.empty:
        raise InputError("--rows", f"{str(path)!r} has no rows of variants")
    return table


def _check_arguments(args: argparse.Namespace) -> None:
    """Check, before a sweep, the options that go together, and that the packages they need are installed."""
    import importlib.util

    if args.jobs is not None and args.scheduler is not None:
        raise InputError("--jobs", f"{args.jobs} given together with --scheduler {args.scheduler}; give one")
    if args.scheduler is not None and importlib.util.find_spec("distributed") is None:
        raise InputError("--scheduler", "needs dask.distributed: pip install 'dask[distributed]'")
    if args.parquet is not None and importlib.util.find_spec("pyarrow") is None:
        raise InputError("--parquet", "needs pyarrow: pip install pyarrow")


def _plot_inputs(rows: Sequence[Row]) -> tuple[str, ...]:
    """Choose the inputs of ``--plot``: the one or two keys taking several values, a direction first."""
    keys = dict.fromkeys(key for row in rows for key in row)
    varying = [key for key in keys if len({repr(row.get(key)) for row in rows}) > 1]
    if not 1 <= len(varying) <= 2:
        raise InputError(
            "--plot", f"draws a result against one or two inputs taking several values; this sweep has {varying}"
        )
    return tuple(sorted(varying, key=lambda key: not key.endswith("_deg")))


def _objective_output(path: Path) -> str:
    """Give the result the scenario's objective minimises: ``energy_j``, or ``time_s`` for ``min-time``."""
    import tomllib

    with path.open("rb") as stream:
        objective = tomllib.load(stream).get("objective", {})
    return "time_s" if isinstance(objective, Mapping) and objective.get("kind") == "min-time" else "energy_j"


def _print_table(console: Console, frame: pd.DataFrame) -> None:
    """Print the first :data:`MAX_PRINTED_ROWS` results in people's units, then why those that failed did."""
    from rich import box
    from rich.table import Table

    from optivelo.studies.sweep import OUTPUT_COLUMNS

    inputs = [str(column) for column in frame.columns[: len(frame.columns) - len(OUTPUT_COLUMNS)]]
    table = Table(box=box.SIMPLE_HEAD, pad_edge=False)
    table.add_column("#", justify="right")
    for heading in _headings(inputs):
        table.add_column(heading, no_wrap=True)
    for heading in ("time", "energy", "power", "speed"):
        table.add_column(heading, justify="right", no_wrap=True)
    table.add_column("status", no_wrap=True)
    records = frame.head(MAX_PRINTED_ROWS).to_dict("records")
    for number, record in enumerate(records):
        results = (
            [
                format_duration(record["time_s"]),
                format_energy(record["energy_j"]),
                f"{record['average_power_w']:.0f} W",
                format_speed(record["average_speed_mps"]),
            ]
            if record["status"] == "ok"
            else [""] * 4
        )
        table.add_row(str(number), *(_cell(record[key]) for key in inputs), *results, record["status"])
    if len(frame) > MAX_PRINTED_ROWS:
        table.caption = f"... and {len(frame) - MAX_PRINTED_ROWS} more rows (all of them in --csv or --parquet)"
    console.print(table)
    for number, record in enumerate(records):
        if record["error"]:
            console.print(f"#{number}: {record['error']}", highlight=False)


def _headings(inputs: Sequence[str]) -> list[str]:
    """Head the input columns by their keys without the section (``mass_kg``), unless two would read the same."""
    keys = [key.partition(".")[2] for key in inputs]
    return keys if len(set(keys)) == len(keys) else list(inputs)


def _print_summary(console: Console, frame: pd.DataFrame, seconds: float) -> None:
    """Print how many variants were solved and failed, and how fast [variants/s]."""
    failed = int((frame["status"] != "ok").sum())
    console.print(
        f"{len(frame)} variants: {len(frame) - failed} solved, {failed} failed, in {seconds:.1f} s "
        f"({len(frame) / seconds:.1f} per second)"
    )


def _cell(value: Any) -> str:
    """Show an input value: numbers in short form, a missing value empty."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return f"{value:g}" if isinstance(value, float) else str(value)
