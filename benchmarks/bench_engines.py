"""The exact engine against the collocation engine, side by side, and the growth of the exact engine's time.

    python benchmarks/bench_engines.py              # everything: some minutes (no 1 m collocation on 200 km)
    python benchmarks/bench_engines.py --quick      # 10 m only, one repeat: a smoke run
    python benchmarks/bench_engines.py --collocation-limit 400000  # also try larger collocation meshes

The first table solves two problems at 10 m and 1 m resolution with both engines:

* the paper's Fig. 3 problem (``optivelo.studies.examples.maronski1994_fig3_problem``: 40 km,
  least energy in 1 h);
* a hilly 200 km course (three cosine waves, grades up to 2.6 %, gentle enough that the
  exact engine's cruise stays admissible), least energy in 20 000 s (36 km/h).

The exact engine works on the course grid (its resolution); the collocation engine on
a graded mesh whose largest step is the resolution (``CollocationOptions(intervals=
length / resolution)``), so both resolve the course equally; its mesh also grades down
to 2 cm at A, B and the switching points, hence a few hundred intervals more. A
collocation mesh of more than ``--collocation-limit`` intervals is not tried.

The second table solves non-uniform problems, where ``d`` or the wind vary along the
course and the exact engine follows its cruise law ``V(x)`` (``optivelo.engines.exact.cruise_law``):

* the paper's Fig. 5 circular track (``maronski1994_fig5_problem``) with a 4 m/s wind vector;
* the bundled FIT ride (57 km) flattened at its mean altitude, with the air density of its
  real altitudes in ``d(x)`` (as ``tests/io/test_real_courses.py`` rides it), 30 km/h.

The third table times the exact engine on the Fig. 3 problem for 1k to 64k grid points.

Each time is the median of ``--repeats`` solves (collocation: of one solve above
50 000 intervals); ratios are collocation over exact, and each row's time over the
smallest grid's. Not a test: timings depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

import optivelo as ov
from optivelo import Course, Field, Plan, Problem
from optivelo.engines.collocation import CollocationOptions, solve_collocation
from optivelo.engines.exact.construction import solve_exact
from optivelo.io import bundled_course_path, course_from_track, read_track
from optivelo.model.atmosphere import drag_coefficient_field
from optivelo.model.course import maronski1994_fig2, uniform_grid
from optivelo.studies.examples import maronski1994_fig3_problem, maronski1994_fig5_problem

FloatArray = NDArray[np.float64]

HILLY_LENGTH_M = 200_000.0
HILLY_WAVES = ((60.0, 5), (37.5, 13), (12.0, 31))
"""``(amplitude [m], waves over the course)`` of the hilly course's profile."""
HILLY_TIME_S = 20_000.0
GROWTH_POINTS = (1_000, 4_000, 16_000, 64_000)
ONE_SOLVE_ABOVE = 50_000
"""Collocation meshes of more intervals are solved once, not ``--repeats`` times."""


def hilly_course(resolution_m: float) -> Course:
    """200 km of ``sum a (cos(2 pi n x / L) - 1)`` over :data:`HILLY_WAVES`."""
    k = 2.0 * np.pi / HILLY_LENGTH_M

    def elevation(x: FloatArray) -> FloatArray:
        return sum((a * (np.cos(n * k * x) - 1.0) for a, n in HILLY_WAVES), np.zeros_like(x))

    def grade(x: FloatArray) -> FloatArray:
        return sum((-a * n * k * np.sin(n * k * x) for a, n in HILLY_WAVES), np.zeros_like(x))

    grid = uniform_grid(0.0, HILLY_LENGTH_M, resolution_m)
    return Course(grid, Field.from_function(elevation, grade), Field.constant(0.0), "hilly-200km")


def fig3(resolution_m: float) -> Problem:
    return replace(maronski1994_fig3_problem(), course=maronski1994_fig2(resolution_m=resolution_m))


def hilly(resolution_m: float) -> Problem:
    base = maronski1994_fig3_problem()
    return replace(base, course=hilly_course(resolution_m), objective=replace(base.objective, time_s=HILLY_TIME_S))


def fig5_wind() -> Problem:
    return maronski1994_fig5_problem(4.0)


def fit_altitude_density(speed_mps: float = 30.0 / 3.6) -> Problem:
    """The bundled FIT ride flattened at its mean altitude, ``d(x)`` from the air density at its real altitudes."""
    course = course_from_track(read_track(bundled_course_path("4078723797.fit"))).course
    flat = replace(course, elevation_m=Field.constant(float(np.mean(course.elevation_m(course.distance_m)))))
    return Problem(
        flat,
        ov.Rider(80.0, 900.0),
        ov.Resistance(drag_coefficient_field(0.3, course), Field.constant(0.004 * 80.0 * 9.81)),
        ov.Boundary(5.0 / 3.6, speed_mps),
        ov.Objective.min_energy(course.length_m / speed_mps),
    )


