"""Start-up time of the command line: ``optivelo --version`` and ``--help`` as fresh processes.

    python benchmarks/bench_startup.py            # 11 runs of each, medians
    python benchmarks/bench_startup.py --runs 31

Each command runs as a subprocess (``python -m optivelo ...``, and the ``optivelo``
script beside the interpreter where it is installed), and its wall time is taken
from start to exit. For scale, the same for the bare interpreter (``python -c pass``)
and for ``import numpy``, which the command line must not pay before it runs a
command. The target is 0.3 s for ``--version`` and ``--help``.

Not a test: timings depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

TARGET_S = 0.3
"""The start-up the command line aims at [s]."""


def wall_times(command: list[str], runs: int) -> list[float]:
    """Wall times of ``runs`` fresh runs of ``command`` [s], after one warm-up run."""
    subprocess.run(command, check=True, capture_output=True)
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return times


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


def main() -> None:
    """Time each command and print the medians and the fastest runs."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=11, help="runs of each command (default 11)")
    args = parser.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.1f}; {args.runs} runs each")  # fmt: skip
    print(f"{'command':<44} {'median [s]':>10} {'fastest [s]':>11}")
    for label, command in commands().items():
        times = wall_times(command, args.runs)
        median = statistics.median(times)
        mark = "" if "optivelo" not in label else ("  ok" if median <= TARGET_S else f"  over {TARGET_S} s")
        print(f"{label:<44} {median:>10.3f} {min(times):>11.3f}{mark}")


if __name__ == "__main__":
    main()
