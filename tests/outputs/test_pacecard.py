"""The pace card (no segment a rider cannot follow, targets as head units show them) and the FIT course."""

from __future__ import annotations

import argparse
import io
import json
import re
from pathlib import Path

import fitdecode
import numpy as np
import pytest

import optivelo as ov
from optivelo.commands import plan as plan_command
from optivelo.outputs.exports import fit_bytes
from optivelo.outputs.pacecard import (
    MIN_CARD_DURATION_S,
    MIN_CARD_LENGTH_M,
    format_pace_card,
    pace_card,
    pace_card_columns,
    pace_card_text,
)
from optivelo.outputs.segments import segments_frame
from optivelo.studies.examples import maronski1994_fig3_problem
from tests.io.test_corners import hairpin


@pytest.fixture(scope="module")
def fig3() -> ov.Plan:
    return ov.solve(maronski1994_fig3_problem(), "exact")


def messages(data: bytes | Path) -> list[fitdecode.FitDataMessage]:
    source = data if isinstance(data, Path) else io.BytesIO(data)
    with fitdecode.FitReader(source, check_crc=fitdecode.CrcCheck.RAISE) as reader:
        return [frame for frame in reader if isinstance(frame, fitdecode.FitDataMessage)]


def test_card_has_no_segment_under_the_minimum(fig3: ov.Plan) -> None:
    steady = segments_frame(fig3, by="steady")
    card = pace_card(fig3)
    assert (steady["length_m"].min() < MIN_CARD_LENGTH_M) or (steady["split_s"].min() < MIN_CARD_DURATION_S)
    assert card["length_m"].min() >= MIN_CARD_LENGTH_M
    assert card["split_s"].min() >= MIN_CARD_DURATION_S
    assert card["split_s"].sum() == pytest.approx(fig3.time_s, rel=1e-9)
    assert card["energy_j"].sum() == pytest.approx(fig3.energy_j, rel=1e-9)
    assert np.all(np.mod(card["target_power_w"], 5.0) == 0.0)
    assert np.all(np.mod(card["target_speed_kmh"], 0.5) == 0.0)


def test_the_card_without_pandas_is_the_card(fig3: ov.Plan) -> None:
    """The columns and the plain text ``optivelo plan`` prints are pandas' table and its ``to_string``."""
    columns = pace_card_columns(fig3)
    frame = pace_card(fig3)
    assert list(columns) == list(frame.columns)
    for name in frame.columns:
        assert list(columns[name]) == frame[name].tolist()
    for card in (columns, frame):
        assert pace_card_text(card) == format_pace_card(frame).to_string(index=False)


def test_card_text_has_no_negative_zero(fig3: ov.Plan) -> None:
    text = format_pace_card(pace_card(fig3))
    cells = [cell for column in text.columns for cell in text[column]]
    negative_zero = re.compile(r"(^|\s)-0(\.0*)?($|\s)")
    assert not any(negative_zero.search(cell) for cell in cells)
    assert any(cell.startswith("-0.") for cell in text["grade [%]"])  # a real small descent keeps its sign


def test_a_course_shorter_than_the_minimum_is_one_segment(fig3: ov.Plan) -> None:
    card = pace_card(fig3, min_length_m=1e6)
    assert len(card) == 1
    assert card["length_m"].iloc[0] == pytest.approx(fig3.problem.course.length_m)


def test_workout_steps_are_the_card(fig3: ov.Plan) -> None:
    card = pace_card(fig3)
    steps = [m for m in messages(fit_bytes(fig3, "workout", card)) if m.name == "workout_step"]
    assert len(steps) == len(card)
    for step, target in zip(steps, card["target_power_w"], strict=True):
        low, high = step.get_value("custom_target_power_low"), step.get_value("custom_target_power_high")
        assert (low + high) / 2 - 1000 == pytest.approx(target, abs=0.5)  # FIT: absolute watts + 1000


def test_plan_writes_a_fit_course_a_head_unit_takes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    course = hairpin(tmp_path / "hairpin.gpx")
    rider = tmp_path / "rider.toml"
    rider.write_text("[rider]\nmass_kg = 80\nmax_power_w = 900\n\n[resistance]\ncda_m2 = 0.3\ncrr = 0.004\n",
                     encoding="utf-8")  # fmt: skip
    parser = argparse.ArgumentParser(prog="optivelo")
    plan_command.add_parser(parser.add_subparsers())
    out = tmp_path / "course.fit"
    outputs = ["--fit-course", str(out), "--fit", str(tmp_path / "workout.fit"), "--json", str(tmp_path / "p.json")]
    args = parser.parse_args(["plan", str(course), "--rider", str(rider), "--time", "0:05:00", *outputs])
    args.command(args)
    printed = capsys.readouterr().out
    assert "pace card:" in printed
    decoded = messages(out)
    file_id = next(m for m in decoded if m.name == "file_id")
    assert file_id.get_value("type") == "course"
    records = [m for m in decoded if m.name == "record"]
    latitude = np.array([m.get_value("position_lat") for m in records], dtype=float) * 180.0 / 2**31
    assert np.all(np.abs(latitude - 46.0) < 0.01)
    times = [m.get_value("timestamp") for m in records]
    assert times == sorted(times)
    profile = json.loads((tmp_path / "p.json").read_text(encoding="utf-8"))
    assert (times[-1] - times[0]).total_seconds() == pytest.approx(profile["time_s"], abs=1.0)
    points = [m for m in decoded if m.name == "course_point"]
    assert len(points) >= 2
    assert all(len(str(p.get_value("name"))) <= 16 for p in points)
    assert [m.name for m in decoded].count("lap") == 1