def median_seconds(solve: Callable[[], Plan], repeats: int) -> tuple[float, Plan]:
    """The median wall time [s] of ``repeats`` solves, and the last plan."""
    times, plan = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        plan = solve()
        times.append(time.perf_counter() - start)
    assert plan is not None
    return statistics.median(times), plan


def machine() -> str:
    model = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            model = next(line.split(":", 1)[1].strip() for line in info if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def engines_table(resolutions: tuple[float, ...], repeats: int, limit: int) -> None:
    print("| problem | resolution | exact points | exact median [s] | collocation intervals | "
          "collocation median [s] | collocation / exact | energy difference |")
    print("|---|---|---|---|---|---|---|---|")
    for name, build in (("Fig. 3, 40 km", fig3), ("hilly 200 km", hilly)):
        for resolution in resolutions:
            problem = build(resolution)
            solve_exact(problem)  # a first solve loads the numba kernels from their cache: not timed
            exact_s, exact = median_seconds(lambda problem=problem: solve_exact(problem), repeats)
            phases = "-".join(p.kind for p in exact.phases)
            intervals = round(problem.course.length_m / resolution)
            cells = [name, f"{resolution:g} m", f"{exact.solver['grid_points']:,} ({phases})", f"{exact_s:.3f}"]
            if intervals > limit:
                cells += [f"{intervals:,} (not tried: above --collocation-limit)", "-", "-", "-"]
            else:
                options = CollocationOptions(intervals=intervals)
                count = 1 if intervals > ONE_SOLVE_ABOVE else repeats
                colloc_s, colloc = median_seconds(lambda p=problem, o=options: solve_collocation(p, o), count)
                difference = (colloc.energy_j - exact.energy_j) / exact.energy_j
                cells += [f"{colloc.solver['intervals']:,}", f"{colloc_s:.2f}", f"{colloc_s / exact_s:.0f}x",
                          f"{difference:+.1e}"]
            print("| " + " | ".join(cells) + " |", flush=True)


def nonuniform_table(repeats: int, limit: int) -> None:
    print("| problem | exact points | exact median [s] | collocation intervals | collocation median [s] | "
          "collocation / exact | energy difference |")
    print("|---|---|---|---|---|---|---|")
    for name, build in (("Fig. 5 circle, wind 4 m/s", fig5_wind), ("FIT ride 57 km, altitude air density",
                                                                   fit_altitude_density)):
        problem = build()
        exact_s, exact = median_seconds(lambda problem=problem: solve_exact(problem), repeats)
        cells = [name, f"{exact.solver['grid_points']:,}", f"{exact_s:.3f}"]
        intervals = problem.course.distance_m.size - 1
        if intervals > limit:
            cells += [f"{intervals:,} (not tried: above --collocation-limit)", "-", "-", "-"]
        else:
            options = CollocationOptions(intervals=intervals)
            colloc_s, colloc = median_seconds(lambda p=problem, o=options: solve_collocation(p, o), 1)
            difference = (colloc.energy_j - exact.energy_j) / exact.energy_j
            cells += [f"{colloc.solver['intervals']:,}", f"{colloc_s:.2f}", f"{colloc_s / exact_s:.0f}x",
                      f"{difference:+.1e}"]
        print("| " + " | ".join(cells) + " |", flush=True)


def growth_table(repeats: int) -> None:
    print("| grid points | exact median [s] | per point [us] | time / time at 1k points |")
    print("|---|---|---|---|")
    first = None
    for points in GROWTH_POINTS:
        problem = fig3(40_000.0 / (points - 1))
        seconds, plan = median_seconds(lambda problem=problem: solve_exact(problem), repeats)
        first = first or seconds
        print(f"| {plan.solver['grid_points']:,} | {seconds:.3f} | {1e6 * seconds / points:.1f} | "
              f"{seconds / first:.1f} |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="solves per timing (median)")
    parser.add_argument("--collocation-limit", type=int, default=100_000,
                        help="largest collocation mesh to try, in intervals")
    parser.add_argument("--quick", action="store_true", help="10 m only, one repeat, no growth table")
    arguments = parser.parse_args()
    repeats = 1 if arguments.quick else arguments.repeats
    print(f"Machine: {machine()}\n")
    engines_table((10.0,) if arguments.quick else (10.0, 1.0), repeats, arguments.collocation_limit)
    print()
    nonuniform_table(repeats, arguments.collocation_limit)
    if not arguments.quick:
        print()
        growth_table(repeats)


if __name__ == "__main__":
    main()
