"""Start-up time of the command line: ``optivelo --version`` and ``--help`` as fresh processes.

    python benchmarks/bench_startup.py            # 11 runs of each, medians
    python benchmarks/bench_startup.py --runs 31
    python benchmarks/bench_startup.py --courses  # reading the bundled and corpus courses, in process

Each command runs as a subprocess (``python -m optivelo ...``, and the ``optivelo``
script beside the interpreter where it is installed), and its wall time is taken
from start to exit, with the processor time it used (user + system, from
``getrusage``): on a busy machine the wall time grows with the load, the processor
time hardly; on an idle one the two agree. For scale, the same for the bare interpreter (``python -c pass``)
and for ``import numpy``, which the command line must not pay before it runs a
command. The target is 0.3 s for ``--version`` and ``--help``.

The commands run with Python's bytecode cache, as an installed package has it (pip
compiles it at install): ``PYTHONDONTWRITEBYTECODE`` is left out of their
environment, so that the warm-up run writes the cache of a source checkout.

With ``--courses``, what ``optivelo plan`` does before its solve, in process: for
each bundled and corpus course file, the median time of ``read_track`` (decoding
the file: a FIT file by the fast record reader where it is ordinary, by fitdecode
otherwise) and of ``import_course`` with the default cleaning (reading, elevation
cleaning, resampling, headings), after one warm-up call.

Not a test: timings depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

TARGET_S = 0.3
"""The start-up the command line aims at [s]."""


def run_times(command: list[str], runs: int) -> tuple[list[float], list[float]]:
    """Wall and processor times of ``runs`` fresh runs of ``command`` [s], after one warm-up run."""
    environment = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    subprocess.run(command, check=True, capture_output=True, env=environment)
    walls, cpus = [], []
    for _ in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True, env=environment)
        walls.append(time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return walls, cpus


def commands() -> dict[str, list[str]]:
    """What to time, by label."""
    python = sys.executable
    timed = {
        "python -c pass (the interpreter alone)": [python, "-c", "pass"],
        "python -c 'import numpy' (for scale)": [python, "-c", "import numpy"],
        "python -m optivelo --version": [python, "-m", "optivelo", "--version"],
        "python -m optivelo --help": [python, "-m", "optivelo", "--help"],
        "python -m optivelo plan --help": [python, "-m", "optivelo", "plan", "--help"],
    }
    script = Path(python).with_name("optivelo")
    if script.is_file():  # the installed entry point (with PYTHONPATH, of the sources it names)
        timed["optivelo --version"] = [str(script), "--version"]
        timed["optivelo --help"] = [str(script), "--help"]
    return timed


def course_files() -> list[Path]:
    """The bundled courses and the corpus's, which ``plan`` reads."""
    root = Path(__file__).resolve().parent.parent
    bundled = sorted((root / "src" / "optivelo" / "data").glob("*.fit"))
    return [*bundled, *sorted((root / "tests" / "data" / "corpus").glob("*.fit"))]


def time_courses(runs: int) -> None:
    """Print the median in-process times of reading and importing each course file."""
    from optivelo.io.courses import DEFAULT_CLEANING, import_course, read_track

    print(f"{'course file':<44} {'size [KB]':>9} {'records':>8} {'read_track [ms]':>15} {'import_course [ms]':>18}")
    for path in course_files():
        reads, imports = [], []
        records = read_track(path).distance_m.size
        import_course(path, cleaning=DEFAULT_CLEANING)
        for _ in range(runs):
            start = time.perf_counter()
            read_track(path)
            reads.append(time.perf_counter() - start)
            start = time.perf_counter()
            import_course(path, cleaning=DEFAULT_CLEANING)
            imports.append(time.perf_counter() - start)
        print(f"{path.name:<44} {path.stat().st_size / 1024:>9.0f} {records:>8} "
              f"{1000 * statistics.median(reads):>15.1f} {1000 * statistics.median(imports):>18.1f}")  # fmt: skip


def main() -> None:
    """Time each command and print the medians and the fastest runs."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=11, help="runs of each command (default 11)")
    parser.add_argument("--courses", action="store_true", help="time reading the course files instead, in process")
    args = parser.parse_args()
    if args.courses:
        print(f"load average {os.getloadavg()[0]:.1f}; {args.runs} runs each")
        time_courses(args.runs)
        return
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.1f}; {args.runs} runs each")  # fmt: skip
    print(f"{'command':<44} {'wall, median [s]':>16} {'fastest [s]':>11} {'processor, median [s]':>21}")
    for label, command in commands().items():
        walls, cpus = run_times(command, args.runs)
        median = statistics.median(walls)
        mark = "" if "optivelo" not in label else ("  ok" if median <= TARGET_S else f"  over {TARGET_S} s")
        print(f"{label:<44} {median:>16.3f} {min(walls):>11.3f} {statistics.median(cpus):>21.3f}{mark}")


if __name__ == "__main__":
    main()
