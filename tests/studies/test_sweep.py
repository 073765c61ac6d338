"""Sweeps: the table of variants, failures as rows, the same table on every back end, and ``optivelo sweep``."""

from __future__ import annotations

import argparse
import contextlib
import io
import logging
import math
import os
import threading
import tomllib
from collections.abc import Iterator
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from matplotlib.projections.polar import PolarAxes

import optivelo.studies.sweep as sweep_module
from optivelo import InputError, Objective, forking, load_scenario
from optivelo.commands import sweep as command
from optivelo.forking import can_fork
from optivelo.io import bundled_course_path, read_course
from optivelo.outputs.plotting import plot_sweep
from optivelo.scenario import loader
from optivelo.studies.sweep import OUTPUT_COLUMNS, TIMING_COLUMNS, default_batch_size, sweep, variants
from tests.helpers import fork_tests_in_a_child

# The paper's rider on a 4 km version of the Fig. 2 route (valley 40 m deep) at 40 km/h: a solve in well under 1 s.
SCENARIO: dict[str, dict[str, Any]] = {
    "course": {"builtin": "maronski1994-fig2", "length_m": 4000, "hill_height_m": 40},
    "rider": {"mass_kg": 76.45, "max_power_w": 906},
    "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5},
    "boundary": {"start_speed_mps": 5 / 3.6, "end_speed_mps": 55 / 3.6},
    "objective": {"kind": "min-energy", "time_s": 360},
}

SCENARIO_TOML = f"""
[course]
builtin = "maronski1994-fig2"
length_m = 4000
hill_height_m = 40

[rider]
mass_kg = 76.45
max_power_w = 906

[resistance]
drag_coefficient_kg_per_m = 0.189
rolling_force_n = 5

[boundary]
start_speed_mps = {5 / 3.6!r}
end_speed_mps = {55 / 3.6!r}

[objective]
kind = "min-energy"
time_s = 360
"""

# 50 W cannot bring the rider up to v_B = 55 km/h: infeasible, and found out fast.
GRID = {"rider.max_power_w": [906, 50], "rider.mass_kg": [70, 80]}
FEASIBLE = [True, True, False, False]
RESULTS = ("time_s", "energy_j", "lagrange_multiplier", "average_power_w", "average_speed_mps")


def assert_same_table(frame: pd.DataFrame, reference: pd.DataFrame) -> None:
    """The same table but for its timing: strings and integers exactly, floats to the solver's round-off.

    The exact engine's results may differ in the last digits from one process to another (they depend on the
    memory layout at round-off level, and root finding carries that on), hence rtol.
    """
    timing = list(TIMING_COLUMNS)
    pd.testing.assert_frame_equal(
        frame.drop(columns=timing), reference.drop(columns=timing), check_exact=False, rtol=1e-9, atol=0.0
    )


@pytest.fixture(scope="module")
def sequential() -> pd.DataFrame:
    """The grid solved in this process: the reference table."""
    return sweep(SCENARIO, GRID, n_jobs=1)


def test_one_row_per_variant_inputs_first(sequential: pd.DataFrame) -> None:
    assert list(sequential.columns) == [*GRID, *OUTPUT_COLUMNS]
    assert sequential[list(GRID)].to_dict("records") == [
        {"rider.max_power_w": power, "rider.mass_kg": mass} for power in (906, 50) for mass in (70, 80)
    ]
    ok = sequential[FEASIBLE]
    assert (ok["status"] == "ok").all()
    assert (ok["error"] == "").all()
    assert (ok["engine"] == "exact").all()
    np.testing.assert_allclose(ok["time_s"], 360.0, rtol=1e-9)
    np.testing.assert_allclose(ok["average_speed_mps"], 4000.0 / 360.0, rtol=1e-9)
    np.testing.assert_allclose(ok["average_power_w"], ok["energy_j"] / ok["time_s"])
    assert ok["energy_j"].iloc[1] > ok["energy_j"].iloc[0]  # the heavier rider climbs the valley's far side harder
    assert (sequential["seconds"] > 0.0).all()


def test_infeasible_variants_are_rows_with_their_reason(sequential: pd.DataFrame) -> None:
    failed = sequential[[not feasible for feasible in FEASIBLE]]
    assert (failed["status"] == "InfeasibleError").all()
    assert failed["error"].str.contains("boundary.end_speed_mps").all()
    assert failed["error"].str.contains("cannot be reached").all()
    assert failed[list(RESULTS)].isna().to_numpy().all()
    assert (failed["engine"] == "").all()


