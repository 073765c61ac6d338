"""Sweeps: one scenario solved for many variants of its inputs, on all cores or on a Dask cluster.

A sweep takes a scenario (a TOML file or its dict, see ``docs/reference/scenario.rst``) and
variations of its keys, named by their dotted key (``"wind.from_deg"``): a
Cartesian grid ``{"rider.mass_kg": [70, 75, 80], ...}``, or a table of variants
(a :class:`pandas.DataFrame` or a list of dicts, one row per variant). Each
variant is the scenario with those keys set; it is solved, and its results
become one row of a :class:`pandas.DataFrame`.

The variants are cut into batches, and each batch is solved by
:func:`_solve_batch` in one task: in this process (``n_jobs=1``), in ``n_jobs``
worker processes (all cores by default), or on a Dask cluster (``client``). The
worker processes are forks of this one, made once it has solved the first
variant, so that they start with the engines loaded; where a fork is not safe
(macOS, Windows, a process running other threads) they are joblib's. The rows
come back in the order of the variants whichever the back end, so all give the
same table except its timing column
:data:`TIMING_COLUMNS`, and except round-off: a solve's floats may differ
in their last digits (relative 1e-12 or so) from one process to another: the
exact engine's results depend on the memory layout at round-off level (as
vectorised sums may), and its root finding carries that on.

A variant that cannot be solved (infeasible, not admissible, a bad value)
becomes a row with its error's class and message: a sweep does not stop for
it. The first variant is solved first, on its own: an error there that does not
come from the value of a varied key (an unknown key, a broken scenario, an
unknown method) would fail every row, and is raised at once instead.

Examples
--------
>>> scenario = {
...     "course": {"builtin": "maronski1994-fig2", "length_m": 4000, "hill_height_m": 40},
...     "rider": {"mass_kg": 76.45, "max_power_w": 906},
...     "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5},
...     "boundary": {"start_speed_mps": 5 / 3.6, "end_speed_mps": 55 / 3.6},
...     "objective": {"kind": "min-energy", "time_s": 360},
... }
>>> frame = sweep(scenario, {"objective.time_s": [360, 60]}, n_jobs=1)
>>> frame[["objective.time_s", "status"]].to_dict("records")
[{'objective.time_s': 360, 'status': 'ok'}, {'objective.time_s': 60, 'status': 'InfeasibleError'}]
"""

from __future__ import annotations

import contextlib
import importlib
import itertools
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, Protocol, TypeAlias

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, ProgressColumn, Task, TextColumn, TimeElapsedColumn
from rich.text import Text

from optivelo.errors import InputError, OptiveloError
from optivelo.forking import can_fork, keep_freed_memory
from optivelo.scenario.loader import (
    SCHEMA,
    EarlierObjects,
    ScenarioSource,
    course_path,
    load_scenario,
    read_source,
)

if TYPE_CHECKING:
    import pandas as pd
    from dask.distributed import Client

    from optivelo.ride.plan import Plan

# pandas and joblib are imported where they are used: a worker imports this module to run _solve_batch, and needs
# neither.

__all__ = [
    "BATCHES_PER_WORKER",
    "MAX_BATCH_SIZE",
    "OUTPUT_COLUMNS",
    "TIMING_COLUMNS",
    "default_batch_size",
    "sweep",
    "variants",
]

Row = dict[str, Any]
"""One variant: dotted key to value; or the outputs of its solve."""

Variations: TypeAlias = "Mapping[str, Iterable[Any]] | pd.DataFrame | Sequence[Mapping[str, Any]]"
"""A Cartesian grid (dotted key to values), or a table of variants (one row each)."""

OUTPUT_COLUMNS = (
    "time_s",
    "energy_j",
    "lagrange_multiplier",
    "average_power_w",
    "average_speed_mps",
    "engine",
    "seconds",
    "status",
    "error",
)
"""Columns of a sweep's table after the varied inputs.

``time_s`` [s], ``energy_j`` [J], ``lagrange_multiplier`` (see
:attr:`~optivelo.ride.plan.Plan.lagrange_multiplier`), ``average_power_w`` [W],
``average_speed_mps`` [m/s]: of the plan, NaN for a failed variant.
``engine``: the solver's ``method`` ("" for a failed variant). ``seconds``: the
wall time of reading and solving the variant [s]. ``status``: ``"ok"`` or the
error's class name (``"InfeasibleError"``). ``error``: its message, "" when ok.
"""

