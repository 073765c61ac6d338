"""``optivelo plan COURSE_FILE --rider RIDER.toml ...`` through its own parser (``optivelo.commands.plan``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
from pyproj import Geod

import optivelo as ov
from optivelo.commands import plan as plan_command
from optivelo.engines.fastest import solve_fastest
from optivelo.io import bundled_course_path
from optivelo.scenario import planning

PAPER_RIDER = """
[rider]
weight_n = 750
max_power_w = 906

[resistance]
drag_coefficient_kg_per_m = 0.189
rolling_force_n = 5
"""

CDA_RIDER = """
[rider]
mass_kg = 80
max_power_w = 900

[resistance]
cda_m2 = 0.3
crr = 0.004

[atmosphere]
temperature_c = 25
relative_humidity = 0.6

[[surface]]
start_m = 1000
end_m = 1500
crr = 0.008
"""


def run(*argv: str) -> None:
    parser = argparse.ArgumentParser(prog="optivelo")
    plan_command.add_parser(parser.add_subparsers())
    args = parser.parse_args(["plan", *argv])
    args.command(args)


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def circle(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A flat 4 km circle at 200 m altitude, clockwise from due west of its centre (the paper's Fig. 4)."""
    n = 401
    azimuth = 270.0 + 360.0 * np.arange(n) / (n - 1)
    lon, lat, _ = Geod(ellps="WGS84").fwd(np.full(n, 21.0), np.full(n, 52.2), azimuth, np.full(n, 4000 / 2 / np.pi))
    points = "".join(
        f'<trkpt lat="{a:.9f}" lon="{o:.9f}"><ele>200</ele></trkpt>' for a, o in np.column_stack([lat, lon])
    )
    return write(tmp_path_factory.mktemp("plan") / "track.gpx", f"<gpx><trk><trkseg>{points}</trkseg></trk></gpx>")


