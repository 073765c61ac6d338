"""Solves per second of a sweep: sequential, joblib on all cores, and a Dask LocalCluster.

    python benchmarks/bench_sweep.py                 # the Fig. 3 problem, a grid of masses and times
    python benchmarks/bench_sweep.py --grid wind     # ... in a 1 m/s wind, a grid of its directions
    python benchmarks/bench_sweep.py --batch-sizes   # the cost of a task, by batch size

The first table sweeps variants of the paper's Fig. 3 problem (40 km at 10 m, 4001
points, exact engine) and gives each back end's rate as a ratio to the sequential
rate measured in the same run. The worker processes are forked by each sweep from
this process, warm (see ``optivelo.studies.sweep``), and so are timed with the sweep;
they are measured before the Dask cluster starts, whose threads would leave the
sweep to joblib's processes instead. The cluster's start-up is timed apart, with a
warm-up sweep, so that its rate is that of a running cluster.

The second table sweeps variants that fail at once (a negative mass: no solve),
so that what it measures is the cost of dispatching the variants: per task and
per variant, for batch sizes 1 to 64. It is the measurement behind
``optivelo.studies.sweep.MAX_BATCH_SIZE``.

Not a test: timings depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import partial
from typing import Any

import numpy as np
import pandas as pd
from dask.distributed import Client, LocalCluster

from optivelo.studies.sweep import TIMING_COLUMNS, sweep

FIG3_SCENARIO: dict[str, dict[str, Any]] = {
    "course": {"builtin": "maronski1994-fig2"},
    "rider": {"mass_kg": 750.0 / 9.81, "max_power_w": 906.0},
    "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5.0},
    "boundary": {"start_speed_mps": 5.0 / 3.6, "end_speed_mps": 55.0 / 3.6},
    "objective": {"kind": "min-energy", "time_s": 3600.0},
}
"""The paper's Fig. 3 problem: 40 km with a 100 m deep valley in one hour."""

BATCH_SIZES = (1, 2, 4, 8, 16, 32, 64)


WIND = {"speed_mps": 1.0, "from_deg": 0.0}
"""The wind of ``--grid wind``: 1 m/s, its direction varied."""