TIMING_COLUMNS = ("seconds",)
"""Columns that differ from run to run: leave them out when comparing two sweeps' tables."""

BATCHES_PER_WORKER = 4
"""Batches per worker by default, below :data:`MAX_BATCH_SIZE`: the workers finish within a quarter of their
share of each other, with at most 4 tasks' overhead each."""

MAX_BATCH_SIZE = 16
"""Largest default batch [variants]. A task costs about 0.7 ms with joblib and 4 ms with Dask on 2 cores
(``benchmarks/bench_sweep.py --batch-sizes``): spread over 16 variants, at most 0.25 ms each, under 1 % of a
Fig. 3 solve (0.1-0.25 s); and a worker's last batch holds the others up by 16 solves at most."""


def sweep(
    scenario: ScenarioSource,
    variations: Variations,
    n_jobs: int | None = None,
    client: Client | str | None = None,
    method: str = "exact",
    batch_size: int | None = None,
    progress: bool = False,
) -> pd.DataFrame:
    """Solve a scenario for every variant of its inputs, one row of results each.

    Parameters
    ----------
    scenario : str, path-like or mapping
        The scenario, as for :func:`~optivelo.scenario.loader.load_scenario`. A course
        file is found relative to the scenario file (or the current directory for
        a dict), or else is the file bundled with optivelo of that name; it is
        handed to the workers by its absolute path: on a cluster, the workers
        must see it there.
    variations : mapping, DataFrame or sequence of mappings
        A mapping of dotted keys to sequences of values: the Cartesian grid, the
        last key varying fastest. Or a table of variants, one row each, its
        columns named by dotted keys; a missing value (None, NaN, an absent key)
        keeps the scenario's own.
    n_jobs : int, optional
        Worker processes (forked, or joblib's: see the module); all cores by
        default; 1 solves in this process; negative as in joblib (-2: all cores
        but one).
    client : dask.distributed.Client or str, optional
        Solve on this Dask cluster instead; or connect to the scheduler at this
        address (``"tcp://host:8786"``) for the sweep.
    method : str
        The engine (see :meth:`~optivelo.model.problem.Problem.solve`).
    batch_size : int, optional
        Variants per task; by default :func:`default_batch_size`.
    progress : bool
        Show a progress bar on stderr (variants done, failures, rate).

    Returns
    -------
    pandas.DataFrame
        One row per variant in the order of the variants: the varied inputs
        (columns named by the dotted keys), then :data:`OUTPUT_COLUMNS`.

    Raises
    ------
    InputError
        For bad variations or options, or when the first variant fails with an
        error that every variant would share (an unknown key, a broken scenario,
        an unknown method).
    ImportError
        When ``client`` is an address and dask.distributed is not installed.

    Notes
    -----
    The first variant is solved in this process before the others are handed
    out, so that an error every variant would share is raised at once; its
    result is the table's first row.
    """
    _check_options(n_jobs, client, batch_size)
    data, directory = read_source(scenario)
    base = _anchored_scenario(data, directory)
    inputs, rows = _read_variations(variations)
    if not rows:
        return _table(inputs, rows, [])
    shipped = [_anchored_row(row, directory) for row in rows]
    earlier = EarlierObjects()  # the sweep's objects, in this process and the forked workers
    with _progress_bar(len(rows), progress) as advance:
        outcomes = [_solve_variant(base, shipped[0], method, fail_fast=True, earlier=earlier)]
        advance(outcomes)
        with _backend(n_jobs, client, earlier) as backend:
            size = batch_size or default_batch_size(len(rows) - 1, backend.workers)
            for batch_outcomes in backend.map(base, _batches(shipped[1:], size), method):
                outcomes.extend(batch_outcomes)
                advance(batch_outcomes)
                _table_module()
    return _table(inputs, rows, outcomes)


