"""Every public option of ``optivelo plan``, ``solve``, ``sweep`` and ``calibrate``, parsed from the command line.

Each test runs :func:`optivelo.cli.main` on argument strings, as a shell would, on
small inputs, and checks what the option changes; the outputs are read back with
independent parsers (fitdecode, gpxpy, pandas).
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pyproj import Geod

import optivelo as ov
from optivelo import cli
from tests.engines.agreement import Agreement, assert_agree
from tests.helpers import PAPER_DRAG_KG_PER_M, PAPER_MAX_POWER_W, PAPER_ROLLING_N, PAPER_WEIGHT_N

GEOD = Geod(ellps="WGS84")
LAP_M = 2000.0

RIDER = f"""
[rider]
weight_n = {PAPER_WEIGHT_N}
max_power_w = {PAPER_MAX_POWER_W}

[resistance]
drag_coefficient_kg_per_m = {PAPER_DRAG_KG_PER_M}
rolling_force_n = {PAPER_ROLLING_N}
"""

SCENARIO = f"""
[course]
builtin = "maronski1994-fig2"
length_m = 4000
hill_height_m = 40

[rider]
weight_n = {PAPER_WEIGHT_N}
max_power_w = {PAPER_MAX_POWER_W}

[resistance]
drag_coefficient_kg_per_m = {PAPER_DRAG_KG_PER_M}
rolling_force_n = {PAPER_ROLLING_N}

[boundary]
start_speed_mps = {5 / 3.6!r}
end_speed_mps = {55 / 3.6!r}

[objective]
kind = "min-energy"
time_s = 360
"""


SHORT_AGREEMENT = Agreement(energy_rtol=1e-5, time_rtol=1e-9, switch_m=3.0)
"""Collocation against exact on the 4 km scenario: about ten times the agreement measured on 2026-12-17."""


def main(*argv: str) -> tuple[int, str, str]:
    """Exit code, stdout and stderr of ``optivelo ARGV...``."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(list(argv))
    return code, out.getvalue(), err.getvalue()


def ok(*argv: str) -> str:
    code, out, err = main(*argv)
    assert code == 0, err
    return out


def circle_points(centre: tuple[float, float] = (52.2, 21.0), length_m: float = LAP_M, n: int = 201) -> np.ndarray:
    """Latitudes and longitudes [deg] of a closed circle of ``length_m``, clockwise from due west of ``centre``."""
    azimuth = 270.0 + 360.0 * np.arange(n) / (n - 1)
    radius = np.full(n, length_m / 2.0 / np.pi)
    lon, lat, _ = GEOD.fwd(np.full(n, centre[1]), np.full(n, centre[0]), azimuth, radius)
    return np.column_stack([lat, lon])


