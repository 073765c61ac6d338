"""The fixed-law rides of the planning path: baselines, the full-power checks, on a real course.

    python benchmarks/bench_fixed_rides.py [--course FILE] [--repeats N]

Times in-process (after one warm-up call, so that numba's cache is loaded) what
``optivelo plan --time 1:30:00`` spends outside its engine on the 41 km FIT ride
``tests/data/corpus/Edge810-Vector-2013-08-16-15-35-10.fit`` (standing start, the
rider of ``bench_real_courses``): the target-time check
(:func:`~optivelo.scenario.planning.check_target_time`), the proof of infeasibility
(:func:`~optivelo.engines.bounds.check_proved_infeasible`), and the pacing baselines
(:func:`~optivelo.ride.baselines.constant_power_for_energy` on the energy of the ride
at 200 W, guessed from 190 W, and :func:`~optivelo.ride.baselines.constant_speed_ride`
at 1:30:00), and a critical-power rider's :func:`~optivelo.ride.baselines.constant_power_to_empty_w_prime`.

Not a test: timings depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from optivelo.engines.bounds import check_proved_infeasible
from optivelo.io.courses import import_course
from optivelo.model.problem import Objective, Problem
from optivelo.model.rider import Rider
from optivelo.ride import baselines
from optivelo.scenario.planning import build_problem, check_target_time

ROOT = Path(__file__).resolve().parents[1]
COURSE = ROOT / "tests" / "data" / "corpus" / "Edge810-Vector-2013-08-16-15-35-10.fit"
RIDER: dict[str, Any] = {"rider": {"mass_kg": 80.0, "max_power_w": 900.0}, "resistance": {"cda_m2": 0.3, "crr": 0.004}}
TIME_S = 5400.0


def _fresh(problem: Problem) -> Problem:
    """The problem on a copy of its course: nothing of an earlier ride is reused."""
    return dataclasses.replace(problem, course=dataclasses.replace(problem.course))


def _path(problem: Problem, energy_j: float, guess_w: float) -> dict[str, Callable[[], object]]:
    """The steps of the plan path, in the order ``optivelo plan`` runs them, on one problem."""
    cp_rider = Rider(80.0, 900.0, critical_power_w=180.0, w_prime_j=20000.0)
    cp_problem = dataclasses.replace(problem, rider=cp_rider, objective=Objective.min_time(free_end_speed=True))
    return {
        "check_target_time": lambda: check_target_time(problem),
        "check_proved_infeasible": lambda: check_proved_infeasible(problem),
        "constant_power_for_energy": lambda: baselines.constant_power_for_energy(problem, energy_j, guess_w),
        "constant_speed_ride": lambda: baselines.constant_speed_ride(problem, TIME_S),
        "constant_power_to_empty_w_prime": lambda: baselines.constant_power_to_empty_w_prime(cp_problem),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--course", type=Path, default=COURSE)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    problem: Problem = build_problem(import_course(args.course), RIDER, Objective.min_energy(TIME_S))
    reference = baselines.constant_power_ride(problem, 200.0)[0]
    guess = reference.energy_j / (0.97 * reference.time_s)  # a plan's average power: above the constant power
    print(f"{args.course.name}: {problem.course.length_m / 1000.0:.1f} km, {problem.course.distance_m.size} nodes")
    seconds: dict[str, list[float]] = {}
    results: dict[str, object] = {}
    for _ in range(args.repeats + 1):  # the first: numba's cache loaded, not counted
        for name, step in _path(_fresh(problem), reference.energy_j, guess).items():
            started = time.perf_counter()
            results[name] = step()
            seconds.setdefault(name, []).append(time.perf_counter() - started)
    total = 0.0
    for name, times in seconds.items():
        median = statistics.median(times[1:])
        total += median if name != "constant_power_to_empty_w_prime" else 0.0
        result = results[name]
        detail = ""
        if isinstance(result, baselines.Baseline):
            detail = f"  P = {result.power_w}  t = {result.time_s:.9f} s  E = {result.energy_j:.6f} J"
        print(f"{name:34s} {median * 1000.0:10.1f} ms{detail}")
    print(f"{'the plan path (first four)':34s} {total * 1000.0:10.1f} ms")


if __name__ == "__main__":
    main()