def variants(variations: Variations) -> list[Row]:
    """List the variants of a sweep, one dict of dotted keys to values each, in the order of the rows.

    Parameters
    ----------
    variations : mapping, DataFrame or sequence of mappings
        As for :func:`sweep`.

    Returns
    -------
    list of dict
        Plain Python values (no NumPy scalars); missing values of a table left out.

    Raises
    ------
    InputError
        For a key that is not ``SECTION.KEY``, or grid values that are not a sequence.

    Examples
    --------
    >>> variants({"rider.mass_kg": [70, 80], "wind.from_deg": range(0, 360, 180)})  # doctest: +NORMALIZE_WHITESPACE
    [{'rider.mass_kg': 70, 'wind.from_deg': 0}, {'rider.mass_kg': 70, 'wind.from_deg': 180},
     {'rider.mass_kg': 80, 'wind.from_deg': 0}, {'rider.mass_kg': 80, 'wind.from_deg': 180}]
    """
    return _read_variations(variations)[1]


def default_batch_size(variant_count: int, workers: int) -> int:
    """Choose the variants per task: :data:`BATCHES_PER_WORKER` batches a worker, at most :data:`MAX_BATCH_SIZE`.

    Parameters
    ----------
    variant_count : int
        Variants to solve.
    workers : int
        Workers solving them (processes, or threads of a Dask cluster).

    Returns
    -------
    int
        Variants per task, at least 1.

    Examples
    --------
    >>> default_batch_size(24, 2), default_batch_size(1000, 2), default_batch_size(3, 8)
    (3, 16, 1)
    """
    return max(1, min(MAX_BATCH_SIZE, math.ceil(variant_count / (BATCHES_PER_WORKER * max(workers, 1)))))


def _solve_batch(
    scenario_dict: Mapping[str, Any], rows: Sequence[Row], method: str, earlier: EarlierObjects | None = None
) -> list[Row]:
    """Solve the variants ``rows`` of a scenario: the task every back end maps over.

    Parameters
    ----------
    scenario_dict : mapping
        The scenario's sections, course files by absolute path.
    rows : sequence of dict
        The variants, dotted key to value.
    method : str
        The engine.
    earlier : EarlierObjects, optional
        The objects of the sweep's earlier variants; by default a forked worker's
        (:func:`_start_worker`), or elsewhere the batch's own.

    Returns
    -------
    list of dict
        Per variant, the values of :data:`OUTPUT_COLUMNS`.
    """
    if earlier is None:
        earlier = EarlierObjects() if _WORKER_OBJECTS is None else _WORKER_OBJECTS
    return [_solve_variant(scenario_dict, row, method, earlier=earlier) for row in rows]


_WORKER_OBJECTS: EarlierObjects | None = None
"""In a forked worker, the objects of the sweep's first variant and of its own earlier batches
(:func:`_start_worker`); elsewhere ``None``, and each batch builds its own (joblib's and Dask's workers outlive
the sweep)."""


def _start_worker(earlier: EarlierObjects) -> None:
    """Start a forked worker, which lives for the sweep alone: it keeps freed memory and its variants' objects.

    The memory its solves free, for the next (:func:`~optivelo.forking.keep_freed_memory`); the objects of its
    variants, for its next batches: ``earlier``, the sweep's :class:`~optivelo.scenario.loader.EarlierObjects`
    as the fork copied it, with the first variant's course (and so the engine's inputs and boundary arcs for it).

    Measured 2026-12-18 on 1,000 Fig. 3 variants (t_B from 55 to 65 min) on 2 workers: the memory, 405-509 minor
    page faults a variant down to 9, 5.1-6.5 ms of CPU a variant down to 3.8-4.2; the objects, the first variant
    of each batch of 16 (a new course, its inputs and boundary arcs made again) 5.2 ms against 3.8 ms.
    """
    global _WORKER_OBJECTS
    keep_freed_memory()
    _WORKER_OBJECTS = earlier


def _solve_variant(
    scenario: Mapping[str, Any], row: Row, method: str, fail_fast: bool = False, earlier: EarlierObjects | None = None
) -> Row:
    """Solve one variant into its outputs; its :class:`~optivelo.errors.OptiveloError` becomes the status.

    With ``fail_fast``, an error that does not come from the value of a varied
    key is raised instead. ``earlier``: the objects of the batch's earlier variants, taken
    again by :func:`~optivelo.scenario.loader.load_scenario` where the sections are the same.
    """
    from optivelo.engines.dispatch import solve  # the engines only where used

    start = time.perf_counter()
    try:
        problem = load_scenario(_apply(scenario, row), earlier)
        plan = solve(problem, method)
    except OptiveloError as error:
        if fail_fast and not _from_varied_value(error, row):
            raise
        return _failure(error, time.perf_counter() - start)
    return _success(plan, time.perf_counter() - start)


