"""Planning real courses: ``optivelo plan`` end to end, against a plain IPOPT transcription, and a mesh study.

    python benchmarks/bench_real_courses.py            # every table (some minutes on a busy machine)
    python benchmarks/bench_real_courses.py --quick    # the corpus table only, one repeat

Courses: the cycling recordings of ``tests/data/corpus/`` (FIT files of python-fitparse,
attribution beside them) and the two bundled files (``korita-zbevnica.gpx``,
``4078723797.fit``). Rider: 80 kg, ``N = 900 W``, ``CdA = 0.3 m^2``, ``crr = 0.004``
(brakes at 3 m/s^2, the default of ``optivelo plan``); the critical-power rider of the
fastest rides: 83 kg, ``CdA = 0.19 m^2``, ``CP = 410 W``, ``W' = 22 kJ``, 1300 W.

Tables:

1. Each course, Problem 1 at 28 km/h on the default 10 m grid: the wall time of
   ``optivelo plan`` in a fresh process (median of ``--repeats``), the in-process wall and
   CPU time of the collocation engine as ``optivelo plan`` runs it (:func:`engine_plan`: the
   standing start, mesh, solves, program, verification), and the time of a plain
   CasADi/IPOPT trapezoidal transcription of the same problem from the same floor on the
   same grid, solved side by side in the same run (:func:`plain_trapezoid`); the ratios of
   the engine's IPOPT solves (:func:`ipopt_seconds`, repairs included; wall and CPU) and of the whole
   engine (CPU) to it. A warm-up first fills numba's cache (:func:`warm_up`).
2. Cost against length: synthetic rolling courses (CSV, grades to 4 %) of 10, 40 and 160 km:
   ``optivelo plan`` for Problem 1 at 30 km/h, Problem 2 with that plan's energy, and the
   critical-power rider's ``--fastest``.
3. Mesh study: on each course, the energy of the default plan against a converged
   reference (the collocation mesh split to 2.5 m on the same course; the 5 m mesh against
   it shows how far the reference itself has settled), and against the
   ride at constant power in the same time (:func:`~optivelo.engines.bounds.full_power_sweep`
   with ``power_w``, the power found by bisection).

Not a test: timings depend on the machine and on what else runs on it.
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
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "data" / "corpus"
RIDER = """
[rider]
mass_kg = 80
max_power_w = 900

[resistance]
cda_m2 = 0.3
crr = 0.004
"""
CP_RIDER = """
[rider]
mass_kg = 83
max_power_w = 1300
critical_power_w = 410
w_prime_j = 22000