class _Refused:
    """A back end that must not be chosen."""

    def __init__(self, *args: Any) -> None:
        raise AssertionError(f"{type(self).__name__} chosen")


@pytest.fixture
def forks() -> None:
    """Skip where the sweep does not fork its workers: the platform, or threads another test left running."""
    if not can_fork():
        pytest.skip(f"no fork here: the platform, or {threading.active_count() - 1} other threads running")


@pytest.mark.usefixtures("forks")
def test_forked_workers_give_the_same_table(sequential: pd.DataFrame, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sweep_module, "_Joblib", _Refused)  # one thread, Linux: the workers are forked
    parallel = sweep(SCENARIO, GRID, n_jobs=2, batch_size=1, progress=True)
    assert_same_table(parallel, sequential)


@pytest.mark.usefixtures("forks")
def test_forked_workers_keep_their_freed_memory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sweep_module, "_Joblib", _Refused)
    monkeypatch.setattr(sweep_module, "keep_freed_memory", lambda: (tmp_path / str(os.getpid())).touch())
    sweep(SCENARIO, GRID, n_jobs=2, batch_size=1)
    started = sorted(int(path.name) for path in tmp_path.iterdir())
    assert len(started) == 2, started  # each worker at its start
    assert os.getpid() not in started  # not the sweeping process


@pytest.mark.usefixtures("forks")
def test_forked_workers_take_the_course_of_the_first_variant_for_all_their_batches(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sweep_module, "_Joblib", _Refused)
    build = loader._limited_course

    def counted(*args: Any) -> Any:
        with (tmp_path / str(os.getpid())).open("a") as builds:
            builds.write("course\n")
        return build(*args)

    monkeypatch.setattr(loader, "_limited_course", counted)
    sweep(SCENARIO, GRID, n_jobs=2, batch_size=1)  # the first variant here, three batches on two workers
    builds = {int(path.name): path.read_text().count("course") for path in tmp_path.iterdir()}
    assert builds == {os.getpid(): 1}  # built here for the first variant, and the workers forked with it


def test_a_sweep_in_this_process_builds_the_course_once(monkeypatch: pytest.MonkeyPatch) -> None:
    build = loader._limited_course
    builds: list[object] = []
    monkeypatch.setattr(loader, "_limited_course", lambda *args: builds.append(build(*args)) or builds[-1])
    frame = sweep(SCENARIO, GRID, n_jobs=1, batch_size=1)  # four variants, three batches after the first
    assert len(builds) == 1
    assert frame["status"].tolist() == ["ok" if feasible else "InfeasibleError" for feasible in FEASIBLE]


def _dying(*args: Any, **kwargs: Any) -> None:
    """A worker killed mid-batch (out of memory, a crash); at module level, so that a task of it pickles."""
    os._exit(1)


@pytest.mark.usefixtures("forks")
def test_a_forked_worker_that_dies_fails_the_sweep(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sweep_module, "_solve_batch", _dying)  # the workers' task; the first variant is solved here
    with pytest.raises(BrokenProcessPool):
        sweep(SCENARIO, GRID, n_jobs=2, batch_size=1)


def test_the_fork_tests_run_in_a_fresh_process_where_threads_run_here() -> None:
    """In the whole suite other tests leave threads running and the fork tests skip: they run in a child pytest."""
    output = fork_tests_in_a_child(__file__, "forked_worker", can_fork())
    assert "4 passed" in output, output


def test_joblib_gives_the_same_table_while_another_thread_runs(
    sequential: pd.DataFrame, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sweep_module, "_Forked", _Refused)
    release = threading.Event()
    other = threading.Thread(target=release.wait)
    other.start()
    try:
        parallel = sweep(SCENARIO, GRID, n_jobs=2, batch_size=1)
    finally:
        release.set()
        other.join()
    assert_same_table(parallel, sequential)