def _success(plan: Plan, seconds: float) -> Row:
    """Give the outputs of a solved variant."""
    return {
        "time_s": plan.time_s,
        "energy_j": plan.energy_j,
        "lagrange_multiplier": plan.lagrange_multiplier,
        "average_power_w": plan.average_power_w,
        "average_speed_mps": plan.average_speed_mps,
        "engine": plan.solver["method"],
        "seconds": seconds,
        "status": "ok",
        "error": "",
    }


def _failure(error: OptiveloError, seconds: float) -> Row:
    """Give the outputs of a variant that failed."""
    nan = float("nan")
    return {
        "time_s": nan,
        "energy_j": nan,
        "lagrange_multiplier": nan,
        "average_power_w": nan,
        "average_speed_mps": nan,
        "engine": "",
        "seconds": seconds,
        "status": type(error).__name__,
        "error": str(error),
    }


def _from_varied_value(error: OptiveloError, row: Row) -> bool:
    """Tell whether an error may be the variant's own: not bad input, or a bad value of a varied key of the contract."""
    if not isinstance(error, InputError):
        return True
    section, _, key = error.field.partition(".")
    return error.field in row and key in SCHEMA.get(section, {})


def _apply(scenario: Mapping[str, Any], row: Row) -> dict[str, Any]:
    """Give the scenario with the variant's keys set; the scenario itself is left unchanged."""
    data = dict(scenario)
    for dotted, value in row.items():
        section, key = dotted.split(".")
        table = data.get(section, {})
        if isinstance(table, Mapping):  # otherwise load_scenario names the bad section
            data[section] = {**table, key: value}
    return data


def _anchored_scenario(data: Mapping[str, Any], directory: Path) -> dict[str, Any]:
    """Give the scenario's sections with its course file taken from ``directory`` by absolute path."""
    base = dict(data)
    course = base.get("course")
    if isinstance(course, Mapping) and "file" in course:
        base["course"] = {**course, "file": _absolute(course["file"], directory)}
    return base


def _anchored_row(row: Row, directory: Path) -> Row:
    """Give the variant with a varied course file taken from ``directory`` by absolute path."""
    return {**row, "course.file": _absolute(row["course.file"], directory)} if "course.file" in row else row


def _absolute(file: Any, directory: Path) -> Any:
    """Make a course file's path absolute (a bundled file's where it is installed), so that a worker anywhere finds it.

    Other values are left to load_scenario.
    """
    return str(course_path(directory.resolve(), Path(file))) if isinstance(file, str | os.PathLike) else file


def _read_variations(variations: Variations) -> tuple[list[str], list[Row]]:
    """Give the input columns (the grid's keys, the table's columns, or the keys of the rows) and the variants."""
    pandas = sys.modules.get("pandas")  # not imported, there is no DataFrame: it is imported later (_table_module)
    if pandas is not None and isinstance(variations, pandas.DataFrame):
        keys: list[Any] = list(variations.columns)
        records: Sequence[Mapping[Any, Any]] = _table_records(variations)
    elif isinstance(variations, Mapping):
        keys, records = list(variations), _grid(variations)
    elif isinstance(variations, Sequence) and not isinstance(variations, str):
        keys, records = list(dict.fromkeys(key for record in variations for key in record)), variations
    else:
        raise InputError("variations", f"must be a mapping of dotted keys to values, or a table; got {variations!r}")
    inputs = [_checked_key(key) for key in keys]
    rows = [{key: _plain(value) for key, value in record.items() if not _missing(value)} for record in records]
    return inputs, rows


def _grid(grid: Mapping[str, Iterable[Any]]) -> list[Row]:
    """List the points of a Cartesian grid, the last key varying fastest."""
    for key, values in grid.items():
        if isinstance(values, str | bytes) or not isinstance(values, Iterable):
            raise InputError(str(key), f"the values of a grid must be a sequence, e.g. [70, 75, 80]; got {values!r}")
    keys = list(grid)
    return [dict(zip(keys, point, strict=True)) for point in itertools.product(*grid.values())]