[resistance]
cda_m2 = 0.19
crr = 0.004
"""


def courses() -> list[tuple[Path, int | None]]:
    """The corpus recordings and the two bundled files (korita's two parts), with the part to plan."""
    from optivelo.io import bundled_course_path

    korita = bundled_course_path("korita-zbevnica.gpx")
    corpus = [(path, None) for path in sorted(CORPUS.glob("*.fit"))]
    return [*corpus, (korita, 1), (korita, 2), (bundled_course_path("4078723797.fit"), None)]


def course_arguments(path: Path, part: int | None) -> list[str]:
    """The command-line arguments that name a course file and its part."""
    return [str(path)] if part is None else [str(path), "--part", str(part)]


def hms(seconds: float) -> str:
    """``H:MM:SS`` of a duration [s]."""
    whole = round(seconds)
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


def plan_wall(args: list[str], repeats: int) -> tuple[float, dict[str, object] | str]:
    """Median wall time [s] of ``optivelo plan ARGS --json OUT`` in a fresh process, and the plan (or the error)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    times, outcome = [], None
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "plan.json"
        for _ in range(repeats):
            started = time.perf_counter()
            run = subprocess.run([sys.executable, "-m", "optivelo", "plan", *args, "--json", str(out)],
                                 capture_output=True, text=True, env=env, check=False)
            times.append(time.perf_counter() - started)
            outcome = json.loads(out.read_text()) if run.returncode == 0 else run.stderr.strip().splitlines()[-1]
    return statistics.median(times), outcome if outcome is not None else "not run"


def warm_up(rider: Path) -> float:
    """Plan the shortest corpus course once by each engine, untimed: numba's compiled kernels into its cache [s].

    ``optivelo plan`` compiles its numba kernels on their first call after the sources
    change (a fresh checkout, a rebase) and loads them from the cache after that. Measured on the
    0.46 km garmin-fenix-5 recording at 28 km/h (the exact engine): 22.3 s wall with
    the cache emptied, 3.7 s with it filled (2-core machine, load 4). Without this
    warm-up, the first course of the table to reach an engine's kernels carries their
    compilation (14.3 s for that course's row in a table measured so, its engine 1.1 s).
    Returns the seconds the warm-up took.
    """
    started = time.perf_counter()
    course = CORPUS / "garmin-fenix-5-bike.fit"
    for method in ("auto", "collocation"):
        plan_wall([str(course), "--rider", str(rider), "--time", "0:00:59", "--method", method], 1)
    return time.perf_counter() - started


def plain_trapezoid(problem, mesh: np.ndarray) -> tuple[float, float, int]:  # type: ignore[no-untyped-def]
    """Problem 1 by a plain trapezoidal transcription (CasADi ``nlpsol``, IPOPT defaults): (seconds, energy [J], its).

    States ``e = v^2 / 2`` at the nodes, power setting and brake setting on the
    intervals, all with simple bounds (the floor, ``v_A``, ``v_B``, [0, 1]); time and
    energy as sums; a constant-speed start; no speed limit, the finish at the
    problem's ``v_B`` or free, as the problem has it. What anyone would write first, without the engine's scaling,
    guess or mesh work: the yardstick of the engine's solves.
    """
    import casadi as ca

    started = time.perf_counter()
    m, n = problem.rider.mass_kg, mesh.size - 1
    inputs = problem.inputs(mesh)
    h = np.diff(mesh)
    e, eta, beta = ca.MX.sym("e", n + 1), ca.MX.sym("eta", n), ca.MX.sym("beta", n)
    v = ca.sqrt(2 * e)
    relative = v - inputs.wind_tail_mps
    drag = inputs.drag_coefficient_kg_per_m * ca.sqrt(relative**2 + inputs.wind_cross_mps**2 + 1e-12) * relative
    force = drag + inputs.rolling_force_n
    weight = m * problem.gravity_mps2 * np.diff(inputs.elevation_m) / h
    inverse = 0.5 * (1 / v[:-1] + 1 / v[1:])
    push = problem.rider.max_power(mesh[:1])[0] * inverse
    defects = m * (e[1:] - e[:-1]) / h - eta * push + 0.5 * (force[:-1] + force[1:]) + weight + (
        beta * problem.rider.max_brake_force_n)
    energy = ca.dot(h, eta * push)
    nlp = {"x": ca.vertcat(e, eta, beta), "f": energy / 1e5 + 1e-6 * ca.dot(h, beta),
           "g": ca.vertcat(defects, ca.dot(h, inverse))}
    solver = ca.nlpsol("plain", "ipopt", nlp, {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                                                "ipopt.max_iter": 3000})
    lower_e = np.full(n + 1, 0.5 * problem.boundary.floor_mps**2)
    upper_e = np.full(n + 1, np.inf)
    lower_e[0] = upper_e[0] = 0.5 * problem.boundary.start_speed_mps**2
    if not problem.objective.free_end_speed:
        lower_e[-1] = upper_e[-1] = 0.5 * problem.boundary.end_speed_mps**2
    x0 = np.concatenate([np.full(n + 1, 0.5 * (problem.course.length_m / problem.objective.target) ** 2),
                         np.full(n, 0.3), np.zeros(n)])
    target = np.concatenate([np.zeros(n), [problem.objective.target]])
    result = solver(x0=x0, lbx=np.concatenate([lower_e, np.zeros(2 * n)]),
                    ubx=np.concatenate([upper_e, np.ones(2 * n)]), lbg=target, ubg=target)
    stats = solver.stats()
    if not stats["success"]:
        raise RuntimeError(str(stats["return_status"]))
    z = np.asarray(result["x"]).ravel()
    spent = float(np.dot(h, z[n + 1 : 2 * n + 1] * problem.rider.max_power(mesh[:1])[0]
                         * 0.5 * (1 / np.sqrt(2 * z[:n]) + 1 / np.sqrt(2 * z[1 : n + 1]))))
    return time.perf_counter() - started, spent, int(stats["iter_count"])


def ipopt_seconds(plan, clock: str = "seconds") -> float:  # type: ignore[no-untyped-def]
    """The wall (or, ``clock="cpu_seconds"``, CPU) seconds of the engine's IPOPT solves of a plan, repairs included.

    Each solve's record times building and solving its program.
    """
    return float(sum(solve.get(clock, 0.0) for solve in plan.solver["solves"]))


def engine_plan(problem: Any, options: Any = None) -> tuple[Any, Any]:
    """The collocation engine's plan as ``optivelo plan`` reaches it, and the problem its solves see.

    A standing start (the default of ``optivelo plan``) goes through
    :func:`~optivelo.engines.launch.solve_from_standing`: full power up to the floor, the
    rest solved from there and the whole verified once (the problem returned, on which the plain transcription is
    solved too: the plain program cannot start at 0 m/s either).
    """
    from optivelo.engines.collocation import ENERGY_RTOL, SPEED_TOLERANCE_MPS, TIME_RTOL, solve_collocation
    from optivelo.engines.launch import solve_from_standing

    if not problem.boundary.standing_start:
        return solve_collocation(problem, options), problem
    seen: list[Any] = []

    def rolling(rest: Any, *, finish: Any) -> Any:
        seen.append(rest)
        return solve_collocation(rest, options, finish=finish)

    plan = solve_from_standing(problem, lambda rest: solve_collocation(rest, options), TIME_RTOL, ENERGY_RTOL,
                               SPEED_TOLERANCE_MPS, finishing=rolling)
    return plan, seen[-1]


def corpus_table(repeats: int, skip: int = 0, only: str = "") -> None:
    """Table 1: each course, Problem 1 at 28 km/h (those whose file name contains one of ``only``'s words, if given)."""
    from optivelo.engines.collocation.solve import initial_mesh
    from optivelo.io.courses import import_course
    from optivelo.model.problem import Objective
    from optivelo.scenario import planning

    with tempfile.TemporaryDirectory() as folder:
        rider = Path(folder) / "rider.toml"
        rider.write_text(RIDER, encoding="utf-8")
        print(f"warm-up (numba's cache): {warm_up(rider):.1f} s\n")
        print("| course | length | `optivelo plan` wall | collocation in-process, wall (CPU) "
              "| its IPOPT solves, wall (CPU) | plain IPOPT, same grid, wall (CPU) | solves / plain, wall (CPU) "
              "| engine / plain, CPU |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|")
        for path, part in courses()[skip:]:
            if only and not any(word in path.name for word in only.split(",")):
                continue
            imported = import_course(path, part=part)
            length = imported.course.length_m
            target = length / (28.0 / 3.6)
            wall, outcome = plan_wall([*course_arguments(path, part), "--rider", str(rider), "--time", hms(target)],
                                      repeats)
            problem = planning.build_problem(imported, planning.read_rider_file(rider), Objective.min_energy(
                round(target)))
            started, cpu = time.perf_counter(), time.process_time()
            plan, rolling = engine_plan(problem)
            ours, ours_cpu = time.perf_counter() - started, time.process_time() - cpu
            solves, solves_cpu = ipopt_seconds(plan), ipopt_seconds(plan, "cpu_seconds")
            iterations = "+".join(str(solve["iterations"]) for solve in plan.solver["solves"])
            try:
                cpu = time.process_time()
                plain, _, plain_iterations = plain_trapezoid(rolling, initial_mesh(rolling))
                plain_cpu = time.process_time() - cpu
                plain_text = f"{plain:.2f} s ({plain_cpu:.2f} s; {plain_iterations} it.)"
                ratio = f"{solves / plain:.1f}x ({solves_cpu / plain_cpu:.1f}x)"
                cpu_ratio = f"{ours_cpu / plain_cpu:.1f}x"
            except RuntimeError as error:
                plain_text, ratio, cpu_ratio = f"failed ({str(error)[:40]})", "-", "-"
            status = "" if isinstance(outcome, dict) else f" ({outcome})"
            name = path.name if part is None else f"{path.name} part {part}"
            print(f"| {name} | {length / 1000:.1f} km | {wall:.1f} s{status} | {ours:.2f} s ({ours_cpu:.2f} s; "
                  f"{plan.solver['solves'][-1]['intervals']} intervals) "
                  f"| {solves:.2f} s ({solves_cpu:.2f} s; {iterations} it.) "
                  f"| {plain_text} | {ratio} | {cpu_ratio} |", flush=True)


def rolling_course(folder: Path, length_km: int) -> Path:
    """A CSV course of rolling hills, grades up to 4 %, of the given length."""
    x = np.arange(0.0, length_km * 1000.0 + 1.0, 10.0)
    h = 40.0 * np.sin(2 * np.pi * x / 6283.0) + 15.0 * np.sin(2 * np.pi * x / 1571.0 + 1.0)
    path = folder / f"rolling-{length_km}km.csv"
    path.write_text("distance_m,elevation_m\n" + "".join(f"{a:.1f},{b:.3f}\n" for a, b in zip(x, h, strict=True)))
    return path


def length_table(repeats: int) -> None:
    """Table 2: 10, 40 and 160 km, Problems 1 and 2 and the critical-power rider's fastest ride."""
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        rider, cp_rider = folder / "rider.toml", folder / "cp.toml"
        rider.write_text(RIDER, encoding="utf-8")
        cp_rider.write_text(CP_RIDER, encoding="utf-8")
        print("\n| length | Problem 1 (30 km/h) | Problem 2 (its energy) | CP/W' fastest |")
        print("|---:|---:|---:|---:|")
        for km in (10, 40, 160):
            course = str(rolling_course(folder, km))
            wall1, plan1 = plan_wall([course, "--rider", str(rider), "--time", hms(km * 120.0)], repeats)
            energy = f"{plan1['energy_j'] / 1000:.3f}kJ" if isinstance(plan1, dict) else "1000kJ"
            wall2, plan2 = plan_wall([course, "--rider", str(rider), "--energy", energy], repeats)
            wall3, plan3 = plan_wall([course, "--rider", str(cp_rider), "--fastest"], repeats)
            cells = [f"{w:.1f} s" + ("" if isinstance(p, dict) else f" ({p})") for w, p in
                     ((wall1, plan1), (wall2, plan2), (wall3, plan3))]
            print(f"| {km} km | {' | '.join(cells)} |", flush=True)


def constant_power_energy_j(problem) -> float:  # type: ignore[no-untyped-def]
    """The energy [J] of the ride at the constant power that takes the problem's target time (bisection)."""
    from optivelo.engines.bounds import full_power_sweep

    low, high = 1.0, 5000.0
    for _ in range(60):
        power = 0.5 * (low + high)
        if full_power_sweep(problem, power_w=power).time_s > problem.objective.target:
            low = power
        else:
            high = power
    return 0.5 * (low + high) * problem.objective.target


def mesh_table() -> None:
    """Table 3: the default plan's energy against a 2.5 m reference (and the 5 m mesh's), and against constant power."""
    from dataclasses import replace

    from optivelo.engines.collocation import CollocationOptions
    from optivelo.io.courses import import_course
    from optivelo.model.problem import Objective
    from optivelo.model.rider import Rider
    from optivelo.scenario import planning

    with tempfile.TemporaryDirectory() as folder:
        rider_path = Path(folder) / "rider.toml"
        rider_path.write_text(RIDER, encoding="utf-8")
        print("\n| course | energy (10 m) | reference (2.5 m) | relative difference | 5 m against 2.5 m "
              "| constant power, same time |")
        print("|---|---:|---:|---:|---:|---:|")
        for path, part in courses():
            imported = import_course(path, part=part)
            target = round(imported.course.length_m / (28.0 / 3.6))
            problem = planning.build_problem(imported, planning.read_rider_file(rider_path),
                                             Objective.min_energy(target))
            plan, _ = engine_plan(problem)
            reference, _ = engine_plan(problem, CollocationOptions(max_step_m=2.5))
            halfway, _ = engine_plan(problem, CollocationOptions(max_step_m=5.0))
            no_brakes = replace(problem, rider=Rider(problem.rider.mass_kg, problem.rider.max_power_w))
            constant = constant_power_energy_j(no_brakes)
            difference = abs(plan.energy_j - reference.energy_j) / reference.energy_j
            settled = abs(halfway.energy_j - reference.energy_j) / reference.energy_j
            name = path.name if part is None else f"{path.name} part {part}"
            above = constant / plan.energy_j - 1
            print(f"| {name} | {plan.energy_j / 1000:.3f} kJ | {reference.energy_j / 1000:.3f} kJ | "
                  f"{difference:.1e} | {settled:.1e} | {constant / 1000:.3f} kJ (+{above:.1%}) |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the corpus table only, one repeat")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each `optivelo plan` (median)")
    parser.add_argument("--tables", default="corpus,length,mesh", help="which tables, comma-separated")
    parser.add_argument("--skip", type=int, default=0, help="leave out the first N courses of the corpus table")
    parser.add_argument("--only", default="", help="the corpus table's courses whose file names contain these words")
    args = parser.parse_args()
    tables = ["corpus"] if args.quick else args.tables.split(",")
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start\n")
    if "corpus" in tables:
        corpus_table(1 if args.quick else args.repeats, args.skip, args.only)
    if "length" in tables:
        length_table(args.repeats)
    if "mesh" in tables:
        mesh_table()
    print(f"\nload average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