def fig3_grid(variants: int, kind: str) -> dict[str, list[float]]:
    """``mass-time``: masses 70-85 kg times finishing times 55-65 min, ``variants`` rounded to a multiple of 4;
    ``wind``: ``variants`` directions of the wind [deg], 1 degree apart."""
    if kind == "wind":
        return {"wind.from_deg": [float(degrees) for degrees in range(variants)]}
    return {
        "rider.mass_kg": np.linspace(70.0, 85.0, max(1, variants // 4)).round(2).tolist(),
        "objective.time_s": [3300.0, 3500.0, 3700.0, 3900.0],
    }


@contextmanager
def local_cluster(workers: int) -> Iterator[tuple[Client, float]]:
    """A LocalCluster of single-threaded worker processes, and the seconds it took to start."""
    start = time.perf_counter()
    with (
        LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        client.wait_for_workers(workers)
        yield client, time.perf_counter() - start


def timed(run: Callable[[], pd.DataFrame]) -> tuple[pd.DataFrame, float]:
    start = time.perf_counter()
    frame = run()
    return frame, time.perf_counter() - start


def same_table(a: pd.DataFrame, b: pd.DataFrame) -> bool:
    """The same but for the timing, and for round-off in the last digits (see tests/studies/test_sweep.py)."""
    timing = list(TIMING_COLUMNS)
    try:
        pd.testing.assert_frame_equal(a.drop(columns=timing), b.drop(columns=timing), check_exact=False, rtol=1e-9)
    except AssertionError:
        return False
    return True


def back_ends(variants: int, workers: int, repeat: int, kind: str) -> None:
    scenario = {**FIG3_SCENARIO, "wind": WIND} if kind == "wind" else FIG3_SCENARIO
    grid = fig3_grid(variants, kind)
    count = int(np.prod([len(values) for values in grid.values()]))
    warm_up = {key: values[:2] for key, values in grid.items()}
    reference = sweep(scenario, grid, n_jobs=1)
    processes = f"processes (n_jobs={workers})"
    options: dict[str, dict[str, Any]] = {"sequential (n_jobs=1)": {"n_jobs": 1}, processes: {"n_jobs": workers}}
    starts: dict[str, float | None] = dict.fromkeys(options)
    best = dict.fromkeys(options, float("inf"))
    solve_ms = dict.fromkeys(options, float("nan"))

    def run(name: str, **given: Any) -> None:
        frame, seconds = timed(partial(sweep, scenario, grid, **given))
        assert same_table(frame, reference), f"{name}: the table differs from the sequential one"
        if seconds < best[name]:
            best[name], solve_ms[name] = seconds, 1000.0 * frame["seconds"].mean()

    for _ in range(repeat):  # interleaved, so that a busy spell of the machine hits every back end alike
        for name, given in options.items():
            run(name, **given)
    dask = f"Dask LocalCluster ({workers} x 1 thread)"
    with local_cluster(workers) as (client, cluster_s):
        _, warm_s = timed(lambda: sweep(scenario, warm_up, client=client))
        options[dask], starts[dask] = {"client": client}, cluster_s + warm_s
        best[dask], solve_ms[dask] = float("inf"), float("nan")
        for _ in range(repeat):
            run(dask, client=client)
    failed = int((reference["status"] != "ok").sum())
    print(f"\nFig. 3 problem (4001 points, exact engine), grid {kind}: {count} variants ({failed} failed); best of "
          f"{repeat} runs; tables the same but for 'seconds' (rtol 1e-9). A solve's time in its worker shows "
          f"how much the workers had the cores to themselves.\n")
    print("| back end | workers | wall [s] | solves/s | ratio to sequential | solve in worker [ms] "
          "| start-up + warm-up [s] |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    baseline = count / best["sequential (n_jobs=1)"]
    for name, given in options.items():
        rate = count / best[name]
        used = 1 if given.get("n_jobs") == 1 else workers
        start = starts[name]
        print(f"| {name} | {used} | {best[name]:.2f} | {rate:.2f} | {rate / baseline:.2f} | {solve_ms[name]:.0f} | "
              f"{'-' if start is None else f'{start:.1f}'} |")


def batch_sizes(variants: int, workers: int) -> None:
    failing = {"rider.mass_kg": [-1.0 - i for i in range(variants)]}  # rejected on reading: no solve
    print(f"\nCost of dispatch: {variants} variants that fail at once (no solve), {workers} workers\n")
    print("| back end | batch size | tasks | wall [s] | per task [ms] | per variant [ms] |")
    print("|---|---:|---:|---:|---:|---:|")

    def rows(name: str, **options: Any) -> None:
        for size in BATCH_SIZES:
            _, wall_s = timed(partial(sweep, FIG3_SCENARIO, failing, batch_size=size, **options))
            tasks = -(-(variants - 1) // size)
            print(f"| {name} | {size} | {tasks} | {wall_s:.3f} | {1000.0 * wall_s / tasks:.2f} | "
                  f"{1000.0 * wall_s / variants:.3f} |")

    rows("sequential", n_jobs=1)
    rows("forked processes", n_jobs=workers)  # before the cluster: its threads leave the sweep to joblib
    with local_cluster(workers) as (client, _):
        sweep(FIG3_SCENARIO, failing, n_jobs=workers)  # start joblib's workers (the cluster's threads run)
        sweep(FIG3_SCENARIO, failing, client=client)
        rows("joblib", n_jobs=workers)
        rows("Dask", client=client)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=24, help="variants of the sweep (default: %(default)s)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="default: all cores")
    parser.add_argument("--repeat", type=int, default=3, help="runs per back end, the best kept (default: %(default)s)")
    parser.add_argument("--grid", choices=("mass-time", "wind"), default="mass-time", help="default: %(default)s")
    parser.add_argument("--batch-sizes", action="store_true", help="measure the cost of a task instead")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
          f"load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    if args.batch_sizes:
        batch_sizes(max(args.variants, 256), args.workers)
    else:
        back_ends(args.variants, args.workers, args.repeat, args.grid)


if __name__ == "__main__":
    main()