def gpx(path: Path, tracks: list[np.ndarray], elevation: bool = True) -> Path:
    """A GPX file, one track per array of (latitude, longitude) at 100 m altitude (or none)."""
    ele = "<ele>100</ele>" if elevation else ""
    body = "".join(
        "<trk><trkseg>" + "".join(f'<trkpt lat="{a:.9f}" lon="{o:.9f}">{ele}</trkpt>' for a, o in track)
        + "</trkseg></trk>"
        for track in tracks
    )
    path.write_text(f'<gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1">{body}</gpx>', encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    directory = tmp_path_factory.mktemp("options")
    rider = directory / "rider.toml"
    rider.write_text(RIDER, encoding="utf-8")
    scenario = directory / "scenario.toml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    by_mass = directory / "by-mass.toml"  # the sweep varies rider.mass_kg, which rider.weight_n would contradict
    by_mass.write_text(SCENARIO.replace(f"weight_n = {PAPER_WEIGHT_N}", f"mass_kg = {PAPER_WEIGHT_N / 9.81!r}"),
                       encoding="utf-8")  # fmt: skip
    return {
        "rider": rider,
        "scenario": scenario,
        "sweep": by_mass,
        "circle": gpx(directory / "circle.gpx", [circle_points()]),
        "no-elevation": gpx(directory / "bare.gpx", [circle_points()], elevation=False),
        # two loops 20 km apart, the second twice as long: two parts
        "two-parts": gpx(directory / "two.gpx", [circle_points(), circle_points((52.38, 21.0), 2 * LAP_M)]),
    }


def plan_json(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


# -- optivelo plan -------------------------------------------------------------------------------------------


def test_plan_report_fit_gpx_csv_and_json(files: dict[str, Path], tmp_path: Path) -> None:
    import fitdecode
    import gpxpy

    out = {name: tmp_path / "out" / f"plan.{name}" for name in ("html", "fit", "gpx", "csv", "json")}
    printed = ok("plan", str(files["circle"]), "--rider", str(files["rider"]), "--time", "3:30",
                 "--report", str(out["html"]), "--fit", str(out["fit"]), "--gpx", str(out["gpx"]),
                 "--csv", str(out["csv"]), "--json", str(out["json"]))  # fmt: skip
    for path in out.values():
        assert f"wrote {path}" in printed
    data = plan_json(out["json"])
    assert data["time_s"] == pytest.approx(210.0, rel=1e-6)
    page = out["html"].read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>")
    assert "0:03:30.0" in page
    with fitdecode.FitReader(str(out["fit"])) as reader:
        names = [frame.name for frame in reader if isinstance(frame, fitdecode.FitDataMessage)]
    assert names[0] == "file_id"
    assert "workout_step" in names
    track = gpxpy.parse(out["gpx"].read_text(encoding="utf-8"))
    points = [p for t in track.tracks for s in t.segments for p in s.points]
    assert len(points) >= 2
    assert (points[-1].time - points[0].time).total_seconds() == pytest.approx(210.0, abs=1.0)
    profile = pd.read_csv(out["csv"])
    assert profile["distance_m"].iloc[-1] == pytest.approx(data["profile"]["distance_m"][-1])
    assert profile["time_s"].iloc[-1] == pytest.approx(210.0, rel=1e-6)


def test_plan_laps_rides_the_loop_n_times(files: dict[str, Path], tmp_path: Path) -> None:
    one, three = tmp_path / "one.json", tmp_path / "three.json"
    ok("plan", str(files["circle"]), "--rider", str(files["rider"]), "--time", "3:30", "--json", str(one))
    printed = ok("plan", str(files["circle"]), "--rider", str(files["rider"]), "--time", "10:30", "--laps", "3",
                 "--json", str(three))  # fmt: skip
    lap = plan_json(one)["profile"]["distance_m"][-1]
    assert plan_json(three)["profile"]["distance_m"][-1] == pytest.approx(3 * lap, abs=30.0)  # + closing gaps
    assert re.search(r"\b6\.0\d\d km", printed)  # the summary: three laps of 2 km


def test_plan_part_picks_the_part(files: dict[str, Path], tmp_path: Path) -> None:
    first, second = tmp_path / "1.json", tmp_path / "2.json"
    ok("plan", str(files["two-parts"]), "--rider", str(files["rider"]), "--time", "3:30", "--part", "1",
       "--json", str(first))  # fmt: skip
    ok("plan", str(files["two-parts"]), "--rider", str(files["rider"]), "--time", "7:00", "--part", "2",
       "--json", str(second))  # fmt: skip
    assert plan_json(first)["profile"]["distance_m"][-1] == pytest.approx(LAP_M, rel=1e-3)
    assert plan_json(second)["profile"]["distance_m"][-1] == pytest.approx(2 * LAP_M, rel=1e-3)
    code, _, err = main("plan", str(files["two-parts"]), "--rider", str(files["rider"]), "--time", "3:30",
                        "--part", "3")  # fmt: skip
    assert code == 2
    assert "part" in err


def test_plan_flat_for_a_file_without_elevations(files: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "flat.json"
    code, _, err = main("plan", str(files["no-elevation"]), "--rider", str(files["rider"]), "--time", "3:30")
    assert code == 2
    assert "--flat" in err
    ok("plan", str(files["no-elevation"]), "--rider", str(files["rider"]), "--time", "3:30", "--flat",
       "--json", str(out))  # fmt: skip
    assert plan_json(out)["profile"]["grade"] == pytest.approx([0.0] * len(plan_json(out)["profile"]["grade"]))


def test_plan_resolution_sets_the_grid(files: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "coarse.json"
    printed = ok("plan", str(files["circle"]), "--rider", str(files["rider"]), "--time", "3:30",
                 "--resolution", "50", "--json", str(out))  # fmt: skip
    assert "on a 50 m grid" in printed
    distance = np.array(plan_json(out)["profile"]["distance_m"])
    x = distance[np.isin(distance, np.linspace(0.0, distance[-1], 41))]  # the course's grid among the switches
    assert x.size == 41


def test_plan_wind_is_split_along_the_loop(files: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "wind.json"
    ok("plan", str(files["circle"]), "--rider", str(files["rider"]), "--time", "3:30", "--wind", "4@90",
       "--json", str(out))  # fmt: skip
    tail = np.array(plan_json(out)["profile"]["wind_tail_mps"])
    cross = np.array(plan_json(out)["profile"]["wind_cross_mps"])
    assert np.hypot(tail, cross) == pytest.approx(np.full(tail.shape, 4.0), rel=1e-9)
    assert tail.min() == pytest.approx(-4.0, abs=0.01)
    assert tail.max() == pytest.approx(4.0, abs=0.01)


@pytest.mark.parametrize("method", ["exact", "collocation", "auto"])
def test_plan_method(files: dict[str, Path], tmp_path: Path, method: str) -> None:
    pytest.importorskip("casadi")
    out = tmp_path / f"{method}.json"
    ok("plan", str(files["circle"]), "--rider", str(files["rider"]), "--time", "3:30", "--method", method,
       "--json", str(out))  # fmt: skip
    solver = plan_json(out)["solver"]
    assert solver["method"] == ("exact" if method == "auto" else method)
    assert ("auto_reason" in solver) == (method == "auto")


# -- optivelo solve ------------------------------------------------------------------------------------------


@pytest.mark.slow  # two collocation solves
def test_solve_method_collocation_agrees_with_exact(files: dict[str, Path], tmp_path: Path) -> None:
    """``--method collocation`` runs that engine; its plan agrees with the exact one as the cross-checks do."""
    pytest.importorskip("casadi")
    out = tmp_path / "collocation.json"
    printed = ok("solve", str(files["scenario"]), "--method", "collocation", "--json", str(out))
    assert "collocation" in printed
    data = plan_json(out)
    assert data["solver"]["method"] == "collocation"
    problem = ov.load_scenario(files["scenario"])
    exact = ov.solve(problem, "exact")
    assert data["energy_j"] == pytest.approx(exact.energy_j, rel=1e-4)  # the collocation engine's ENERGY_RTOL
    other = ov.solve(problem, "collocation")
    assert other.energy_j == pytest.approx(data["energy_j"], rel=1e-12)  # the same engine as the option ran
    assert_agree(exact, other, SHORT_AGREEMENT)


def test_solve_method_auto_runs_the_exact_engine_and_says_why(files: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "auto.json"
    ok("solve", str(files["scenario"]), "--method", "auto", "--json", str(out))
    solver = plan_json(out)["solver"]
    assert solver["method"] == "exact"
    assert solver["auto_reason"].startswith("The exact engine ran")


# -- optivelo sweep ------------------------------------------------------------------------------------------


def sweep_table(*options: str, directory: Path, scenario: Path) -> pd.DataFrame:
    out = directory / f"sweep{len(list(directory.iterdir()))}.csv"
    ok("sweep", str(scenario), "--vary", "rider.mass_kg=70,75,80", "--csv", str(out), *options)
    return pd.read_csv(out, keep_default_na=False, na_values=[""])


def same_results(frame: pd.DataFrame, reference: pd.DataFrame) -> None:
    columns = ["rider.mass_kg", "status", "time_s", "energy_j", "lagrange_multiplier"]
    pd.testing.assert_frame_equal(frame[columns], reference[columns], check_exact=False, rtol=1e-9)


@pytest.fixture(scope="module")
def sequential_sweep(files: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    return sweep_table("--jobs", "1", directory=tmp_path_factory.mktemp("sweep"), scenario=files["sweep"])


@pytest.mark.slow  # starts two worker processes
def test_sweep_jobs_and_batch_size(files: dict[str, Path], tmp_path: Path, sequential_sweep: pd.DataFrame) -> None:
    assert list(sequential_sweep["status"]) == ["ok"] * 3
    batched = sweep_table("--jobs", "2", "--batch-size", "2", directory=tmp_path, scenario=files["sweep"])
    same_results(batched, sequential_sweep)
    code, _, err = main("sweep", str(files["sweep"]), "--vary", "rider.mass_kg=70", "--batch-size", "0")
    assert code == 2
    assert "batch" in err


def test_sweep_scheduler_runs_on_a_dask_cluster(
    files: dict[str, Path], tmp_path: Path, sequential_sweep: pd.DataFrame
) -> None:
    distributed = pytest.importorskip("dask.distributed")
    cluster_options = {"n_workers": 1, "threads_per_worker": 1, "processes": False, "dashboard_address": None}
    with distributed.LocalCluster(**cluster_options) as cluster:
        table = sweep_table("--scheduler", cluster.scheduler_address, "--batch-size", "1", directory=tmp_path,
                            scenario=files["sweep"])  # fmt: skip
    same_results(table, sequential_sweep)


def test_sweep_parquet_and_plot(files: dict[str, Path], tmp_path: Path, sequential_sweep: pd.DataFrame) -> None:
    pytest.importorskip("pyarrow")
    parquet, plot = tmp_path / "sweep.parquet", tmp_path / "sweep.png"
    ok("sweep", str(files["sweep"]), "--vary", "rider.mass_kg=70,75,80", "--jobs", "1", "--parquet", str(parquet),
       "--plot", str(plot))  # fmt: skip
    same_results(pd.read_parquet(parquet), sequential_sweep)
    assert plot.read_bytes().startswith(b"\x89PNG")


# -- optivelo calibrate --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ride_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from tests.studies.test_calibrate import simulate_ride, write_csv

    return write_csv(simulate_ride(), tmp_path_factory.mktemp("calibrate") / "ride.csv")


def calibrate(ride: Path, directory: Path, *options: str) -> dict:
    from tests.studies.test_calibrate import MASS_KG

    out = directory / f"cal{len(list(directory.iterdir()))}.json"
    ok("calibrate", str(ride), "--mass", str(MASS_KG), "--bootstrap", "20", "--json", str(out), *options)
    return plan_json(out)


def test_calibrate_efficiency_wind_and_air_density(ride_csv: Path, tmp_path: Path) -> None:
    """The synthetic ride of tests/studies/test_calibrate.py: CdA 0.30, Crr 0.005, efficiency 0.976, wind 3@250."""
    from tests.studies import test_calibrate as truth

    given = calibrate(ride_csv, tmp_path, "--efficiency", str(truth.EFFICIENCY), "--wind",
                      f"{truth.WIND_SPEED_MPS}@{truth.WIND_FROM_DEG}", "--air-density", "1.2")  # fmt: skip
    assert given["drivetrain_efficiency"] == truth.EFFICIENCY
    assert given["air_density_kg_per_m3"] == 1.2
    assert given["wind"] == {"speed_mps": truth.WIND_SPEED_MPS, "from_deg": truth.WIND_FROM_DEG, "fitted": False}
    assert given["cda_m2"] == pytest.approx(truth.TRUE_CDA_M2, rel=0.03)
    # The wheel power is the meter's times the efficiency: a lossless drivetrain credits the rider with more power,
    # hence more resistance to spend it on (at a riding speed of 10 m/s in still air).
    lossless = calibrate(ride_csv, tmp_path, "--efficiency", "1.0", "--wind",
                         f"{truth.WIND_SPEED_MPS}@{truth.WIND_FROM_DEG}", "--air-density", "1.2")  # fmt: skip
    assert lossless["drivetrain_efficiency"] == 1.0

    def resistance_at_10_mps(fit: dict) -> float:
        return fit["drag_coefficient_kg_per_m"] * 100.0 + fit["crr"] * truth.MASS_KG * truth.GRAVITY_MPS2

    assert resistance_at_10_mps(lossless) > resistance_at_10_mps(given) * (1.0 + 0.5 * (1.0 - truth.EFFICIENCY))
    denser = calibrate(ride_csv, tmp_path, "--efficiency", str(truth.EFFICIENCY), "--wind",
                       f"{truth.WIND_SPEED_MPS}@{truth.WIND_FROM_DEG}", "--air-density", "1.3")  # fmt: skip
    # d = rho CdA / 2 is what the ride measures: a denser air gives a smaller CdA for the same d.
    assert denser["drag_coefficient_kg_per_m"] == pytest.approx(given["drag_coefficient_kg_per_m"], rel=1e-6)
    assert denser["cda_m2"] == pytest.approx(given["cda_m2"] * 1.2 / 1.3, rel=1e-6)


def test_calibrate_writes_rider_toml_and_plot(ride_csv: Path, tmp_path: Path) -> None:
    from tests.studies.test_calibrate import MASS_KG

    rider, plot = tmp_path / "rider.toml", tmp_path / "ve.png"
    ok("calibrate", str(ride_csv), "--mass", str(MASS_KG), "--air-density", "1.2", "--bootstrap", "20",
       "--rider-toml", str(rider), "--plot", str(plot))  # fmt: skip
    assert plot.read_bytes().startswith(b"\x89PNG")
    written = tomllib.loads(rider.read_text(encoding="utf-8"))
    assert "max_power_w" not in written["rider"]  # the ride's peak is not the rider's maximal power (issue 16)
    written["rider"]["max_power_w"] = 900.0
    problem = ov.load_scenario({
        **written,
        "course": {"builtin": "maronski1994-fig2", "length_m": 4000, "hill_height_m": 40},
        "boundary": {"start_speed_mps": 5 / 3.6, "end_speed_mps": 10.0},
        "objective": {"kind": "min-energy", "time_s": 400},
    })  # fmt: skip
    assert problem.rider.mass_kg == pytest.approx(MASS_KG)