def _table_records(frame: pd.DataFrame) -> list[dict[Any, Any]]:
    """List the rows of a table of variants, each without its empty cells."""
    present = frame.notna().to_numpy()
    return [
        {column: value for column, value, given in zip(frame.columns, row, keep, strict=True) if given}
        for row, keep in zip(frame.itertuples(index=False, name=None), present, strict=True)
    ]


def _checked_key(key: object) -> str:
    """Check that a key is a dotted key ``SECTION.KEY``."""
    if not isinstance(key, str) or key.count(".") != 1 or not all(key.split(".")):
        raise InputError(str(key), "a varied key must be SECTION.KEY of the scenario, e.g. rider.mass_kg")
    return key


def _plain(value: Any) -> Any:
    """Turn a NumPy scalar into the Python scalar a TOML file would give."""
    return value.item() if isinstance(value, np.generic) else value


def _missing(value: Any) -> bool:
    """Tell whether a variant's value is missing (None or NaN)."""
    return value is None or (isinstance(value, float) and math.isnan(value))


def _batches(rows: Sequence[Row], size: int) -> list[list[Row]]:
    """Cut the variants into consecutive batches of ``size``."""
    return [list(rows[start : start + size]) for start in range(0, len(rows), size)]


def _table_module() -> ModuleType:
    """Import pandas for the table: once the first batch is back, while the workers solve the next.

    Not before the workers start (nor in them: they do not need it), where it would be half a second of
    processor time the sweep waits for.
    """
    return importlib.import_module("pandas")


def _table(inputs: Sequence[str], rows: Sequence[Row], outcomes: Sequence[Row]) -> pd.DataFrame:
    """Join the variants and their outputs into the sweep's table."""
    pd = _table_module()
    records = [
        {**{key: row.get(key) for key in inputs}, **outcome} for row, outcome in zip(rows, outcomes, strict=True)
    ]
    return pd.DataFrame.from_records(records, columns=[*inputs, *OUTPUT_COLUMNS])


def _check_options(n_jobs: int | None, client: object, batch_size: int | None) -> None:
    """Check the options of :func:`sweep`."""
    if n_jobs is not None and client is not None:
        raise InputError("n_jobs", f"{n_jobs!r} given together with a Dask client; give one")
    if n_jobs is not None and (isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs == 0):
        raise InputError("n_jobs", f"must be a number of processes (-1: all cores, -2: all but one), got {n_jobs!r}")
    if batch_size is not None and (isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1):
        raise InputError("batch_size", f"must be a positive number of variants per task, got {batch_size!r}")


class _Backend(Protocol):
    """Where batches are solved."""

    @property
    def workers(self) -> int:
        """Batches solved at once."""
        ...

    def map(self, scenario: Mapping[str, Any], batches: Sequence[list[Row]], method: str) -> Iterator[list[Row]]:
        """Solve the batches by :func:`_solve_batch`, yielding their outputs in the order of the batches."""
        ...


class _Sequential:
    """Solve in this process, one batch after the other, taking the objects of the sweep's earlier variants again."""

    workers = 1

    def __init__(self, earlier: EarlierObjects) -> None:
        self.earlier = earlier

    def map(self, scenario: Mapping[str, Any], batches: Sequence[list[Row]], method: str) -> Iterator[list[Row]]:
        """Solve the batches by :func:`_solve_batch`, in order."""
        return (_solve_batch(scenario, batch, method, self.earlier) for batch in batches)


class _Joblib:
    """Solve in joblib's worker processes."""

    def __init__(self, n_jobs: int, workers: int) -> None:
        self.n_jobs = n_jobs
        self.workers = workers

    def map(self, scenario: Mapping[str, Any], batches: Sequence[list[Row]], method: str) -> Iterator[list[Row]]:
        """Solve the batches by :func:`_solve_batch`, one task each, yielding in order as they finish."""
        import joblib

        parallel = joblib.Parallel(n_jobs=self.n_jobs, batch_size=1, return_as="generator")
        tasks = (joblib.delayed(_solve_batch)(scenario, batch, method) for batch in batches)
        results: Iterator[list[Row]] = parallel(tasks)
        return results