@pytest.fixture(scope="module")
def dask_client() -> Iterator[Any]:
    """A local cluster of two single-threaded worker processes, shared by the module's tests."""
    distributed = pytest.importorskip("dask.distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        yield client


@pytest.mark.parametrize("by_address", [False, True], ids=["client", "address"])
def test_dask_gives_the_same_table(sequential: pd.DataFrame, dask_client: Any, by_address: bool) -> None:
    client = dask_client.scheduler.address if by_address else dask_client
    distributed = sweep(SCENARIO, GRID, client=client, batch_size=1)
    assert_same_table(distributed, sequential)


def test_a_table_of_variants_bad_values_and_empty_cells() -> None:
    table = pd.DataFrame({"rider.mass_kg": [-5.0, np.nan], "boundary.end_speed_mps": [np.nan, 40.0]})
    frame = sweep(SCENARIO, table, n_jobs=1)
    assert list(frame["status"]) == ["InputError", "InfeasibleError"]
    assert frame["error"][0].startswith("rider.mass_kg:")  # a bad value in the first row is that row's failure
    assert frame["error"][1].startswith("boundary.end_speed_mps = 40 m/s")  # the mass of the scenario kept
    assert math.isnan(frame["rider.mass_kg"][1])


@pytest.mark.parametrize(
    ("variations", "method", "field"),
    [
        ({"rider.mas_kg": [70, 80]}, "exact", "rider.mas_kg"),  # not a key of the contract
        ({"rider": [70, 80]}, "exact", "rider"),  # not SECTION.KEY
        ({"rider.mass_kg": 70}, "exact", "rider.mass_kg"),  # not a sequence
        ({"rider.mass_kg": [70, 80]}, "fastest", "method"),
    ],
)
def test_errors_every_variant_would_share_are_raised_at_once(
    variations: dict[str, Any], method: str, field: str
) -> None:
    with pytest.raises(InputError) as raised:
        sweep(SCENARIO, variations, n_jobs=1, method=method)
    assert raised.value.field == field


@pytest.mark.parametrize(
    ("options", "field"), [({"n_jobs": 0}, "n_jobs"), ({"batch_size": 0}, "batch_size"),
                           ({"n_jobs": 2, "client": "tcp://localhost:1"}, "n_jobs")]
)
def test_bad_options(options: dict[str, Any], field: str) -> None:
    with pytest.raises(InputError) as raised:
        sweep(SCENARIO, GRID, **options)
    assert raised.value.field == field


def test_programming_errors_propagate(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(source: object, earlier: object = None) -> None:
        raise ZeroDivisionError("a bug, not a failed variant")

    monkeypatch.setattr(sweep_module, "load_scenario", broken)
    with pytest.raises(ZeroDivisionError):
        sweep(SCENARIO, GRID, n_jobs=1)


def test_no_variants_give_an_empty_table() -> None:
    frame = sweep(SCENARIO, {"rider.mass_kg": []}, n_jobs=1)
    assert frame.empty
    assert list(frame.columns) == ["rider.mass_kg", *OUTPUT_COLUMNS]


def test_variants_of_a_grid_last_key_fastest_plain_values() -> None:
    rows = variants({"rider.mass_kg": np.array([70, 80]), "wind.from_deg": range(0, 360, 180)})
    assert rows == [
        {"rider.mass_kg": 70, "wind.from_deg": 0},
        {"rider.mass_kg": 70, "wind.from_deg": 180},
        {"rider.mass_kg": 80, "wind.from_deg": 0},
        {"rider.mass_kg": 80, "wind.from_deg": 180},
    ]
    assert all(type(row["rider.mass_kg"]) is int for row in rows)


def test_default_batch_size() -> None:
    assert default_batch_size(0, 2) == 1
    assert default_batch_size(100, 2) == 13  # four batches a worker
    assert default_batch_size(10_000, 2) == sweep_module.MAX_BATCH_SIZE


def test_a_relative_course_file_is_found_from_anywhere(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "route.csv").write_text("distance_m,elevation_m\n0,0\n1000,0\n2000,0\n", encoding="utf-8")
    scenario = tmp_path / "scenario.toml"
    course = '[course]\nfile = "route.csv"\nresolution_m = 50\n'
    scenario.write_text(course + SCENARIO_TOML[SCENARIO_TOML.index("[rider]") :], encoding="utf-8")
    monkeypatch.chdir(tmp_path.parent)
    frame = sweep(scenario, {"boundary.end_speed_mps": [40]}, n_jobs=1)
    assert frame["status"][0] == "InfeasibleError"  # the course was read: 40 m/s cannot be reached on it
    assert "boundary.end_speed_mps" in frame["error"][0]


def test_progress_bar_counts_failures(capsys: pytest.CaptureFixture[str]) -> None:
    sweep(SCENARIO, {"rider.mass_kg": [-1, -2, -3]}, n_jobs=1, progress=True)  # bad values: no solve at all
    err = capsys.readouterr().err
    assert "3/3" in err
    assert "3 failed" in err


# --- the plot ---------------------------------------------------------------------------------------------------


def fake_table(masses: tuple[float, ...] = (70.0,)) -> pd.DataFrame:
    directions = np.arange(0, 360, 30)
    return pd.DataFrame([
        {"wind.from_deg": d, "rider.mass_kg": m, "time_s": 3600.0 + 100.0 * np.cos(np.deg2rad(d)) + m, "status": "ok"}
        for m in masses for d in directions
    ])


def test_plot_against_a_direction_is_a_closed_polar_curve(tmp_path: Path) -> None:
    target = tmp_path / "plots" / "polar.png"
    figure = plot_sweep(fake_table(), "time_s", ("wind.from_deg",), path=target)
    assert isinstance(figure, Figure)
    (ax,) = figure.axes
    assert isinstance(ax, PolarAxes)
    (line,) = ax.get_lines()
    assert len(line.get_xdata()) == 13  # twelve directions, and the first again to close the circle
    assert target.read_bytes().startswith(b"\x89PNG")


def test_plot_against_two_inputs_a_line_per_value_of_the_second() -> None:
    frame = fake_table((70.0, 80.0))
    frame.loc[2, ["time_s", "status"]] = [np.nan, "InfeasibleError"]
    figure = plot_sweep(frame, "time_s", ("rider.mass_kg", "wind.from_deg"))
    (ax,) = figure.axes
    assert not isinstance(ax, PolarAxes)
    assert len(ax.get_lines()) == 12
    assert ax.get_xlabel() == "rider.mass_kg"
    assert "1 of 24 variants failed" in ax.get_title()
    assert [t.get_text() for t in figure.legends[0].get_texts()][:2] == ["0", "30"]


@pytest.mark.parametrize(
    ("output", "inputs", "field"),
    [("time_s", ("wind.from_deg",), "inputs"),  # the mass varies too
     ("status", ("wind.from_deg", "rider.mass_kg"), "output"),
     ("time_s", ("wind.speed_mps",), "inputs"),
     ("time_s", (), "inputs")],
)
def test_plot_errors(output: str, inputs: tuple[str, ...], field: str) -> None:
    with pytest.raises(InputError) as raised:
        plot_sweep(fake_table((70.0, 80.0)), output, inputs)
    assert raised.value.field == field


# --- the command line -------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "key", "values"),
    [
        ("wind.from_deg=0:360:90", "wind.from_deg", [0, 90, 180, 270]),
        ("wind.from_deg=0:360:120.0", "wind.from_deg", [0.0, 120.0, 240.0]),
        ("objective.time_s=0:1:0.1", "objective.time_s", [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]),
        ("rider.mass_kg=80:69:-5", "rider.mass_kg", [80, 75, 70]),
        ("rider.mass_kg = 70, 75.5,1e2", "rider.mass_kg", [70, 75.5, 100.0]),
        ("rider.mass_kg=70", "rider.mass_kg", [70]),
        ("rider.mass_kg=nan,inf", "rider.mass_kg", ["nan", "inf"]),  # not numbers: load_scenario says so per row
        ("course.builtin=maronski1994-fig2,maronski1994-fig4", "course.builtin", ["maronski1994-fig2",
                                                                                  "maronski1994-fig4"]),
    ],
)
def test_parse_vary(text: str, key: str, values: list[Any]) -> None:
    parsed_key, parsed = command.parse_vary(text)
    assert parsed_key == key
    assert parsed == values
    assert [type(v) for v in parsed] == [type(v) for v in values]


@pytest.mark.parametrize(
    "text",
    ["rider.mass_kg", "mass_kg=70", "rider.mass_kg=", "rider.mass_kg=70,,80", "wind.from_deg=0:360",
     "wind.from_deg=0:360:0", "wind.from_deg=360:0:15", "wind.from_deg=a:b:c", "wind.from_deg=0:inf:1"],
)
def test_bad_vary_names_the_argument(text: str) -> None:
    with pytest.raises(InputError) as raised:
        command.parse_vary(text)
    assert raised.value.field == "--vary"
    assert repr(text) in str(raised.value)


def run_cli(*arguments: str) -> str:
    parser = argparse.ArgumentParser(prog="optivelo")
    command.add_parser(parser.add_subparsers())
    args = parser.parse_args(["sweep", *arguments])
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        args.command(args)
    return stdout.getvalue()


@pytest.fixture
def scenario_file(tmp_path: Path) -> Path:
    path = tmp_path / "scenario.toml"
    path.write_text(SCENARIO_TOML, encoding="utf-8")
    return path


def test_cli_writes_csv_parquet_and_plot(scenario_file: Path, tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    out = tmp_path / "out"
    stdout = run_cli(
        str(scenario_file), "--vary", "rider.mass_kg=70,80", "--vary", "boundary.end_speed_mps=15.28,40",
        "--jobs", "1", "--csv", str(out / "sweep.csv"), "--parquet", str(out / "sweep.parquet"),
        "--plot", str(out / "sweep.png"),
    )
    assert "4 variants: 2 solved, 2 failed" in stdout
    assert "InfeasibleError" in stdout
    assert "0:06:00.0" in stdout  # the time of a solved variant, as a rider reads it
    from_csv = pd.read_csv(out / "sweep.csv", keep_default_na=False, na_values=[""])
    from_parquet = pd.read_parquet(out / "sweep.parquet")
    assert list(from_csv.columns) == ["rider.mass_kg", "boundary.end_speed_mps", *OUTPUT_COLUMNS]
    assert list(from_parquet.columns) == list(from_csv.columns)
    assert list(from_csv["status"]) == ["ok", "InfeasibleError", "ok", "InfeasibleError"]
    pd.testing.assert_series_equal(from_parquet["energy_j"], from_csv["energy_j"], check_exact=False)
    assert (out / "sweep.png").read_bytes().startswith(b"\x89PNG")
    assert sorted(p.name for p in out.iterdir()) == ["sweep.csv", "sweep.parquet", "sweep.png"]  # no temporary left


def test_cli_keeps_the_memory_its_solves_free(
    scenario_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[int] = []
    monkeypatch.setattr(forking, "keep_freed_memory", lambda: calls.append(os.getpid()) or True)
    run_cli(str(scenario_file), "--vary", "rider.mass_kg=70,80", "--jobs", "1", "--csv", str(tmp_path / "out.csv"))
    assert calls == [os.getpid()]  # the command's process, which solves with --jobs 1 and ends with the sweep


def test_cli_rows_crossed_with_vary(scenario_file: Path, tmp_path: Path) -> None:
    rows = tmp_path / "variants.csv"
    rows.write_text("rider.mass_kg,rider.max_power_w\n-1,\n-2,500\n", encoding="utf-8")
    out = tmp_path / "sweep.csv"
    run_cli(str(scenario_file), "--rows", str(rows), "--vary", "boundary.end_speed_mps=10,12", "--jobs", "1",
            "--csv", str(out))
    frame = pd.read_csv(out)
    assert list(frame.columns[:3]) == ["rider.mass_kg", "rider.max_power_w", "boundary.end_speed_mps"]
    assert list(frame["rider.mass_kg"]) == [-1, -1, -2, -2]
    assert list(frame["boundary.end_speed_mps"]) == [10, 12, 10, 12]
    assert (frame["status"] == "InputError").all()  # bad masses: no solve needed


@pytest.mark.parametrize(
    ("arguments", "field"),
    [
        ((), "--vary"),
        (("--vary", "rider.mass_kg=70", "--vary", "rider.mass_kg=80"), "--vary"),
        (("--rows", "missing.csv"), "--rows"),
        (("--vary", "rider.mass_kg=70", "--jobs", "2", "--scheduler", "tcp://localhost:1"), "--jobs"),
        (("--vary", "rider.mass_kg=70,80", "--vary", "wind.speed_mps=1,2", "--vary", "wind.from_deg=0,90",
          "--plot", "p.png"), "--plot"),
    ],
)
def test_cli_bad_arguments_fail_before_solving(scenario_file: Path, arguments: tuple[str, ...], field: str) -> None:
    with pytest.raises(InputError) as raised:
        run_cli(str(scenario_file), *arguments)
    assert raised.value.field == field


# --- a real course: time against the wind direction ---------------------------------------------------------------

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "korita-time-trial.toml"
"""Least time for 300 kJ on part 2 of the bundled korita-zbevnica.gpx, 4 m/s of wind, brakes: collocation's case."""

DIRECTIONS = {"wind.from_deg": [0, 90, 180, 270]}


@pytest.fixture(scope="module")
def real_course_sequential() -> pd.DataFrame:
    """The example's time against four wind directions, solved in this process (by collocation, as auto would)."""
    return sweep(EXAMPLE, DIRECTIONS, n_jobs=1, method="collocation")


def test_the_example_scenario_rides_part_2_of_the_bundled_gpx() -> None:
    problem = load_scenario(EXAMPLE)
    bundled = read_course(bundled_course_path("korita-zbevnica.gpx"), 100.0, part=2)
    assert problem.course.name == "korita-zbevnica part 2"
    assert problem.course.distance_m.tolist() == bundled.distance_m.tolist()
    assert problem.rider.brake_deceleration_mps2 == 3.0
    assert problem.objective == Objective.min_time(300e3)
    assert sweep_module._anchored_scenario(tomllib.loads(EXAMPLE.read_text()), EXAMPLE.parent)["course"]["file"] == str(
        bundled_course_path("korita-zbevnica.gpx")
    )


@pytest.mark.slow
def test_real_course_time_against_the_wind_direction(real_course_sequential: pd.DataFrame) -> None:
    frame = real_course_sequential
    assert list(frame["wind.from_deg"]) == DIRECTIONS["wind.from_deg"]
    assert list(frame["status"]) == ["ok"] * 4, list(frame["error"])
    assert set(frame["engine"]) == {"collocation"}
    assert frame["energy_j"].to_numpy() == pytest.approx(300e3, rel=1e-6)
    assert frame["time_s"].max() - frame["time_s"].min() > 1.0  # the wind's direction matters
    figure = plot_sweep(frame, "time_s", ("wind.from_deg",))
    assert isinstance(figure.axes[0], PolarAxes)


@pytest.mark.slow
def test_real_course_joblib_gives_the_same_table(real_course_sequential: pd.DataFrame) -> None:
    assert_same_table(sweep(EXAMPLE, DIRECTIONS, n_jobs=2, method="collocation"), real_course_sequential)


@pytest.mark.slow
def test_real_course_cli_writes_the_polar_plot(real_course_sequential: pd.DataFrame, tmp_path: Path) -> None:
    """The example's command, with collocation named: auto tries the exact engine first, which costs time here."""
    out = tmp_path / "wind.csv"
    plot = tmp_path / "wind.png"
    stdout = run_cli(str(EXAMPLE), "--vary", "wind.from_deg=0:360:90", "--method", "collocation", "--jobs", "2",
                     "--csv", str(out), "--plot", str(plot))  # fmt: skip
    assert "4 variants: 4 solved, 0 failed" in stdout
    frame = pd.read_csv(out, keep_default_na=False, na_values=[""])
    assert list(frame["wind.from_deg"]) == DIRECTIONS["wind.from_deg"]
    assert frame["time_s"].to_numpy() == pytest.approx(real_course_sequential["time_s"].to_numpy(), rel=1e-9)
    assert plot.read_bytes().startswith(b"\x89PNG")


def test_a_course_file_next_to_the_scenario_comes_before_the_bundled_one(tmp_path: Path) -> None:
    (tmp_path / "korita-zbevnica.gpx").write_text(
        '<gpx><trk><trkseg><trkpt lat="46.0" lon="14.0"><ele>300</ele></trkpt>'
        '<trkpt lat="46.01" lon="14.0"><ele>310</ele></trkpt></trkseg></trk></gpx>',
        encoding="utf-8",
    )
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(EXAMPLE.read_text(encoding="utf-8").replace("part = 2", ""), encoding="utf-8")
    assert load_scenario(scenario).course.length_m == pytest.approx(1112.0, abs=2.0)  # 0.01 deg of latitude


@pytest.mark.parametrize(
    ("course", "field"),
    [({"file": "korita-zbevnica.gpx", "part": 1.5}, "course.part"),
     ({"file": "korita-zbevnica.gpx", "laps": 0}, "course.laps"),
     ({"file": "korita-zbevnica.gpx", "part": 3}, str(bundled_course_path("korita-zbevnica.gpx"))),  # says its parts
     ({"file": "route.csv", "part": 2}, "course.part"),
     ({"builtin": "maronski1994-fig2", "part": 2}, "course.part"),
     ({"file": "elsewhere/korita-zbevnica.gpx"}, "course.file")],
)  # fmt: skip
def test_bad_course_part_laps_and_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, course: dict[str, Any], field: str
) -> None:
    (tmp_path / "route.csv").write_text("distance_m,elevation_m\n0,0\n1000,0\n", encoding="utf-8")
    monkeypatch.chdir(tmp_path)  # where the files of a scenario given as a dict are taken from
    scenario = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
    with pytest.raises(InputError) as raised:
        load_scenario({**scenario, "course": course})
    assert raised.value.field == field
