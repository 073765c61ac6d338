"""The fastest ride of a critical-power rider: ``optivelo plan --fastest`` end to end, against another checkout.

    python benchmarks/bench_fastest.py                         # this checkout, 3 runs a course
    python benchmarks/bench_fastest.py --baseline /other/src   # and the same commands on other sources, side by side
    python benchmarks/bench_fastest.py --courses flat-10km,climb-6km --repeats 1

The rider of issue 13: 83 kg, ``CdA = 0.19 m^2``, ``crr = 0.004``, ``CP = 410 W``,
``W' = 22 kJ``, 1300 W, brakes at 3 m/s^2 (the default of ``optivelo plan``), from
standing, the finish free, on the default 10 m grid. Courses: a flat 10 km, a steady
6 km climb at 8 %, rolling hills of 10 and 40 km (grades to 4 %, CSV), and the 41 km
recording ``tests/data/corpus/Edge810-Vector-2013-08-16-15-35-10.fit`` (corners: speed
limits from the rider's lateral acceleration); and part 1 of the bundled korita course
(8.7 km, grades to 25 %, corners) for another rider, 78 kg, ``CdA = 0.3 m^2``, ``crr = 0.004``,
``CP = 300 W``, ``W' = 20 kJ``, 1000 W (``korita-part1``, not run by default: about a minute).

Each row: the wall and CPU time of ``optivelo plan --fastest`` in a fresh process (median
of ``--repeats``; CPU is the child's user + system time, the better figure on a shared
machine), the engine's own seconds and IPOPT iterations (each solve: the first, the
refined mesh, any repair), the plan's time and its balance of W' (lowest, at B); with
``--baseline`` the same for the sources given (e.g. the ``src`` folder of a checkout of the code before a change),
run in turn with ours, and the ratio of the CPU medians.

Not a test: timings depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RECORDING = ROOT / "tests" / "data" / "corpus" / "Edge810-Vector-2013-08-16-15-35-10.fit"
CP_RIDER = """
[rider]
mass_kg = 83
max_power_w = 1300
critical_power_w = 410
w_prime_j = 22000
brake_deceleration_mps2 = 3

[resistance]
cda_m2 = 0.19
crr = 0.004
"""
KORITA_RIDER = """
[rider]
mass_kg = 78
max_power_w = 1000
critical_power_w = 300
w_prime_j = 20000

[resistance]
cda_m2 = 0.3
crr = 0.004
"""
KORITA = ROOT / "src" / "optivelo" / "data" / "korita-zbevnica.gpx"
SLOW = ("korita-part1",)
"""Courses run only when named in ``--courses``."""


def csv_course(folder: Path, name: str, length_km: float, elevation: Any) -> Path:
    """A CSV course of ``length_km`` with rows every 10 m and ``elevation(x)`` [m]."""
    x = np.arange(0.0, length_km * 1000.0 + 1.0, 10.0)
    path = folder / f"{name}.csv"
    path.write_text(
        "distance_m,elevation_m\n" + "".join(f"{a:.1f},{b:.3f}\n" for a, b in zip(x, elevation(x), strict=True))
    )
    return path


def rolling(x: np.ndarray) -> np.ndarray:
    """Rolling hills, grades up to 4 % (as ``bench_real_courses.py``'s)."""
    return 40.0 * np.sin(2 * np.pi * x / 6283.0) + 15.0 * np.sin(2 * np.pi * x / 1571.0 + 1.0)


Course = tuple[Path, Path, list[str]]
"""A course of the table: the course file, the rider file and the command's other arguments."""


def courses(folder: Path) -> dict[str, Course]:
    """The courses of the table by name: the course file, the rider file and the command's other arguments."""
    rider = folder / "cp.toml"
    rider.write_text(CP_RIDER, encoding="utf-8")
    korita_rider = folder / "korita.toml"
    korita_rider.write_text(KORITA_RIDER, encoding="utf-8")
    return {
        "flat-10km": (csv_course(folder, "flat-10km", 10.0, lambda x: np.full(x.shape, 100.0)), rider, []),
        "climb-6km": (csv_course(folder, "climb-6km", 6.0, lambda x: 100.0 + 0.08 * x), rider, []),
        "rolling-10km": (csv_course(folder, "rolling-10km", 10.0, rolling), rider, []),
        "rolling-40km": (csv_course(folder, "rolling-40km", 40.0, rolling), rider, []),
        "edge810-41km": (RECORDING, rider, []),
        "korita-part1": (KORITA, korita_rider, ["--part", "1"]),
    }


def plan_run(course: Course, source: Path, out: Path) -> tuple[float, float, dict[str, Any] | str]:
    """One ``optivelo plan --fastest`` in a fresh process on ``source``: wall [s], CPU [s], the plan (or the error)."""
    path, rider, extra = course
    env = {**os.environ, "PYTHONPATH": str(source)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "optivelo", "plan", str(path), "--rider", str(rider), "--fastest",
                          "--resolution", "10", *extra, "--json", str(out)],
                         capture_output=True, text=True, env=env, check=False)  # fmt: skip
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    if run.returncode != 0:
        return wall, cpu, (run.stderr.strip().splitlines() or ["failed"])[-1][:70]
    return wall, cpu, json.loads(out.read_text())


