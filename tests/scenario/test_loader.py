"""Scenario files (INTERFACE.md): the paper's Fig. 3 from TOML and from a dict, CSV courses, and bad input."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

import optivelo as ov
from optivelo import InputError, load_scenario, solve_scenario
from optivelo.scenario import loader
from optivelo.scenario.loader import EarlierObjects

# The data of the paper's Fig. 3 (Maroński 1994): 40 km cosine route in 1 h, still air.
PAPER_TOML = f"""
[course]
builtin = "maronski1994-fig2"

[rider]
weight_n = 750
max_power_w = 906

[resistance]
drag_coefficient_kg_per_m = 0.189
rolling_force_n = 5

[boundary]
start_speed_mps = {5 / 3.6!r}
end_speed_mps = {55 / 3.6!r}

[objective]
kind = "min-energy"
time_s = 3600
"""

PAPER: dict[str, dict[str, Any]] = {
    "course": {"builtin": "maronski1994-fig2"},
    "rider": {"weight_n": 750, "max_power_w": 906},
    "resistance": {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5},
    "boundary": {"start_speed_mps": 5 / 3.6, "end_speed_mps": 55 / 3.6},
    "objective": {"kind": "min-energy", "time_s": 3600},
}

DROP = object()
"""Marks a section or key to remove from :data:`PAPER`."""


def paper(changes: dict[str, Any] | None = None) -> dict[str, Any]:
    """The paper's scenario with ``{"section.key": value}`` (or ``{"section": table}``) changes applied."""
    scenario = copy.deepcopy(PAPER)
    for dotted, value in (changes or {}).items():
        section, _, key = dotted.partition(".")
        target: dict[str, Any] = scenario.setdefault(section, {}) if key else scenario
        name = key or section
        if value is DROP:
            del target[name]
        else:
            target[name] = value
    return scenario


def flat_csv(path: Path, length_m: float = 2000.0, heading_deg: float | None = None, **columns: float) -> Path:
    """A flat course file every 100 m, optionally with a constant heading and further constant columns."""
    x = np.arange(0.0, length_m + 1.0, 100.0)
    table = {"distance_m": x, "elevation_m": np.zeros_like(x)}
    if heading_deg is not None:
        table["heading_deg"] = np.full_like(x, heading_deg)
    table.update({name: np.full_like(x, value) for name, value in columns.items()})
    rows = [",".join(table)] + [",".join(f"{table[c][i]:.10g}" for c in table) for i in range(x.size)]
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return path


def flat_scenario(file: Path | str, **changes: Any) -> dict[str, Any]:
    """The paper's rider on a flat course file, 2 km at 40 km/h from a flying start."""
    return paper({
        "course": {"file": str(file)},
        "boundary.start_speed_mps": 40 / 3.6,
        "boundary.end_speed_mps": 40 / 3.6,
        "objective.time_s": 180.0,
        **{key.replace("__", "."): value for key, value in changes.items()},
    })


