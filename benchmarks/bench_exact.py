"""The exact engine's speed, side by side with a plain IPOPT transcription of the same grid, in one run.

    python benchmarks/bench_exact.py            # everything (minutes on a loaded machine)
    python benchmarks/bench_exact.py --quick    # Fig. 3 and the compile times only

Tables:

* first-call times: a fresh interpreter solving Fig. 3 with an empty numba cache (the
  kernels compiled), and again with the cache filled (loaded from disk), beside the
  steady time of a solve in a running process;
* Fig. 3 at 4,000 points (``maronski1994_fig2(resolution_m=40000/3999)``): the exact
  engine with its verification, each solve on a new course object (nothing shared with the
  solve before; and the same problem again, its inputs and boundary arcs shared), against
  a plain CasADi/IPOPT trapezoidal transcription of the same grid (:func:`ipopt_fig3`, written
  here: the state equation (8) between the nodes by the trapezoidal rule, ``t_B`` as a
  constraint, the energy as the objective); and the exact engine from standing (``v_A = 0``);
* the exact engine's time from 1,000 to 1,000,000 grid points on Fig. 3;
* a hilly 200 km course at 10 m (``bench_engines.hilly``);
* a steep course (:func:`steep`: 6 % grades, a coasting excursion around the descent);
* a sweep of Fig. 3 variants (target times from 55 to 65 min, on one course: the exact engine
  shares its inputs and boundary arcs) on two worker processes forked after the kernels are
  loaded: the engine's own loop (400 variants), and the public sweep
  ``optivelo.studies.sweep(..., n_jobs=2)`` of 1,000 variants after a warm-up sweep, with its
  workers' CPU and minor page faults a variant (``--sweep``: this table alone).

Each time is a median of ``--repeats`` solves, as wall time and as the process's CPU
time (the closer measure of the work on a machine loaded by other jobs). Not a test:
timings depend on the machine and on what else runs on it; the load average is
printed with the machine.

Measured after issue 14's fourth pass, two runs on the 2-core AMD EPYC shared with other
jobs (load average 2.6-5.0): Fig. 3 at 4,000 points 10.3 and 13.6 ms of CPU with its
verification, the IPOPT transcription 110x and 90x that; the hilly course 38.4 and 38.9 ms;
1,000,000 points 1.2 and 1.8 s; the first solve with an empty numba cache 15.9 and 22.2 s.
The README's speed section has the tables.

Issue 14's fifth pass (inputs and boundary arcs shared by problems on one course, the
uniform cruise speed's root compiled), measured against main side by side on the same
machine loaded by other jobs (load average 5-7): Fig. 3 solved again on its course 6.1-6.8 ->
5.3-5.5 ms of CPU (tenth percentile of 300 solves), on a new course object each solve
6.9-7.1 ms both (within the noise); the sweep 114-123 -> 178-185 variants per CPU second in
one process, 54-61 -> 71-78 a second on the two forked workers (the cores shared).

Issue 14's sweep pass (the public sweep's workers keep their freed memory and the sweep's
objects), ``--sweep`` paired with 4edc783, six pairs in a quiet spell (load 1.0-1.7, the
benchmark's own workers): the public sweep 345-407 (median 381) -> 493-536 (median 511) variants
a second, the engine's loop 512-569; its workers 4.8-5.7 ms of CPU a variant (median 5.1) with
366-485 minor page faults, against 3.6-3.9 ms (median 3.8) with 7. In-process, a batch of the sweep costs what
the engine's loop does (3.74 against 3.72 ms a variant, median of 7 x 400).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np

from optivelo import Plan, Problem
from optivelo.engines.exact.construction import solve_exact
from optivelo.model.course import maronski1994_fig2
from optivelo.studies.examples import maronski1994_fig3_problem

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_engines import hilly, machine

GROWTH_POINTS = (1_000, 4_000, 16_000, 64_000, 256_000, 1_000_000)
SWEEP_VARIANTS = 400
PUBLIC_SWEEP_VARIANTS = 1_000


def fig3(points: int) -> Problem:
    """The paper's Fig. 3 problem on a grid of ``points`` nodes."""
    return replace(maronski1994_fig3_problem(), course=maronski1994_fig2(resolution_m=40_000.0 / (points - 1)))