def iterations(plan: dict[str, Any]) -> str:
    """The IPOPT iterations of a plan, solve by solve."""
    return "+".join(str(solve["iterations"]) for solve in plan["solver"].get("solves", []))


def measure(course: Course, source: Path, repeats: int, folder: Path) -> dict[str, Any]:
    """Median wall and CPU of ``repeats`` runs, and the last plan's figures."""
    runs = [plan_run(course, source, folder / "plan.json") for _ in range(repeats)]
    outcome = runs[-1][2]
    row: dict[str, Any] = {"wall": statistics.median(r[0] for r in runs), "cpu": statistics.median(r[1] for r in runs)}
    if isinstance(outcome, str):
        return {**row, "error": outcome}
    balance = outcome["profile"]["w_prime_balance_j"]
    return {
        **row,
        "engine": outcome["solver"]["seconds"],
        "iterations": iterations(outcome),
        "time_s": outcome["time_s"],
        "balance_min_j": min(balance),
        "balance_end_j": balance[-1],
    }


def cells(row: dict[str, Any]) -> str:
    """A row's cells: wall, CPU, then the engine's figures or the error."""
    head = f"{row['wall']:.1f} s | {row['cpu']:.1f} s"
    if "error" in row:
        return f"{head} | failed: {row['error']} | | |"
    return (
        f"{head} | {row['engine']:.1f} s ({row['iterations']}) | {row['time_s']:.4f} s | "
        f"{row['balance_min_j']:.1f} / {row['balance_end_j']:.1f} J"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs of each command (median)")
    parser.add_argument("--baseline", type=Path, help="another checkout's src/ to run the same commands on")
    parser.add_argument("--courses", help="comma-separated names (default: all)")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start\n")
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        table = courses(folder)
        chosen = args.courses.split(",") if args.courses else [name for name in table if name not in SLOW]
        header = "| course | wall | CPU | engine (IPOPT iterations) | time | W' lowest / at B |"
        rule = "|---|---:|---:|---:|---:|---:|"
        if args.baseline is not None:
            header += (
                " baseline wall | baseline CPU | baseline engine (its.) | baseline time | baseline W' | ratio CPU |"
            )
            rule += "---:|---:|---:|---:|---:|---:|"
        print(header)
        print(rule)
        for key in chosen:
            ours = measure(table[key], ROOT / "src", args.repeats, folder)
            line = f"| {key} | {cells(ours)} |"
            if args.baseline is not None:
                theirs = measure(table[key], args.baseline, args.repeats, folder)
                line += f" {cells(theirs)} | {ours['cpu'] / theirs['cpu']:.2f} |"
            print(line, flush=True)
    print(f"\nload average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
