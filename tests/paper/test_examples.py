"""The paper's two examples against what the paper says about them (Figs. 3 and 5)."""

import itertools
import json
import re

import numpy as np
import pytest
from matplotlib.figure import Figure

from optivelo.studies.examples import (
    EXAMPLES,
    FIG5_LAP_LENGTH_M,
    FIG5_WIND_SPEEDS_MPS,
    maronski1994_fig3_problem,
    maronski1994_fig5_problem,
)

KMH = 3.6
D = 0.189  # the paper's drag coefficient [kg/m]


@pytest.fixture(scope="module")
def fig3():
    return EXAMPLES["maronski1994-fig3"].run()


@pytest.fixture(scope="module")
def fig5():
    return EXAMPLES["maronski1994-fig5"].run()


def _inside(profile, phase):
    x = profile["distance_m"]
    return (x >= phase.start_m) & (x <= phase.end_m)


def test_the_registry_names_its_examples_and_documents_the_choices():
    assert set(EXAMPLES) == {"maronski1994-fig3", "maronski1994-fig5"}
    for name, example in EXAMPLES.items():
        assert example.name == name
    fig5_text = EXAMPLES["maronski1994-fig5"].description
    assert f"{FIG5_LAP_LENGTH_M / 1000.0:g} km" in fig5_text
    assert "the paper gives none" in fig5_text
    assert "not restate" in fig5_text
    assert "1, 2, 3, 4, 5 m/s" in fig5_text


def test_the_problems_carry_the_papers_data():
    fig3 = maronski1994_fig3_problem()
    assert fig3.rider.mass_kg * fig3.gravity_mps2 == pytest.approx(750.0)
    assert float(fig3.rider.max_power(11.0)) == 906.0
    assert fig3.resistance.drag_coefficient_kg_per_m.constant_value == D
    assert fig3.resistance.rolling_force_n.constant_value == 5.0
    assert fig3.course.length_m == 40_000.0
    assert fig3.boundary.start_speed_mps * KMH == pytest.approx(5.0)
    assert fig3.boundary.end_speed_mps * KMH == pytest.approx(55.0)
    assert fig3.boundary.floor_mps * KMH == pytest.approx(5.0)
    assert fig3.objective.kind == "min-energy"
    assert fig3.objective.time_s == 3600.0
    fig5 = maronski1994_fig5_problem(3.0)
    assert fig5.boundary.start_speed_mps == fig5.boundary.end_speed_mps == pytest.approx(40.0 / KMH)
    assert fig5.objective.time_s * 40.0 / KMH == pytest.approx(fig5.course.length_m)
    assert fig5.wind.speed_mps == 3.0
    assert np.ptp(fig5.course.elevation_m(fig5.course.distance_m)) == 0.0


# --- Fig. 3 -------------------------------------------------------------------------------------


def test_fig3_rides_40_km_in_one_hour_at_40_km_h(fig3):
    assert fig3.plan.time_s == pytest.approx(3600.0, rel=1e-6)
    assert round(fig3.plan.average_speed_mps * KMH, 1) == 40.0
    speed = fig3.plan.profile["speed_mps"]
    assert speed[0] * KMH == pytest.approx(5.0)
    assert speed[-1] * KMH == pytest.approx(55.0)


def test_fig3_has_three_phases_full_power_cruise_full_power(fig3):
    assert [p.kind for p in fig3.plan.phases] == ["max-power", "cruise", "max-power"]


def test_fig3_cruise_is_constant_and_close_to_distance_over_time(fig3):
    profile = fig3.plan.profile
    cruise = profile["speed_mps"][_inside(profile, fig3.plan.phases[1])]
    assert np.ptp(cruise) < 1e-6
    assert cruise.mean() * KMH == pytest.approx(40.0, abs=0.2)
    assert fig3.cruise_speed_mps == pytest.approx(cruise.mean())
    # Still air: the cruise condition (19) is 2 d v^3 = lambda.
    assert 2.0 * D * cruise.mean() ** 3 == pytest.approx(fig3.plan.lagrange_multiplier, rel=1e-6)


def test_fig3_end_arcs_are_tens_to_a_couple_of_hundred_metres(fig3):
    for arc in (fig3.plan.phases[0], fig3.plan.phases[-1]):
        assert 10.0 <= arc.end_m - arc.start_m <= 300.0


def test_fig3_summary_is_in_peoples_units(fig3):
    text = fig3.summary()
    assert "km/h" in text
    assert "kJ" in text
    assert re.search(r"\b1:00:00\.0\b", text)
    assert "max-power / cruise / max-power" in text


def test_fig3_json_is_the_plan(fig3, tmp_path):
    target = tmp_path / "out" / "fig3.json"
    fig3.to_json(target)
    data = json.loads(target.read_text())
    assert data["time_s"] == pytest.approx(3600.0, rel=1e-6)
    assert [p["kind"] for p in data["phases"]] == ["max-power", "cruise", "max-power"]
    assert len(data["profile"]["speed_mps"]) == len(data["profile"]["distance_m"])
    assert [p.name for p in target.parent.iterdir()] == ["fig3.json"]


def test_fig3_plot_is_the_admissible_domain_with_the_path(fig3, tmp_path):
    target = tmp_path / "fig3.png"
    figure = fig3.plot(target)
    assert isinstance(figure, Figure)
    (ax,) = figure.axes
    assert ax.get_xlabel() == "distance x [km]"
    assert ax.get_ylabel() == "speed v [km/h]"
    assert "optimal path" in [t.get_text() for t in ax.get_legend().get_texts()]
    assert target.stat().st_size > 0