@pytest.fixture(scope="module")
def paper_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("scenario") / "fig3.toml"
    path.write_text(PAPER_TOML, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def file_plan(paper_file: Path) -> ov.Plan:
    return solve_scenario(paper_file)


def test_paper_scenario_is_the_paper_problem(paper_file: Path) -> None:
    problem = load_scenario(paper_file)
    assert problem.course.name == "maronski1994-fig2"
    assert problem.course.length_m == 40_000.0
    assert_allclose(np.diff(problem.course.distance_m), 10.0)
    assert problem.rider.mass_kg == pytest.approx(750.0 / 9.81)
    assert problem.rider.max_power_w == 906.0
    assert problem.resistance.drag_coefficient_kg_per_m.constant_value == 0.189
    assert problem.resistance.rolling_force_n.constant_value == 5.0
    assert problem.boundary == ov.Boundary(5 / 3.6, 55 / 3.6)
    assert problem.objective == ov.Objective.min_energy(3600.0)
    assert problem.gravity_mps2 == 9.81
    assert problem.is_uniform


def test_paper_scenario_from_file_and_dict_agree(file_plan: ov.Plan) -> None:
    dict_plan = solve_scenario(PAPER, method="exact")
    assert dict_plan.energy_j == pytest.approx(file_plan.energy_j, rel=1e-12)
    assert dict_plan.time_s == pytest.approx(file_plan.time_s, rel=1e-12)
    assert dict_plan.lagrange_multiplier == pytest.approx(file_plan.lagrange_multiplier, rel=1e-12)
    assert dict_plan.phases == file_plan.phases


def test_paper_scenario_solution_has_the_shape_of_fig3(file_plan: ov.Plan) -> None:
    assert [p.kind for p in file_plan.phases] == ["max-power", "cruise", "max-power"]
    assert file_plan.time_s == pytest.approx(3600.0, rel=1e-9)
    assert file_plan.solver["method"] == "exact"


@pytest.mark.slow
def test_csv_cosine_route_gives_the_builtin_energy(tmp_path: Path, file_plan: ov.Plan) -> None:
    # The same profile h(x) = h_m/2 (cos(2 pi x / x_B) - 1) sampled every 10 m and interpolated (PCHIP).
    # On the cruise arc the profile enters the energy only as m g (h_B - h_A), exact at the samples;
    # the end arcs are short and nearly flat, where PCHIP's slope error (O(step^2)) is tiny. So the energy
    # agrees far better than the 1e-4 one could fear (about 1e-9 here); 1e-6 leaves room.
    x = np.arange(0.0, 40_000.0 + 1.0, 10.0)
    h = 200.0 * (np.cos(2.0 * np.pi * x / 40_000.0) - 1.0)
    path = tmp_path / "cosine.csv"
    path.write_text("distance_m,elevation_m\n" + "".join(f"{a:.1f},{b:.12g}\n" for a, b in zip(x, h, strict=True)))
    plan = solve_scenario(paper({"course": {"file": str(path)}}))
    assert plan.energy_j == pytest.approx(file_plan.energy_j, rel=1e-6)
    assert plan.time_s == pytest.approx(file_plan.time_s, rel=1e-9)
    assert [p.kind for p in plan.phases] == [p.kind for p in file_plan.phases]
    for mine, builtin in zip(plan.phases, file_plan.phases, strict=True):
        assert mine.end_m == pytest.approx(builtin.end_m, abs=1e-2)


def test_flat_csv_without_heading(tmp_path: Path) -> None:
    plan = solve_scenario(flat_scenario(flat_csv(tmp_path / "flat.csv")))
    assert plan.problem.course.heading_deg is None
    assert [p.kind for p in plan.phases] == ["cruise"]
    assert plan.time_s == pytest.approx(180.0, rel=1e-9)
    # A flying start at the average speed on a flat road: cruise throughout, E = (d v^2 + F) x_B.
    assert plan.energy_j == pytest.approx((0.189 * (2000.0 / 180.0) ** 2 + 5.0) * 2000.0, rel=1e-6)


def test_flat_csv_with_heading_and_wind_vector(tmp_path: Path) -> None:
    course = flat_csv(tmp_path / "east.csv", heading_deg=90.0)
    still = solve_scenario(flat_scenario(course))
    westerly = solve_scenario(flat_scenario(course, wind={"speed_mps": 4.0, "from_deg": 270.0}))
    tail, cross = westerly.problem.wind_fields
    assert tail.constant_value == pytest.approx(4.0)
    assert cross.constant_value == pytest.approx(0.0, abs=1e-12)
    assert westerly.energy_j < still.energy_j


def test_wind_vector_needs_a_heading(tmp_path: Path) -> None:
    scenario = flat_scenario(flat_csv(tmp_path / "flat.csv"), wind={"speed_mps": 4.0, "from_deg": 270.0})
    with pytest.raises(InputError, match=r"wind\..*heading"):
        load_scenario(scenario)


def test_flat_csv_with_wind_along(tmp_path: Path) -> None:
    scenario = flat_scenario(flat_csv(tmp_path / "flat.csv"), wind={"along_mps": 2.0})
    plan = solve_scenario(scenario)
    assert plan.energy_j == pytest.approx((0.189 * (2000.0 / 180.0 - 2.0) ** 2 + 5.0) * 2000.0, rel=1e-6)


def test_csv_columns_give_drag_and_rolling(tmp_path: Path) -> None:
    path = flat_csv(tmp_path / "flat.csv", drag_coefficient_kg_per_m=0.2, rolling_force_n=4.0)
    scenario = flat_scenario(path, resistance={})
    resistance = load_scenario(scenario).resistance
    assert resistance.drag_coefficient_kg_per_m.constant_value == 0.2
    assert resistance.rolling_force_n.constant_value == 4.0


def test_csv_column_that_varies_gives_a_field(tmp_path: Path) -> None:
    path = tmp_path / "varying.csv"
    path.write_text("distance_m,elevation_m,drag_coefficient_kg_per_m\n0,0,0.18\n1000,0,0.20\n2000,0,0.18\n")
    resistance = load_scenario(flat_scenario(path, resistance={"rolling_force_n": 5.0})).resistance
    assert_allclose(resistance.drag_coefficient_kg_per_m([0.0, 1000.0, 2000.0]), [0.18, 0.20, 0.18])


@pytest.mark.parametrize(
    ("column", "key"),
    [
        ("drag_coefficient_kg_per_m", "resistance.drag_coefficient_kg_per_m"),
        ("drag_coefficient_kg_per_m", "resistance.cda_m2"),
        ("rolling_force_n", "resistance.rolling_force_n"),
        ("rolling_force_n", "resistance.crr"),
    ],
)
def test_csv_column_and_resistance_key_together_are_rejected(tmp_path: Path, column: str, key: str) -> None:
    path = flat_csv(tmp_path / "flat.csv", **{column: 1.0})
    resistance = {"drag_coefficient_kg_per_m": 0.189, "rolling_force_n": 5.0}
    resistance.pop(column)
    resistance[key.removeprefix("resistance.")] = 0.004 if key.endswith("crr") else 0.3
    with pytest.raises(InputError) as caught:
        load_scenario(flat_scenario(path, resistance=resistance))
    assert key in str(caught.value)
    assert f"{column} column" in str(caught.value)


def test_cda_crr_and_gravity(tmp_path: Path) -> None:
    scenario = paper({
        "rider": {"mass_kg": 80.0, "max_power_w": 906},
        "resistance": {"cda_m2": 0.3, "air_density_kg_per_m3": 1.2, "crr": 0.004, "gravity_mps2": 9.8},
    })
    problem = load_scenario(scenario)
    assert problem.resistance.drag_coefficient_kg_per_m.constant_value == pytest.approx(0.18)
    assert problem.resistance.rolling_force_n.constant_value == pytest.approx(0.004 * 80.0 * 9.8)
    assert problem.gravity_mps2 == 9.8


def test_earlier_objects_are_taken_again_for_the_same_sections_only() -> None:
    earlier = EarlierObjects()
    first = load_scenario(paper({"resistance": {"cda_m2": 0.3, "crr": 0.004}}), earlier)
    windy = load_scenario(paper({"resistance": {"cda_m2": 0.3, "crr": 0.004}, "wind.along_mps": 2.0}), earlier)
    assert windy.course is first.course
    assert windy.rider is first.rider
    assert windy.resistance is first.resistance
    assert windy.wind is not first.wind
    assert windy.wind.along_mps.constant_value == 2.0
    heavier = load_scenario(paper({"resistance": {"cda_m2": 0.3, "crr": 0.004}, "rider.weight_n": 800}), earlier)
    assert heavier.course is first.course
    assert heavier.wind is first.wind
    assert heavier.rider is not first.rider
    assert heavier.resistance is not first.resistance
    fresh = load_scenario(paper({"resistance": {"cda_m2": 0.3, "crr": 0.004}, "rider.weight_n": 800}))
    assert heavier.resistance.rolling_force_n.constant_value == fresh.resistance.rolling_force_n.constant_value
    assert heavier.rider.mass_kg == fresh.rider.mass_kg
    cornering = load_scenario(paper({"rider.lateral_acceleration_mps2": 4.0}), earlier)
    assert cornering.course is not first.course
    with pytest.raises(InputError, match=r"rider\.weight_n"):
        load_scenario(paper({"rider.weight_n": -1.0}), earlier)


def test_earlier_objects_hold_the_ones_used_last(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(loader, "MAX_EARLIER_OBJECTS", 4)  # one scenario's course, rider, resistance and wind
    earlier = EarlierObjects()
    first = load_scenario(paper(), earlier)
    heavier = load_scenario(paper({"rider.weight_n": 800}), earlier)  # a rider and a resistance more: two dropped
    assert heavier.course is first.course
    assert heavier.wind is first.wind
    again = load_scenario(paper(), earlier)
    assert again.course is first.course  # used by the second scenario: kept
    assert again.rider is not first.rider  # the least recently used: dropped, built again
    assert again.rider.mass_kg == first.rider.mass_kg
    assert again.resistance is not first.resistance


def test_a_resistance_is_taken_again_only_on_a_course_of_the_same_sections(tmp_path: Path) -> None:
    earlier = EarlierObjects()
    light = flat_csv(tmp_path / "light.csv", drag_coefficient_kg_per_m=0.2)
    heavy = flat_csv(tmp_path / "heavy.csv", drag_coefficient_kg_per_m=0.3)
    on_light = load_scenario(flat_scenario(light, resistance={"rolling_force_n": 5.0}), earlier)
    on_heavy = load_scenario(flat_scenario(heavy, resistance={"rolling_force_n": 5.0}), earlier)
    assert on_heavy.resistance.drag_coefficient_kg_per_m.constant_value == 0.3  # its own course's column
    assert load_scenario(flat_scenario(light, resistance={"rolling_force_n": 5.0}), earlier).resistance is (
        on_light.resistance
    )


def test_cda_with_standard_air(tmp_path: Path) -> None:
    scenario = paper({"resistance.drag_coefficient_kg_per_m": DROP, "resistance.cda_m2": 0.3})
    drag = load_scenario(scenario).resistance.drag_coefficient_kg_per_m
    assert drag.constant_value == pytest.approx(0.5 * 1.225 * 0.3)


def test_builtin_parameters() -> None:
    fig2 = load_scenario(paper({"course.length_m": 4000, "course.hill_height_m": 40, "course.resolution_m": 50}))
    assert fig2.course.length_m == 4000.0
    assert_allclose(np.diff(fig2.course.distance_m), 50.0)
    assert fig2.course.elevation_m(2000.0) == pytest.approx(-40.0)
    fig4 = load_scenario(paper({"course": {"builtin": "maronski1994-fig4", "length_m": 2000, "start_heading_deg": 90}}))
    assert fig4.course.name == "maronski1994-fig4"
    assert fig4.course.length_m == 2000.0
    assert fig4.course.heading_deg is not None
    assert fig4.course.heading_deg(500.0) == pytest.approx(180.0)


def test_min_time_objective() -> None:
    problem = load_scenario(paper({"objective": {"kind": "min-time", "energy_j": 1.14e6}}))
    assert problem.objective == ov.Objective.min_time(1.14e6)


def test_relative_course_file_is_taken_from_the_scenario_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "data").mkdir()
    flat_csv(tmp_path / "data" / "flat.csv")
    scenario = tmp_path / "ride.toml"
    scenario.write_text(PAPER_TOML.replace('builtin = "maronski1994-fig2"', 'file = "data/flat.csv"'))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert load_scenario(scenario).course.name == "flat"
    with pytest.raises(InputError, match=r"course\.file"):
        load_scenario(paper({"course": {"file": "data/flat.csv"}}))
    monkeypatch.chdir(tmp_path)
    assert load_scenario(paper({"course": {"file": Path("data/flat.csv")}})).course.length_m == 2000.0


def test_csv_resolution(tmp_path: Path) -> None:
    path = flat_csv(tmp_path / "flat.csv")
    assert load_scenario(flat_scenario(path)).course.distance_m.size == 21
    assert load_scenario(flat_scenario(path, course__resolution_m=10)).course.distance_m.size == 201


def test_bad_csv_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.csv"
    path.write_text("distance_m,elevation_m\n0,0\n10,x\n")
    with pytest.raises(InputError, match=r"bad\.csv.*row 3, column elevation_m"):
        load_scenario(flat_scenario(path))


def test_scenario_file_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[rider\nmass_kg = 80\n")
    with pytest.raises(InputError, match=r"broken\.toml.*not valid TOML"):
        load_scenario(broken)


@pytest.mark.parametrize(
    ("changes", "key", "shown"),
    [
        ({"rides": {}}, "rides", "valid sections"),
        ({"course": 5}, "course", "5"),
        ({"course.surface": "gravel"}, "course.surface", "'gravel'"),
        ({"rider": DROP}, "rider", "required"),
        ({"boundary": DROP}, "boundary", "required"),
        ({"objective": DROP}, "objective", "required"),
        ({"course.builtin": "alpe-d-huez"}, "course.builtin", "'alpe-d-huez'"),
        ({"course.builtin": 2}, "course.builtin", "2"),
        ({"course.builtin": DROP}, "course", "maronski1994-fig2"),
        ({"course.file": "route.csv"}, "course.file", "'route.csv'"),
        ({"course.resolution_m": 0}, "course.resolution_m", "0"),
        ({"course.resolution_m": "10 m"}, "course.resolution_m", "'10 m'"),
        ({"course.length_m": -5}, "course.length_m", "-5"),
        ({"course.builtin": "maronski1994-fig4", "course.hill_height_m": 100}, "course.hill_height_m", "100"),
        ({"course.start_heading_deg": 90}, "course.start_heading_deg", "90"),
        ({"course": {"file": "route.gpx"}}, "course.file", "no such file"),
        ({"course": {"file": "route.fit"}}, "course.file", "no such file"),
        ({"course": {"file": "route.txt"}}, "course.file", ".csv"),
        ({"course": {"file": "missing.csv"}}, "course.file", "no such file"),
        ({"course": {"file": "missing.csv", "length_m": 100}}, "course.length_m", "100"),
        ({"rider.weight_n": "750"}, "rider.weight_n", "'750'"),
        ({"rider.weight_n": float("nan")}, "rider.weight_n", "nan"),
        ({"rider.weight_n": -750}, "rider.weight_n", "-750"),
        ({"rider.weight_n": DROP}, "rider.mass_kg", "required"),
        ({"rider.mass_kg": 76.0}, "rider.mass_kg", "76.0"),
        ({"rider.weight_n": DROP, "rider.mass_kg": 0}, "rider.mass_kg", "0"),
        ({"rider.max_power_w": True}, "rider.max_power_w", "True"),
        ({"rider.max_power_w": 0}, "rider.max_power_w", "0"),
        ({"rider.max_power_w": DROP}, "rider.max_power_w", "required"),
        ({"rider.critical_power_w": 300}, "rider.critical_power_w", "300"),
        ({"resistance.drag_coefficient_kg_per_m": 0}, "resistance.drag_coefficient_kg_per_m", "0"),
        ({"resistance.drag_coefficient_kg_per_m": DROP}, "resistance.drag_coefficient_kg_per_m", "required"),
        ({"resistance.cda_m2": 0.25}, "resistance.cda_m2", "0.25"),
        ({"resistance.air_density_kg_per_m3": 1.2}, "resistance.air_density_kg_per_m3", "1.2"),
        (
            {"resistance.drag_coefficient_kg_per_m": DROP, "resistance.cda_m2": -0.1},
            "resistance.cda_m2",
            "-0.1",
        ),
        (
            {
                "resistance.drag_coefficient_kg_per_m": DROP,
                "resistance.cda_m2": 0.25,
                "resistance.air_density_kg_per_m3": 3.0,
            },
            "resistance.air_density_kg_per_m3",
            "3.0",
        ),
        ({"resistance.rolling_force_n": -1}, "resistance.rolling_force_n", "-1"),
        ({"resistance.rolling_force_n": DROP}, "resistance.rolling_force_n", "required"),
        ({"resistance.crr": 0.004}, "resistance.crr", "0.004"),
        ({"resistance.rolling_force_n": DROP, "resistance.crr": 0.5}, "resistance.crr", "0.5"),
        ({"resistance.gravity_mps2": 0}, "resistance.gravity_mps2", "0"),
        ({"resistance.gravity_mps2": "9.81"}, "resistance.gravity_mps2", "'9.81'"),
        ({"boundary.start_speed_mps": DROP}, "boundary.start_speed_mps", "required"),
        ({"boundary.end_speed_mps": 0}, "boundary.end_speed_mps", "0"),
        ({"boundary.end_speed_mps": [15.0]}, "boundary.end_speed_mps", "[15.0]"),
        ({"boundary.min_speed_mps": 5.0}, "boundary.min_speed_mps", "5.0"),
        ({"objective.kind": "fastest"}, "objective.kind", "'fastest'"),
        ({"objective.kind": DROP}, "objective.kind", "required"),
        ({"objective.time_s": -3600}, "objective.time_s", "-3600"),
        ({"objective.time_s": DROP}, "objective.time_s", "required"),
        ({"objective.energy_j": 1e6}, "objective.energy_j", "min-time"),
        ({"objective.kind": "min-time"}, "objective.energy_j", "required"),
        ({"wind.speed_mps": 4.0}, "wind.from_deg", "required"),
        ({"wind.from_deg": 270}, "wind.speed_mps", "required"),
        ({"wind.along_mps": 2.0, "wind.speed_mps": 4.0}, "wind.along_mps", "2.0"),
        ({"wind.along_mps": "2"}, "wind.along_mps", "'2'"),
        ({"wind.along_mps": 100.0}, "wind.along_mps", "100.0"),
        ({"wind.speed_mps": -4.0, "wind.from_deg": 270}, "wind.speed_mps", "-4.0"),
        ({"wind.gusts_mps": 3.0}, "wind.gusts_mps", "along_mps"),
    ],
)
def test_bad_input_names_the_key(
    changes: dict[str, Any], key: str, shown: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # relative course files resolve here, where there are none
    with pytest.raises(InputError) as caught:
        load_scenario(paper(changes))
    message = str(caught.value)
    assert key in message
    assert shown in message


def test_gpx_course_file_is_read(tmp_path: Path) -> None:
    """A scenario may name a GPX course: a straight, gently rising 2 km track."""
    points = "".join(
        f'<trkpt lat="{46.0 + i * 1e-4:.6f}" lon="14.5"><ele>{300.0 + 0.01 * i * 11.1:.3f}</ele></trkpt>'
        for i in range(181)
    )
    (tmp_path / "route.gpx").write_text(
        '<?xml version="1.0"?><gpx version="1.1" creator="test" xmlns="http://www.topografix.com/GPX/1/1">'
        f"<trk><trkseg>{points}</trkseg></trk></gpx>"
    )
    route = str(tmp_path / "route.gpx")
    problem = load_scenario(paper({"course": {"file": route, "resolution_m": 20.0}, "objective.time_s": 240.0}))
    assert problem.course.length_m == pytest.approx(2001.0, rel=0.01)
    assert problem.course.heading_deg is not None
