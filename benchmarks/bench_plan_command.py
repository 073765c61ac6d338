"""``optivelo plan`` end to end against the course's length: 10, 40 and 160 km of one real recording.

    python benchmarks/bench_plan_command.py              # 3 runs of each length, medians
    python benchmarks/bench_plan_command.py --runs 7

The course is the 41 km Edge 810 ride of ``tests/data/corpus/`` (python-fitparse,
attribution beside it): its first 10 km (the file cut short after the record at
10 km: read up to the break, with a note, as any truncated recording is), the whole
ride, and the ride four times over (``--laps 4``, 166 km). Rider: 80 kg, ``N = 900 W``,
``CdA = 0.3 m^2``, ``crr = 0.004`` (brakes at 3 m/s^2, the default of ``optivelo plan``);
Problem 1 at an average of 28 km/h, standing start, free finish, the default 10 m grid
and method (``auto``), the plan written as JSON.

Each run is a fresh process (``python -m optivelo plan ...``): process start, imports,
reading, cleaning, solve, verification, baselines, pace card, JSON. Printed per length:
the median wall time and processor time (user + system of the child, from
``getrusage``, with the child's own child that reads the course while the engines
load: on a busy machine the wall time grows with the load, the processor
time hardly), both per km, and the plan's own account of its solves. Cost linear in
the length shows as a flat time per km.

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

ROOT = Path(__file__).resolve().parents[1]
RIDE = ROOT / "tests" / "data" / "corpus" / "Edge810-Vector-2013-08-16-15-35-10.fit"
RIDER = """
[rider]
mass_kg = 80
max_power_w = 900

[resistance]
cda_m2 = 0.3
crr = 0.004
"""
AVERAGE_KMH = 28.0


def hms(seconds: float) -> str:
    """``H:MM:SS`` of a duration [s]."""
    whole = round(seconds)
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


def prefix(folder: Path, length_m: float) -> Path:
    """The ride's file cut short after its first ``length_m`` metres (bisection on the bytes kept)."""
    from optivelo.io.courses import read_track

    data = RIDE.read_bytes()
    low, high = 1_000, len(data)
    path = folder / f"edge810-first-{length_m / 1000:g}km.fit"
    while high - low > 64:
        middle = (low + high) // 2
        path.write_bytes(data[:middle])
        if float(read_track(path).distance_m[-1]) < length_m:
            low = middle
        else:
            high = middle
    path.write_bytes(data[:high])
    return path


def run_plan(arguments: list[str], out: Path) -> tuple[float, float, dict[str, object] | str]:
    """One ``optivelo plan`` in a fresh process: (wall [s], processor [s], the plan's JSON or the error)."""
    # with Python's bytecode cache, as an install has it: under PYTHONDONTWRITEBYTECODE a checkout
    # without __pycache__ compiled optivelo's modules again in every run (0.16 s of processor time)
    env = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(ROOT / "src")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "optivelo", "plan", *arguments, "--json", str(out)],
                         capture_output=True, text=True, env=env, check=False)  # fmt: skip
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    outcome: dict[str, object] | str = (
        json.loads(out.read_text()) if run.returncode == 0 else (run.stderr.strip().splitlines() or ["?"])[-1]
    )
    return wall, cpu, outcome


def main() -> None:
    """Print the table: each length, its median wall and processor times, per km, and the solves."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="runs of each length (after one warm-up run)")
    runs = parser.parse_args().runs
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        rider = folder / "rider.toml"
        rider.write_text(RIDER, encoding="utf-8")
        cases = [("10 km (first 10 km)", [str(prefix(folder, 10_000.0))]), ("41 km (the ride)", [str(RIDE)]),
                 ("166 km (4 laps)", [str(RIDE), "--laps", "4"])]  # fmt: skip
        print(f"optivelo plan, Problem 1 at {AVERAGE_KMH:g} km/h, 10 m grid, auto; median of {runs} runs")
        print("| course | length | wall | wall / km | processor | processor / km | solves (intervals, iterations) |")
        print("|---|---:|---:|---:|---:|---:|---|")
        for label, course in cases:
            from optivelo.io.courses import import_course

            length_m = import_course(course[0], laps=int(course[-1]) if "--laps" in course else 1).course.length_m
            arguments = [*course, "--rider", str(rider), "--time", hms(length_m / (AVERAGE_KMH / 3.6))]
            run_plan(arguments, folder / "warm-up.json")  # the bytecode and numba caches
            results = [run_plan(arguments, folder / "plan.json") for _ in range(runs)]
            wall = statistics.median(r[0] for r in results)
            cpu = statistics.median(r[1] for r in results)
            outcome = results[-1][2]
            if isinstance(outcome, dict):
                solver = outcome["solver"]
                assert isinstance(solver, dict)
                solves = ", ".join(f"{s['intervals']} / {s['iterations']} it." for s in solver.get("solves", []))
            else:
                solves = f"failed: {outcome}"
            km = length_m / 1000.0
            print(f"| {label} | {km:.1f} km | {wall:.2f} s | {1000 * wall / km:.0f} ms | {cpu:.2f} s "
                  f"| {1000 * cpu / km:.0f} ms | {solves} |", flush=True)


if __name__ == "__main__":
    main()
