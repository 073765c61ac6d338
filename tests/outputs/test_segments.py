"""Segments a rider can follow, the terminal table, and the headline figures (normalised power)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from rich.console import Console

from optivelo import InputError
from optivelo.outputs.segments import (
    DEFAULT_MIN_DURATION_S,
    DEFAULT_POWER_TOLERANCE_W,
    SEGMENT_COLUMNS,
    distance_bounds,
    format_clock,
    format_segments,
    headline,
    normalised_power_w,
    power_each_second_w,
    print_segments,
    segments_frame,
    steady_bounds,
)


@pytest.fixture(scope="module")
def per_km(fig3_plan):
    return segments_frame(fig3_plan)


@pytest.fixture(scope="module")
def steady(fig3_plan):
    return segments_frame(fig3_plan, by="steady")


def _covers_the_course_in_time(plan, frame):
    assert list(frame.columns) == list(SEGMENT_COLUMNS)
    assert frame["start_m"].iloc[0] == plan.profile["distance_m"][0]
    assert frame["end_m"].iloc[-1] == plan.profile["distance_m"][-1]
    assert_allclose(frame["start_m"].iloc[1:].to_numpy(), frame["end_m"].iloc[:-1].to_numpy(), rtol=0, atol=0)
    assert frame["length_m"].sum() == pytest.approx(plan.problem.course.length_m, rel=1e-12)
    assert frame["split_s"].sum() == pytest.approx(plan.time_s, rel=1e-12)
    assert frame["elapsed_s"].iloc[-1] == pytest.approx(plan.time_s, rel=1e-12)
    assert_allclose(frame["elapsed_s"], np.cumsum(frame["split_s"]), rtol=1e-12)
    assert frame["energy_j"].sum() == pytest.approx(plan.energy_j, rel=1e-12)
    assert_allclose(frame["power_w"] * frame["split_s"], frame["energy_j"], rtol=1e-12)
    assert_allclose(frame["speed_mps"] * frame["split_s"], frame["length_m"], rtol=1e-12)
    assert np.all(frame["power_min_w"] <= frame["power_w"] + 1e-9)
    assert np.all(frame["power_w"] <= frame["power_max_w"] + 1e-9)
    assert np.all(frame["speed_min_mps"] <= frame["speed_mps"] + 1e-9)
    assert np.all(frame["speed_mps"] <= frame["speed_max_mps"] + 1e-9)
    assert frame["climb_m"].sum() == pytest.approx(plan.profile["elevation_m"][-1] - plan.profile["elevation_m"][0])
    assert frame["segment"].tolist() == list(range(1, len(frame) + 1))


def test_per_kilometre(fig3_plan, per_km):
    _covers_the_course_in_time(fig3_plan, per_km)
    assert len(per_km) == 40
    assert_allclose(per_km["length_m"], 1000.0, rtol=1e-12)
    # Kilometres 2-39 lie on the cruise arc: their speed is the cruise speed of eq. 19 in still air,
    # 2 d v^3 = lambda, from the plan's own multiplier; the paper (text after Fig. 3) says that it is
    # close to distance over time, 40 km/h, for long courses.
    cruise_mps = (fig3_plan.lagrange_multiplier / (2.0 * 0.189)) ** (1.0 / 3.0)
    assert_allclose(per_km["speed_mps"].iloc[1:-1], cruise_mps, rtol=1e-9)
    assert cruise_mps * 3.6 == pytest.approx(40.0, abs=0.05)
    # The route of Fig. 2 falls for 20 km, then climbs: the gradient changes sign halfway.
    assert np.all(per_km["grade"].iloc[:20] < 0.0)
    assert np.all(per_km["grade"].iloc[20:] > 0.0)


def test_chosen_length_keeps_the_remainder(fig3_plan):
    frame = segments_frame(fig3_plan, length_m=3000.0)
    _covers_the_course_in_time(fig3_plan, frame)
    assert len(frame) == 14
    assert frame["length_m"].iloc[-1] == pytest.approx(1000.0)


def test_distance_bounds_drop_a_rounding_remainder():
    assert distance_bounds(0.0, 2000.0 + 1e-9, 1000.0).tolist() == [0.0, 1000.0, 2000.0 + 1e-9]
    assert distance_bounds(0.0, 500.0, 1000.0).tolist() == [0.0, 500.0]


def test_steady_segments(fig3_plan, steady):
    _covers_the_course_in_time(fig3_plan, steady)
    phase_ends = {p.end_m for p in fig3_plan.phases}
    assert phase_ends <= set(steady["end_m"])  # no segment straddles a switch
    full_power = steady[steady["phase"] == "max-power"]
    assert len(full_power) == len(fig3_plan.phase("max-power"))  # one segment per full-power phase
    assert_allclose(full_power["power_w"], 906.0, rtol=1e-9)
    cruise = steady[steady["phase"] == "cruise"]
    # Every cruise segment holds its power within the band of +-10 W, and lasts at least 10 s
    # unless it ends its phase.
    assert np.all(cruise["power_max_w"] - cruise["power_min_w"] <= 2.0 * DEFAULT_POWER_TOLERANCE_W + 1e-9)
    short = cruise[cruise["split_s"] < DEFAULT_MIN_DURATION_S]
    assert set(short["end_m"]) <= phase_ends
    # Where the power changes slowly (the bottom and the top of the hill) the segments are long.
    assert cruise["length_m"].max() > 4000.0


def test_steady_bounds_by_power_speed_and_duration():
    time = np.arange(0.0, 41.0)
    # 20 s at 200 W then 20 s at 300 W at 10 m/s: one cut, at the jump.
    energy = np.concatenate([[0.0], np.cumsum(np.where(time[1:] <= 20.0, 200.0, 300.0))])
    assert steady_bounds(10.0 * time, time, energy, 10.0, 0.5, 10.0).tolist() == [0.0, 200.0, 400.0]
    # Constant power while the speed rises by 0.1 m/s each second: the speed band of +-0.48 m/s
    # cuts every 10 s, the shortest duration allowed.
    distance = np.concatenate([[0.0], np.cumsum(5.0 + 0.1 * np.arange(40))])
    cuts = steady_bounds(distance, time, 250.0 * time, 10.0, 0.48, 10.0)
    assert_allclose(np.interp(cuts, distance, time), [0.0, 10.0, 20.0, 30.0, 40.0])
    # A longer shortest duration wins over the band.
    cuts = steady_bounds(distance, time, 250.0 * time, 10.0, 0.48, 25.0)
    assert_allclose(np.interp(cuts, distance, time), [0.0, 25.0, 40.0])


@pytest.mark.parametrize(
    ("options", "field"),
    [
        ({"by": "hourly"}, "segments.by"),
        ({"length_m": 0.0}, "segments.length_m"),
        ({"length_m": float("nan")}, "segments.length_m"),
        ({"by": "steady", "power_tolerance_w": -1.0}, "segments.power_tolerance_w"),
        ({"by": "steady", "speed_tolerance_mps": 0.0}, "segments.speed_tolerance_mps"),
        ({"by": "steady", "min_duration_s": -1.0}, "segments.min_duration_s"),
    ],
)
def test_bad_options_name_the_option(fig3_plan, options, field):
    with pytest.raises(InputError) as error:
        segments_frame(fig3_plan, **options)
    assert error.value.field == field


def test_people_units(per_km):
    text = format_segments(per_km)
    first = text.iloc[0]
    assert list(text.columns) == [
        "#", "from [km]", "to [km]", "power [W]", "range [W]", "speed [km/h]", "grade [%]", "split", "elapsed", "phase",
    ]
    assert first["from [km]"] == "0.00"
    assert first["to [km]"] == "1.00"
    assert first["power [W]"] == f"{per_km['power_w'].iloc[0]:.0f}"
    assert text["elapsed"].iloc[-1] == "1:00:00"
    assert format_clock(59.5) == "0:01:00"
    assert format_clock(3725.0) == "1:02:05"


def test_print_segments(fig3_plan, steady):
    console = Console(record=True, width=100, color_system=None)
    print_segments(fig3_plan, steady, console=console)
    text = console.export_text()
    assert "pacing plan" in text
    assert "[km/h]" in text
    assert "normalised power" in text
    assert "max-power" in text
    assert text.count("cruise") == int((steady["phase"] == "cruise").sum())
    assert "…" not in text  # nothing cut off at a width of 100 columns


def test_print_segments_steady_by_default(fig3_plan, steady):
    console = Console(record=True, width=80, color_system=None)
    print_segments(fig3_plan, console=console)
    text = console.export_text()
    assert "39.83  40.00" in text  # the final sprint, at full power
    assert text.count("\n") > len(steady)
    assert "…" not in text  # fits 80 columns


def test_power_each_second():
    # 10.5 s: 4 s at 100 W, then 250 W; samples average over each second, the last over half a second.
    time = np.array([0.0, 4.0, 10.5])
    energy = np.array([0.0, 400.0, 400.0 + 6.5 * 250.0])
    power = power_each_second_w(time, energy)
    assert_allclose(power, [100.0] * 4 + [250.0] * 7)


def test_normalised_power_of_a_steady_ride_is_its_average():
    assert normalised_power_w([0.0, 3600.0], [0.0, 3600.0 * 250.0]) == pytest.approx(250.0)
    assert normalised_power_w([0.0, 10.0], [0.0, 2000.0]) == pytest.approx(200.0)  # shorter than the window


def test_normalised_power_of_a_step():
    # 60 s at 0 W, then 60 s at 400 W: of the 91 full 30 s windows, 31 lie wholly in the
    # second minute and 29 overlap it by k = 1..29 s.
    expected = 400.0 * ((sum((k / 30.0) ** 4 for k in range(1, 30)) + 31.0) / 91.0) ** 0.25
    assert normalised_power_w([0.0, 60.0, 120.0], [0.0, 0.0, 24000.0]) == pytest.approx(expected, rel=1e-12)


def test_headline(fig3_plan):
    figures = headline(fig3_plan)
    assert figures.time_s == fig3_plan.time_s
    assert figures.energy_j == fig3_plan.energy_j
    assert figures.average_power_w == pytest.approx(fig3_plan.energy_j / fig3_plan.time_s)
    assert figures.average_speed_mps * 3.6 == pytest.approx(40.0)
    assert figures.max_power_w == pytest.approx(906.0)
    # Holding the speed over the hill of Fig. 2 makes the power vary: NP above the average.
    assert figures.average_power_w < figures.normalised_power_w < figures.max_power_w
    assert figures.variability_index > 1.0
    labels = dict(figures.items())
    assert labels["time"] == "1:00:00.0"
    assert labels["average speed"] == "40.0 km/h"
    assert labels["distance"] == "40.00 km"