# --- Fig. 5 -------------------------------------------------------------------------------------


def _independent_cruise_lhs(speed, tail, cross, d=D):
    """v^2 dD/dv with D = d |u| (v - w_t), |u| = sqrt((v - w_t)^2 + w_n^2)."""
    relative = speed - tail
    airspeed = np.sqrt(relative**2 + cross**2)
    return speed**2 * d * (airspeed + relative**2 / airspeed)


def test_fig5_has_one_run_per_wind_speed_each_one_lap_at_40_km_h(fig5):
    assert [run.wind_speed_mps for run in fig5.runs] == list(FIG5_WIND_SPEEDS_MPS)
    for run in fig5.runs:
        speed = run.plan.profile["speed_mps"]
        assert round(run.plan.average_speed_mps * KMH, 1) == 40.0
        assert speed[0] * KMH == pytest.approx(40.0)
        assert speed[-1] * KMH == pytest.approx(40.0)
        assert "cruise" in [p.kind for p in run.plan.phases]
        assert run.delta_deg[0] == 0.0
        assert run.delta_deg[-1] == pytest.approx(360.0)


def test_fig5_plan_cruise_satisfies_the_cruise_condition(fig5):
    for run in fig5.runs:
        profile = run.plan.profile
        (cruise,) = run.plan.phase("cruise")
        inside = _inside(profile, cruise)
        lhs = _independent_cruise_lhs(
            profile["speed_mps"][inside], profile["wind_tail_mps"][inside], profile["wind_cross_mps"][inside]
        )
        np.testing.assert_allclose(lhs, run.plan.lagrange_multiplier, rtol=1e-6)


def test_fig5_cruise_curve_satisfies_the_cruise_condition_all_round(fig5):
    # The wind blows from the start heading; the heading is the angular position delta.
    for run in fig5.runs:
        delta = np.radians(run.delta_deg)
        tail = -run.wind_speed_mps * np.cos(delta)
        cross = run.wind_speed_mps * np.sin(delta)
        lhs = _independent_cruise_lhs(run.cruise_speed_mps, tail, cross)
        np.testing.assert_allclose(lhs, run.plan.lagrange_multiplier, rtol=1e-9)


def test_fig5_cruise_speed_varies_slow_into_the_wind_fast_with_it(fig5):
    for run in fig5.runs:
        v = run.cruise_speed_mps
        assert np.ptp(v) * KMH > 1.0
        (low, low_at), (high, high_at) = run.lowest, run.highest
        assert low == v.min()
        assert high == v.max()
        assert min(low_at, 360.0 - low_at) < 1.0  # head wind at delta = 0 (= 360)
        assert high_at == pytest.approx(180.0, abs=1.0)  # tail wind at delta = 180
        at = {angle: v[np.argmin(np.abs(run.delta_deg - angle))] for angle in (0.0, 90.0, 180.0)}
        assert at[0.0] < at[90.0] < at[180.0]


def test_fig5_cruise_speed_is_symmetric_about_the_wind_axis(fig5):
    for run in fig5.runs:
        np.testing.assert_allclose(run.delta_deg[::-1], 360.0 - run.delta_deg, atol=1e-9)
        np.testing.assert_allclose(run.cruise_speed_mps, run.cruise_speed_mps[::-1], atol=1e-9)


def test_fig5_stronger_wind_gives_larger_variation(fig5):
    ranges = [np.ptp(run.cruise_speed_mps) for run in fig5.runs]
    assert all(a < b for a, b in itertools.pairwise(ranges))


def test_fig5_summary_reports_range_and_extremes_per_wind(fig5):
    text = fig5.summary()
    for run in fig5.runs:
        (low, low_at), (high, high_at) = run.lowest, run.highest
        assert f"wind {run.wind_speed_mps:g} m/s: cruise {low * KMH:.1f} km/h (delta {low_at:.0f} deg)" in text
        assert f"{high * KMH:.1f} km/h (delta {high_at:.0f} deg)" in text
    assert "0:06:00.0" in text
    assert "kJ" in text


def test_fig5_json_has_a_plan_and_the_cruise_speeds_per_wind(fig5, tmp_path):
    target = tmp_path / "deep" / "dir" / "fig5.json"
    fig5.to_json(target)
    data = json.loads(target.read_text())
    assert data["lap_length_m"] == FIG5_LAP_LENGTH_M
    assert [r["wind_speed_mps"] for r in data["runs"]] == list(FIG5_WIND_SPEEDS_MPS)
    for entry, run in zip(data["runs"], fig5.runs, strict=True):
        assert len(entry["delta_deg"]) == len(entry["cruise_speed_mps"]) == run.delta_deg.size
        assert entry["plan"]["time_s"] == pytest.approx(run.plan.time_s)
        assert entry["lowest"]["cruise_speed_mps"] == pytest.approx(run.lowest[0])
        assert entry["highest"]["delta_deg"] == pytest.approx(run.highest[1])
    assert [p.name for p in target.parent.iterdir()] == ["fig5.json"]


def test_fig5_plot_has_one_line_per_wind_speed(fig5, tmp_path):
    target = tmp_path / "fig5.png"
    figure = fig5.plot(target)
    (ax,) = figure.axes
    assert len(ax.get_lines()) == len(FIG5_WIND_SPEEDS_MPS)
    assert len(ax.get_legend().get_texts()) == len(FIG5_WIND_SPEEDS_MPS)
    assert ax.get_xlabel() == "angular position δ [deg]"
    assert "[km/h]" in ax.get_ylabel()
    assert target.read_bytes().startswith(b"\x89PNG")