def test_time_with_wind_writes_the_plan(circle: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rider = write(tmp_path / "rider.toml", PAPER_RIDER)
    out = tmp_path / "out" / "plan.json"
    csv = tmp_path / "out" / "plan.csv"
    options = ("--time", "6:00", "--wind", "5@0", "--finish-speed", "40", "--json", str(out), "--csv", str(csv))
    run(str(circle), "--rider", str(rider), *options)
    printed = capsys.readouterr().out
    assert "track: 4.000 km on a 10 m grid" in printed
    assert "ascent 0 m" in printed
    assert f"wrote {out}" in printed
    data = json.loads(out.read_text())
    assert data["time_s"] == pytest.approx(360.0, rel=1e-6)
    assert data["profile"]["speed_mps"][0] == 0.0  # the default start: standing
    assert data["profile"]["speed_mps"][-1] == pytest.approx(40.0 / 3.6, rel=1e-4)
    assert "s saved" in printed  # what pacing buys: constant power against the plan
    assert set(data["baselines"]) == {"constant_power", "constant_speed"}
    power = data["profile"]["power_w"]
    first = np.array(data["profile"]["time_s"]) < 3.0
    assert np.array(power)[first] == pytest.approx(906.0)  # from standing at full power
    tail = np.array(data["profile"]["wind_tail_mps"])
    assert tail.min() == pytest.approx(-5.0, abs=0.01)
    assert tail.max() == pytest.approx(5.0, abs=0.01)
    assert csv.read_text().startswith("distance_m")


def test_energy_with_weather_and_surface(circle: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rider = write(tmp_path / "rider.toml", CDA_RIDER)
    out = tmp_path / "plan.json"
    options = ("--energy", "50kJ", "--start-speed", "5", "--finish-speed", "8m/s", "--resolution", "10")
    run(str(circle), "--rider", str(rider), *options, "--json", str(out))
    data = json.loads(out.read_text())
    assert data["energy_j"] == pytest.approx(50e3, rel=1e-6)
    assert data["objective"]["kind"] == "min-time"
    rolling = np.array(data["profile"]["rolling_force_n"])
    assert rolling.max() == pytest.approx(0.008 * 80 * 9.81, rel=1e-6)
    assert rolling.min() == pytest.approx(0.004 * 80 * 9.81, rel=1e-6)
    drag = np.array(data["profile"]["drag_coefficient_kg_per_m"])
    expected = 0.5 * 0.3 * ov.model.atmosphere.air_density_at_altitude(200.0, 25.0, 0.6)
    assert drag == pytest.approx(np.full(drag.shape, float(expected)), rel=1e-6)
    assert "least time for the energy" in capsys.readouterr().out


def test_fastest_needs_critical_power_and_w_prime(circle: Path, tmp_path: Path) -> None:
    rider = write(tmp_path / "rider.toml", PAPER_RIDER)
    out = tmp_path / "fastest.json"
    with pytest.raises(ov.InputError, match=r"rider\.critical_power_w: the fastest ride needs .* w_prime_j .*fitness"):
        run(str(circle), "--rider", str(rider), "--fastest", "--json", str(out))
    assert not out.exists()


def test_a_time_below_the_shortest_possible_says_the_shortest_time(circle: Path, tmp_path: Path) -> None:
    rider = write(tmp_path / "rider.toml", PAPER_RIDER)
    course = ov.io.import_course(circle).course
    problem = ov.Problem(
        course, ov.Rider.from_weight(750.0, 906.0), ov.Resistance.constant(0.189, 5.0),
        ov.Boundary(0.0, 10.0), ov.Objective.min_time(free_end_speed=True),
    )  # fmt: skip
    shortest = solve_fastest(problem).time_s  # full power from standing, re-simulated
    with pytest.raises(ov.InfeasibleError, match="shorter than the shortest possible time") as caught:
        run(str(circle), "--rider", str(rider), "--time", "1:00")
    assert caught.value.limit == pytest.approx(shortest, rel=1e-9)
    assert ov.units.format_duration(shortest) in str(caught.value)
    assert "end_speed" not in str(caught.value)


def test_a_time_on_a_climb_full_power_cannot_ride(tmp_path: Path) -> None:
    rider = write(tmp_path / "rider.toml", PAPER_RIDER.replace("906", "150"))
    course = str(bundled_course_path("korita-zbevnica.gpx"))
    with pytest.raises(
        ov.InfeasibleError, match=r"falls to the floor boundary\.min_speed_mps = .* at \d+ m, on a grade"
    ):
        run(course, "--part", "2", "--rider", str(rider), "--time", "1:00:00", "--resolution", "50")


def test_defaults_are_a_standing_start_and_a_free_finish(circle: Path) -> None:
    imported = ov.io.import_course(circle)
    rider = {"rider": {"weight_n": 750, "max_power_w": 906}, "resistance": {"cda_m2": 0.3, "crr": 0.004}}
    problem = planning.build_problem(imported, rider, ov.Objective.min_energy(400.0))
    assert problem.boundary.start_speed_mps == 0.0
    assert problem.objective.free_end_speed
    given = planning.build_problem(
        imported, rider, ov.Objective.min_energy(400.0), start_speed_mps=2.0, end_speed_mps=9.0
    )
    assert (given.boundary.start_speed_mps, given.boundary.end_speed_mps) == (2.0, 9.0)
    assert not given.objective.free_end_speed
    in_file = {**rider, "boundary": {"start_speed_mps": 3.0, "end_speed_mps": 8.0}}
    from_file = planning.build_problem(imported, in_file, ov.Objective.min_energy(400.0))
    assert (from_file.boundary.start_speed_mps, from_file.boundary.end_speed_mps) == (3.0, 8.0)
    assert not from_file.objective.free_end_speed
    with pytest.raises(ov.InputError, match="--start-speed: must be a speed"):
        run(str(circle), "--rider", "any.toml", "--time", "6:00", "--start-speed", "fast")


def test_a_real_course_is_ridden_with_brakes(circle: Path, tmp_path: Path) -> None:
    imported = ov.io.import_course(circle)
    objective = ov.Objective.min_energy(360.0)
    problem = planning.build_problem(
        imported,
        {"rider": {"weight_n": 750, "max_power_w": 906}, "resistance": {"cda_m2": 0.3, "crr": 0.004}},
        objective,
    )
    assert problem.rider.brake_deceleration_mps2 == planning.DEFAULT_BRAKE_DECELERATION_MPS2 == 3.0
    given = {
        "rider": {"weight_n": 750, "max_power_w": 906, "brake_deceleration_mps2": 2.0},
        "resistance": {"cda_m2": 0.3, "crr": 0.004},
    }
    assert planning.build_problem(imported, given, objective).rider.brake_deceleration_mps2 == 2.0
    scenario = {
        "course": {"builtin": "maronski1994-fig2"},
        "rider": {"weight_n": 750, "max_power_w": 906},
        "resistance": {"cda_m2": 0.3, "crr": 0.004},
        "boundary": {"start_speed_mps": 1.4, "end_speed_mps": 15},
        "objective": {"kind": "min-energy", "time_s": 3600},
    }
    assert not ov.load_scenario(scenario).rider.has_brakes  # a scenario keeps the paper's rider, without brakes


def test_no_clean_takes_the_elevations_as_they_are(
    circle: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rider = write(tmp_path / "rider.toml", PAPER_RIDER)
    run(str(circle), "--rider", str(rider), "--time", "6:00", "--finish-speed", "40", "--no-clean")
    printed = capsys.readouterr().out
    assert "track: 4.000 km" in printed
    assert "elevation cleaned" not in printed
    run(str(circle), "--rider", str(rider), "--time", "6:00", "--finish-speed", "40")
    assert "elevation cleaned: ascent 0 m -> 0 m" in capsys.readouterr().out


@pytest.mark.slow
def test_the_default_is_a_time_trial_from_standing_to_a_free_finish(circle: Path, tmp_path: Path) -> None:
    rider = write(tmp_path / "rider.toml", PAPER_RIDER)
    out = tmp_path / "plan.json"
    run(str(circle), "--rider", str(rider), "--time", "6:00", "--json", str(out))
    data = json.loads(out.read_text())
    assert data["solver"]["method"] == "exact"
    assert data["profile"]["speed_mps"][0] == 0.0
    assert data["phases"][0]["kind"] == "max-power"
    assert data["phases"][-1]["kind"] == "coast"  # no braking into an imposed speed: easing off before the line
    assert min(data["profile"]["power_w"]) >= 0.0
    assert "brake_work_j" not in data["profile"] or max(data["profile"]["brake_work_j"]) < 1e-6


def test_method_auto(circle: Path, tmp_path: Path) -> None:
    rider = write(tmp_path / "rider.toml", PAPER_RIDER)
    out = tmp_path / "plan.json"
    options = ("--time", "6:00", "--finish-speed", "40", "--method", "auto", "--json", str(out))
    run(str(circle), "--rider", str(rider), *options)
    solver = json.loads(out.read_text())["solver"]
    assert solver["method"] == "exact"
    assert solver["auto_reason"].startswith("The exact engine ran")
    with pytest.raises(SystemExit):
        run(str(circle), "--rider", str(rider), "--time", "6:00", "--method", "fastest")


@pytest.mark.slow  # collocation on a real course: about 50 s of CPU
def test_steep_real_course_exact_fails_clearly_and_auto_plans_it(tmp_path: Path) -> None:
    rider = write(tmp_path / "rider.toml", CDA_RIDER.split("[atmosphere]")[0])
    out = tmp_path / "plan.json"
    course = str(bundled_course_path("korita-zbevnica.gpx"))
    options = ("--part", "2", "--rider", str(rider), "--time", "0:25:10", "--resolution", "50", "--json", str(out),
               "--start-speed", "5", "--finish-speed", "15")  # fmt: skip
    with pytest.raises(ov.NotAdmissibleError, match="steep section"):
        run(course, *options, "--method", "exact")
    assert not out.exists()
    run(course, *options)  # the default, auto
    solver = json.loads(out.read_text())["solver"]
    assert solver["method"] == "collocation"
    assert "exact construction does not apply" in solver["auto_reason"]


@pytest.mark.parametrize(
    ("text", "match"),
    [("[rider]\nmass_kg = 80\nmax_power_w = 900\n", "resistance: the rider file"),
     (PAPER_RIDER + "\n[objective]\nkind = 'min-time'\n", "unknown section \\[objective\\]"),
     (PAPER_RIDER + "\n[atmosphere]\ntemperature_c = 20\n", "atmosphere: applies with resistance.cda_m2 only"),
     (CDA_RIDER.replace("temperature_c", "temperature_k"), "atmosphere.temperature_k: unknown key"),
     (PAPER_RIDER.replace("weight_n", "weight_kg"), "rider.weight_kg: unknown key"),
     (PAPER_RIDER + "\n[[surface]]\nstart_m = 0\nend_m = 10\ncrr = 0.01\n", "surface: needs resistance.crr")],
)  # fmt: skip
def test_bad_rider_files(circle: Path, tmp_path: Path, text: str, match: str) -> None:
    rider = write(tmp_path / "rider.toml", text)
    with pytest.raises(ov.InputError, match=match):
        run(str(circle), "--rider", str(rider), "--time", "6:00")


def test_bad_options(circle: Path, tmp_path: Path) -> None:
    rider = write(tmp_path / "rider.toml", PAPER_RIDER)
    with pytest.raises(ov.InputError, match="--wind: must be SPEED@FROM_DEG"):
        run(str(circle), "--rider", str(rider), "--time", "6:00", "--wind", "west")
    with pytest.raises(ov.InputError, match=r"--energy: 1\.0 kJ does not cover"):
        run(str(circle), "--rider", str(rider), "--energy", "1kJ")
    with pytest.raises(ov.InputError, match="no such rider file"):
        run(str(circle), "--rider", str(tmp_path / "nobody.toml"), "--time", "6:00")
    with pytest.raises(SystemExit):
        run(str(circle), "--rider", str(rider), "--time", "6:00", "--energy", "50kJ")


def test_parse_wind() -> None:
    assert planning.parse_wind("5@270") == (5.0, 270.0)
    assert planning.parse_wind("36 km/h @ 90") == (10.0, 90.0)
    assert planning.parse_wind("4.5m/s@-45") == (4.5, -45.0)


def test_a_critical_power_rider_s_fastest_ride_is_solved_by_collocation(
    circle: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rider = write(
        tmp_path / "rider.toml",
        PAPER_RIDER.replace("[resistance]", "critical_power_w = 250\nw_prime_j = 15000\n\n[resistance]"),
    )
    with pytest.raises(ov.NotAdmissibleError, match="critical-power rider"):
        run(str(circle), "--rider", str(rider), "--fastest", "--method", "exact")
    asked = []

    def solve(problem: ov.Problem, method: str = "exact") -> ov.Plan:
        asked.append((problem.objective, method))
        raise ov.SolverError("stop here", "test")

    monkeypatch.setattr(ov.engines.fastest, "solve", solve)
    with pytest.raises(ov.SolverError, match="stop here"):
        run(str(circle), "--rider", str(rider), "--fastest")
    assert asked == [(ov.Objective.min_time(free_end_speed=True), "auto")]


def test_plan_pauses_the_cyclic_collector_and_resumes_it_as_it_was(monkeypatch: pytest.MonkeyPatch) -> None:
    """The collector is off during the command, back on after it (also after an error), left off if it was off."""
    import gc

    seen: list[bool] = []

    def work(args: argparse.Namespace) -> None:
        seen.append(gc.isenabled())
        if getattr(args, "fail", False):
            raise ov.InputError("--time", "a failure inside the command")

    monkeypatch.setattr(plan_command, "_run", work)
    assert gc.isenabled()
    plan_command.run(argparse.Namespace())
    with pytest.raises(ov.InputError):
        plan_command.run(argparse.Namespace(fail=True))
    assert seen == [False, False]
    assert gc.isenabled()
    gc.disable()
    try:
        plan_command.run(argparse.Namespace())
        assert not gc.isenabled()
    finally:
        gc.enable()