class _Dask:
    """Solve on a Dask cluster."""

    def __init__(self, client: Client) -> None:
        self.client = client
        self.workers = sum(client.nthreads().values())

    def map(self, scenario: Mapping[str, Any], batches: Sequence[list[Row]], method: str) -> Iterator[list[Row]]:
        """Submit a task of :func:`_solve_batch` per batch; yield the outputs in order; cancel what is left on error."""
        futures = [self.client.submit(_solve_batch, scenario, batch, method, pure=False) for batch in batches]
        try:
            for future in futures:
                yield future.result()
        finally:
            self.client.cancel(futures)


class _Forked:
    """Solve in processes forked from this one, which has solved the first variant: its engines come loaded.

    A process that joblib starts imports the engines and loads their compiled
    kernels before its first solve (about 1.3 s of CPU, a hundred Fig. 3 solves);
    a fork of this process has them already, and the first variant's
    :mod:`~optivelo.engines.exact.shared` tables with them. A worker that dies
    (killed, out of memory) fails the sweep with
    :class:`~concurrent.futures.process.BrokenProcessPool`, as joblib's would.
    Each worker keeps the memory its solves free and the objects of its
    variants for its next batches (:func:`_start_worker`): it lives for the sweep alone.
    """

    def __init__(self, workers: int, earlier: EarlierObjects) -> None:
        self.workers = workers
        self.earlier = earlier

    def map(self, scenario: Mapping[str, Any], batches: Sequence[list[Row]], method: str) -> Iterator[list[Row]]:
        """Solve the batches by :func:`_solve_batch`, one task each, yielding in order; the workers end with the map.

        The workers are forked at the first task, before the pool's own threads start.
        """
        import functools
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        if not batches:
            return
        context = multiprocessing.get_context("fork")
        start = functools.partial(_start_worker, self.earlier)
        pool = ProcessPoolExecutor(min(self.workers, len(batches)), mp_context=context, initializer=start)
        try:
            yield from pool.map(functools.partial(_solve_batch, scenario, method=method), batches)
        finally:  # on an error or ^C, the batches not started are dropped
            pool.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def _backend(n_jobs: int | None, client: Client | str | None, earlier: EarlierObjects) -> Iterator[_Backend]:
    """Choose the back end; connect to a scheduler given by its address for the time of the sweep.

    ``earlier``: the sweep's objects, for the back ends that solve in this process or in its forks.
    """
    if client is None:
        import joblib

        n_jobs = -1 if n_jobs is None else n_jobs
        workers = joblib.effective_n_jobs(n_jobs)
        if workers == 1:
            yield _Sequential(earlier)
        else:
            yield _Forked(workers, earlier) if can_fork() else _Joblib(n_jobs, workers)
        return
    if not isinstance(client, str):
        yield _Dask(client)
        return
    try:
        from dask.distributed import Client
    except ImportError as error:
        raise ImportError(f"a sweep on {client} needs dask.distributed: pip install 'dask[distributed]'") from error
    with Client(client) as connected:
        yield _Dask(connected)


@contextlib.contextmanager
def _progress_bar(total: int, enabled: bool) -> Iterator[Callable[[Sequence[Row]], None]]:
    """Give a function to report solved variants to a rich progress bar on stderr (a no-op when not enabled).

    The bar is drawn as each batch comes back, not by a thread of its own: the workers are forked with it shown.
    """
    if not enabled:
        yield lambda outcomes: None
        return
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[failures]} failed"),
        _RateColumn(),
        TimeElapsedColumn(),
    )
    with Progress(*columns, console=Console(stderr=True), auto_refresh=False) as bar:  # no thread: see can_fork
        task = bar.add_task("solving", total=total, failures=0)
        failures = 0

        def advance(outcomes: Sequence[Row]) -> None:
            nonlocal failures
            failures += sum(outcome["status"] != "ok" for outcome in outcomes)
            bar.update(task, advance=len(outcomes), failures=failures, refresh=True)

        yield advance


class _RateColumn(ProgressColumn):
    """Solved variants per second since the start."""

    def render(self, task: Task) -> Text:
        """Draw the rate [variants/s]."""
        elapsed = task.elapsed or 0.0
        rate = task.completed / elapsed if elapsed > 0.0 else 0.0
        return Text(f"{rate:.1f}/s", style="progress.data.speed")
