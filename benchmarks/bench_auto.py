"""Method "auto": how long it takes to hand a problem from the exact engine to the collocation engine.

    python benchmarks/bench_auto.py               # the pre-check on every case, and the exact engine's own answer
    python benchmarks/bench_auto.py --no-exact    # the pre-check only: a few seconds

For each case the table gives the time of the proofs every method runs first
(``engines.bounds.check_proved_infeasible``: the full-power ride, the least
energy), the time of the admissibility pre-check that decides, before any
shooting, whether the exact construction is tried
(``engines.exact.admissible.exact_refusal``; median of ``--repeats``), what it
decided, and -- unless ``--no-exact`` -- how long the exact engine itself takes
on the same problem and how it ends (a plan, or its refusal): what ``auto``
spent before it handed over when it tried the exact engine first.

Cases: the paper's Fig. 3 and Fig. 5 (4 m/s), Fig. 2 against a head wind of 2 and
4 m/s (Problem 2 for 700 kJ, a 40 km/h finish; and the 55 km/h finish that full
power cannot reach), a 2.7 km loop with 4 % grades at 27 km/h, the bundled
courses and the test corpus at 28 km/h (Problem 1, 10 m grid).
Not a test: timings depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import argparse
import dataclasses
import signal
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType

import numpy as np

import optivelo as ov
from optivelo.engines.bounds import check_proved_infeasible
from optivelo.engines.dispatch import solve
from optivelo.engines.exact.admissible import exact_refusal
from optivelo.io import bundled_course_path
from optivelo.io.courses import import_course
from optivelo.scenario import planning
from optivelo.studies.examples import maronski1994_fig3_problem, maronski1994_fig5_problem

CORPUS = Path(__file__).resolve().parents[1] / "tests" / "data" / "corpus"
RIDER_FILE = {"rider": {"mass_kg": 80.0, "max_power_w": 900.0}, "resistance": {"cda_m2": 0.3, "crr": 0.004}}


def fig2_head_wind(wind_mps: float, end_kmh: float) -> ov.Problem:
    base = maronski1994_fig3_problem()
    boundary = ov.Boundary(base.boundary.start_speed_mps, end_kmh / 3.6, base.boundary.floor_mps)
    return dataclasses.replace(
        base, wind=ov.Wind.along(-wind_mps), boundary=boundary, objective=ov.Objective.min_time(700e3)
    )


def loop() -> ov.Problem:
    x = np.linspace(0.0, 2700.0, 271)
    h = 8.5 * np.sin(2.0 * np.pi * x / 2700.0) * np.sin(4.0 * np.pi * x / 2700.0)
    rider = ov.Rider(80.0, 900.0, brake_deceleration_mps2=3.0)
    return ov.Problem(
        ov.Course.from_samples(x, h, resolution_m=10.0),
        rider,
        ov.Resistance.constant(0.18, 3.14),
        ov.Boundary(5.0 / 3.6, 27.0 / 3.6),
        ov.Objective.min_energy(2700.0 / (27.0 / 3.6)),
    )


def recorded(path: Path, part: int | None = None) -> ov.Problem:
    imported = import_course(path, part=part)
    target = round(imported.course.length_m / (28.0 / 3.6))
    return planning.build_problem(imported, RIDER_FILE, ov.Objective.min_energy(target))


def cases() -> dict[str, Callable[[], ov.Problem]]:
    korita = bundled_course_path("korita-zbevnica.gpx")
    found: dict[str, Callable[[], ov.Problem]] = {
        "Fig. 3": maronski1994_fig3_problem,
        "Fig. 5, 4 m/s": lambda: maronski1994_fig5_problem(4.0),
    }
    for wind in (2.0, 4.0):
        for end in (40.0, 55.0):
            found[f"Fig. 2, {wind:g} m/s head wind, {end:g} km/h finish"] = lambda w=wind, e=end: fig2_head_wind(w, e)
    found["2.7 km loop, 4 % grades"] = loop
    found["korita-zbevnica part 1"] = lambda: recorded(korita, 1)
    found["korita-zbevnica part 2"] = lambda: recorded(korita, 2)
    found["4078723797.fit"] = lambda: recorded(bundled_course_path("4078723797.fit"))
    for path in sorted(CORPUS.glob("*.fit")):
        found[path.name] = lambda p=path: recorded(p)
    return found


class _TimeoutError(Exception):
    pass


def _alarm(signum: int, frame: FrameType | None) -> None:
    raise _TimeoutError


def exact_outcome(problem: ov.Problem, timeout_s: int) -> tuple[float, str]:
    """The exact engine's time [s] and how it ended."""
    signal.signal(signal.SIGALRM, _alarm)
    started = time.perf_counter()
    signal.alarm(timeout_s)
    try:
        solve(problem, "exact")
        outcome = "plan"
    except ov.NotAdmissibleError:
        outcome = "NotAdmissibleError"
    except ov.InfeasibleError:
        outcome = "InfeasibleError (not a proof)"
    except _TimeoutError:
        outcome = f"still running after {timeout_s} s"
    finally:
        signal.alarm(0)
    return time.perf_counter() - started, outcome


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="pre-checks per timing (median)")
    parser.add_argument("--no-exact", action="store_true", help="do not run the exact engine")
    parser.add_argument("--timeout", type=int, default=120, help="longest exact solve [s]")
    arguments = parser.parse_args()
    solve(maronski1994_fig3_problem(), "exact")  # compile the kernels once, outside the timings
    print("| case | proofs [s] | pre-check median [ms] | decision | exact engine [s] | exact engine's answer |")
    print("|---|---|---|---|---|---|")
    for name, make in cases().items():
        problem = make()
        started = time.perf_counter()
        try:
            check_proved_infeasible(problem)
        except ov.InfeasibleError:
            print(f"| {name} | {time.perf_counter() - started:.2f} | - | proved infeasible | - | - |", flush=True)
            continue
        proofs = time.perf_counter() - started
        times = []
        for _ in range(arguments.repeats):
            started = time.perf_counter()
            refusal = exact_refusal(problem)
            times.append(time.perf_counter() - started)
        decision = "exact" if refusal is None else "collocation"
        exact = ("-", "-") if arguments.no_exact else exact_outcome(problem, arguments.timeout)
        seconds = exact[0] if isinstance(exact[0], str) else f"{exact[0]:.2f}"
        cells = [name, f"{proofs:.2f}", f"{1e3 * statistics.median(times):.1f}", decision, seconds, exact[1]]
        print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