def median_seconds(solve: Callable[[], object], repeats: int) -> tuple[float, float]:
    """The median wall time [s] and the median CPU time of the process [s] of ``repeats`` calls.

    On a machine loaded by other jobs the CPU time is the closer measure of the work done.
    """
    walls, cpus = [], []
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.process_time()
        solve()
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
    return statistics.median(walls), statistics.median(cpus)


def ipopt_fig3(problem: Problem) -> float:
    """Least energy [J] for ``t_B`` by a plain trapezoidal transcription on the course grid, solved by IPOPT."""
    import casadi as ca

    x = problem.course.distance_m
    h = np.diff(x)
    m, most = problem.rider.mass_kg, float(problem.rider.max_power_w)  # type: ignore[arg-type]
    d = float(problem.resistance.drag_coefficient_kg_per_m.at(0.0))
    rolling = float(problem.resistance.rolling_force_n.at(0.0))
    weight = m * problem.gravity_mps2 * problem.course.grade(x)
    opti = ca.Opti()
    v, eta = opti.variable(x.size), opti.variable(x.size)
    rate = (eta * most / v - d * v**2 - rolling - weight) / (m * v)  # eq. 8
    opti.subject_to(v[1:] - v[:-1] == h / 2 * (rate[1:] + rate[:-1]))
    opti.subject_to(ca.sum1(h / 2 * (1 / v[1:] + 1 / v[:-1])) == problem.objective.target)
    opti.subject_to(opti.bounded(0, eta, 1))
    opti.subject_to(v >= problem.boundary.floor_mps)
    opti.subject_to(v[0] == problem.boundary.start_speed_mps)
    opti.subject_to(v[-1] == problem.boundary.end_speed_mps)
    power = eta * most / v
    opti.minimize(ca.sum1(h / 2 * (power[1:] + power[:-1])))
    opti.set_initial(v, problem.course.length_m / problem.objective.target)
    opti.set_initial(eta, 0.5)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    return float(opti.solve().value(opti.f))


def first_calls() -> None:
    """A fresh interpreter's first Fig. 3 solve, with an empty and with a filled numba cache."""
    script = (
        "import time; t = time.perf_counter(); "
        "from bench_exact import fig3; from optivelo.engines.exact.construction import solve_exact; "
        "p = fig3(4000); i = time.perf_counter(); solve_exact(p); f = time.perf_counter(); solve_exact(p); "
        "print(f'{i - t:.2f} {f - i:.2f} {1e3 * (time.perf_counter() - f):.1f}')"
    )
    print("| numba cache | import [s] | first solve [s] | second solve [ms] |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("empty (compiles the kernels)", "filled (loads them from disk)"):
            result = subprocess.run(
                [sys.executable, "-c", script], env=env, cwd=Path(__file__).parent, capture_output=True, text=True
            )
            print(f"| {label} | " + " | ".join(result.stdout.split()) + " |", flush=True)


def fresh_courses(problem: Problem, count: int) -> Iterator[Problem]:
    """``count`` copies of ``problem``, each on a new course object: nothing shared between their solves.

    The exact engine shares the inputs and the boundary arcs of problems on the same
    course, rider, resistance and wind objects (``engines/exact/shared.py``); a problem
    on a copy of the course (equal, not the same object) is solved from nothing.
    """
    copies = [replace(problem, course=replace(problem.course)) for _ in range(count)]
    return iter(copies)


def fig3_table(repeats: int) -> None:
    problem = fig3(4_000)
    plan: Plan = solve_exact(problem)
    copies = fresh_courses(problem, repeats)
    exact_wall, exact_cpu = median_seconds(lambda: solve_exact(next(copies)), repeats)
    again_wall, again_cpu = median_seconds(lambda: solve_exact(problem), repeats)
    energy = ipopt_fig3(problem)
    ipopt_wall, ipopt_cpu = median_seconds(lambda: ipopt_fig3(problem), max(1, repeats // 3))
    print("| Fig. 3, 4,000 points | wall median [ms] | CPU median [ms] | energy [J] |")
    print("|---|---|---|---|")
    print(f"| exact engine, with its verification (a new course object each solve) | {1e3 * exact_wall:.1f} | "
          f"{1e3 * exact_cpu:.1f} | {plan.energy_j:.1f} |")
    print(f"| exact engine, the same problem again (its inputs and boundary arcs shared) | {1e3 * again_wall:.1f} | "
          f"{1e3 * again_cpu:.1f} | |")
    print(f"| IPOPT, plain trapezoidal transcription of the same grid | {1e3 * ipopt_wall:.0f} | "
          f"{1e3 * ipopt_cpu:.0f} | {energy:.1f} ({(energy - plan.energy_j) / plan.energy_j:+.1e}) |")
    print(f"| IPOPT / exact (new course) | {ipopt_wall / exact_wall:.0f}x | {ipopt_cpu / exact_cpu:.0f}x | |",
          flush=True)
    standing = replace(problem, boundary=replace(problem.boundary, start_speed_mps=0.0))
    plan = solve_exact(standing)
    copies = fresh_courses(standing, repeats)
    wall, cpu = median_seconds(lambda: solve_exact(next(copies)), repeats)
    print(f"| exact engine from standing, with its verification (a new course each solve) | {1e3 * wall:.1f} | "
          f"{1e3 * cpu:.1f} | {plan.energy_j:.1f} |", flush=True)


def growth_table(repeats: int) -> None:
    print("| grid points | wall median [ms] | CPU median [ms] | CPU per point [us] | CPU / CPU at 1k points |")
    print("|---|---|---|---|---|")
    first = None
    for points in GROWTH_POINTS:
        problem = fig3(points)
        solve_exact(problem)
        wall, cpu = median_seconds(lambda problem=problem: solve_exact(problem), 1 if points > 100_000 else repeats)
        first = first or cpu
        print(f"| {points:,} | {1e3 * wall:.1f} | {1e3 * cpu:.1f} | {1e6 * cpu / points:.2f} | {cpu / first:.0f} |",
              flush=True)


def hilly_table(repeats: int) -> None:
    problem = hilly(10.0)
    plan = solve_exact(problem)
    wall, cpu = median_seconds(lambda: solve_exact(problem), repeats)
    phases = "-".join(p.kind for p in plan.phases)
    print("| problem | grid points | phases | wall median [ms] | CPU median [ms] |")
    print("|---|---|---|---|---|")
    size = problem.course.distance_m.size
    print(f"| hilly 200 km at 10 m | {size:,} | {phases} | {1e3 * wall:.1f} | {1e3 * cpu:.1f} |", flush=True)


def steep() -> Problem:
    """Fig. 2's valley, 20 km deep 400 m (6 % grades), in 1,900 s to 55 km/h: an excursion coasting the descent."""
    base = maronski1994_fig3_problem()
    return replace(
        base,
        course=maronski1994_fig2(length_m=20_000.0, hill_height_m=400.0),
        boundary=replace(base.boundary, end_speed_mps=55.0 / 3.6),
        objective=replace(base.objective, time_s=1_900.0),
    )


def steep_table(repeats: int) -> None:
    problem = steep()
    plan = solve_exact(problem)
    wall, cpu = median_seconds(lambda: solve_exact(problem), repeats)
    phases = "-".join(p.kind for p in plan.phases)
    size = problem.course.distance_m.size
    print("| problem | grid points | phases | wall median [ms] | CPU median [ms] |")
    print("|---|---|---|---|---|")
    print(f"| Fig. 2 valley 400 m deep over 20 km (6 %) | {size:,} | {phases} | {1e3 * wall:.1f} | {1e3 * cpu:.1f} |",
          flush=True)


def _solve_batch(times_s: list[float]) -> list[float]:
    """The energies [J] of Fig. 3 at 4,001 points for target times [s], on one course (its arcs shared)."""
    base = fig3(4_001)
    return [solve_exact(replace(base, objective=replace(base.objective, time_s=t))).energy_j for t in times_s]


PUBLIC_SWEEP = """
import json, resource, sys, time
import numpy as np
from optivelo.studies.sweep import sweep
scenario = {
    "course": {"builtin": "maronski1994-fig2"},
    "rider": {"weight_n": 750.0, "max_power_w": 906.0},
    "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5.0},
    "boundary": {"start_speed_mps": 5.0 / 3.6, "end_speed_mps": 55.0 / 3.6},
    "objective": {"kind": "min-energy", "time_s": 3600.0},
}
times = np.linspace(3300.0, 3900.0, int(sys.argv[1])).tolist()
sweep(scenario, {"objective.time_s": times[:40]}, n_jobs=2)
before = resource.getrusage(resource.RUSAGE_CHILDREN)
start = time.perf_counter()
frame = sweep(scenario, {"objective.time_s": times}, n_jobs=2)
seconds = time.perf_counter() - start
after = resource.getrusage(resource.RUSAGE_CHILDREN)
assert (frame["status"] == "ok").all(), frame["status"].value_counts()
cpu_s = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
print(json.dumps([len(times) / seconds, cpu_s / len(times), (after.ru_minflt - before.ru_minflt) / len(times)]))
"""
"""The public sweep of Fig. 3 (40 km at 10 m: 4,001 points) in a fresh interpreter, after a warm-up sweep:
variants/s, and per variant its workers' CPU [s] and minor page faults (the workers end with the sweep, so
their usage is the process's children's). Fresh, and importing the sweep alone, as a user's script would: the
workers inherit the heap of the process that sweeps, and with it whether glibc's allocator hands the memory of
each solve back to the system (``optivelo.forking.keep_freed_memory``); importing CasADi first, as this
benchmark does, happens to set its thresholds high enough."""


def engine_sweep(times: list[float]) -> float:
    """The engine's own loop on two workers forked after the kernels are loaded [variants/s]."""
    import multiprocessing

    batches = [times[i::8] for i in range(8)]
    _solve_batch(times[:2])  # load the kernels here: the workers are forked with them
    with multiprocessing.get_context("fork").Pool(2) as pool:
        pool.map(_solve_batch, [times[:2], times[2:4]])  # each worker's first call
        start = time.perf_counter()
        results = pool.map(_solve_batch, batches, chunksize=1)
        seconds = time.perf_counter() - start
    return sum(len(r) for r in results) / seconds


def public_sweep(variants: int) -> tuple[float, float, float]:
    """``optivelo.studies.sweep(..., n_jobs=2)`` of ``variants`` Fig. 3 variants (:data:`PUBLIC_SWEEP`)."""
    done = subprocess.run(
        [sys.executable, "-c", PUBLIC_SWEEP, str(variants)], capture_output=True, text=True, check=True
    )
    rate, cpu_s, faults = json.loads(done.stdout)
    return rate, cpu_s, faults


def sweep_table() -> None:
    """Fig. 3 variants on two forked workers: the engine's own loop, and the public sweep; one process alone."""
    rate, cpu_s, faults = public_sweep(PUBLIC_SWEEP_VARIANTS)
    times = np.linspace(3300.0, 3900.0, SWEEP_VARIANTS).tolist()
    engine = engine_sweep(times)
    start = time.process_time()
    _solve_batch(times[:40])
    sequential = 40 / (time.process_time() - start)
    print("| Fig. 3, t_B from 55 to 65 min | variants | variants per second (wall) | workers' CPU a variant [ms] "
          "| minor page faults a variant |")
    print("|---|---|---|---|---|")
    print(f"| the engine's loop, 2 forked workers | {SWEEP_VARIANTS} | {engine:.0f} | | |")
    print(f"| `optivelo.studies.sweep(..., n_jobs=2)`, after a warm-up sweep | {PUBLIC_SWEEP_VARIANTS} | {rate:.0f} | "
          f"{1e3 * cpu_s:.2f} | {faults:.0f} |")
    print(f"| the engine's loop in one process, per CPU second | 40 | {sequential:.0f} | | |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="solves per timing (median)")
    parser.add_argument("--quick", action="store_true", help="Fig. 3 and the compile times only")
    parser.add_argument("--sweep", action="store_true", help="the sweep of Fig. 3 variants only")
    arguments = parser.parse_args()
    print(f"Machine: {machine()}; load average {os.getloadavg()[0]:.1f} at the start (other jobs running)\n")
    if arguments.sweep:
        sweep_table()
        return
    first_calls()
    print()
    fig3_table(arguments.repeats)
    if arguments.quick:
        return
    print()
    hilly_table(arguments.repeats)
    print()
    steep_table(arguments.repeats)
    print()
    growth_table(arguments.repeats)
    print()
    sweep_table()
    print(f"\nLoad average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
