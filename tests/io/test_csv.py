"""Reading courses from CSV files: columns, resampling, and errors that say where."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from optivelo import InputError
from optivelo.io import COURSE_COLUMNS, read_course_csv


def write(tmp_path: Path, text: str, name: str = "route.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_required_columns_only(tmp_path: Path) -> None:
    course = read_course_csv(write(tmp_path, "distance_m,elevation_m\n0,100\n500,110\n1000,100\n"))
    assert course.name == "route"
    assert_allclose(course.distance_m, [0.0, 500.0, 1000.0])
    assert_allclose(course.elevation_m([0.0, 500.0, 1000.0]), [100.0, 110.0, 100.0])
    assert course.heading_deg is None
    assert course.speed_limit_mps is None
    assert set(course.columns) == {"distance_m"}


def test_all_columns(tmp_path: Path) -> None:
    text = (
        "distance_m,elevation_m,heading_deg,speed_limit_mps,drag_coefficient_kg_per_m,rolling_force_n\n"
        "0,0,350,10,0.20,5\n"
        "100,1,10,12,0.18,5\n"
        "200,2,30,12,0.19,6\n"
    )
    course = read_course_csv(write(tmp_path, text), name="loop")
    assert course.name == "loop"
    assert set(course.columns) == set(COURSE_COLUMNS) - {"elevation_m"}
    assert_allclose(course.columns["drag_coefficient_kg_per_m"], [0.20, 0.18, 0.19])
    assert_allclose(course.columns["rolling_force_n"], [5.0, 5.0, 6.0])
    assert course.speed_limit_mps is not None
    assert_allclose(course.speed_limit_mps([0.0, 200.0]), [10.0, 12.0])
    assert course.heading_deg is not None
    # 350 -> 10 deg is a turn of 20 deg to the right, not 340 deg to the left.
    assert_allclose(course.heading_deg([0.0, 100.0, 200.0]) % 360.0, [350.0, 10.0, 30.0])


def test_resampling_keeps_the_file_points_in_the_columns(tmp_path: Path) -> None:
    course = read_course_csv(write(tmp_path, "distance_m,elevation_m\n0,0\n35,1\n100,0\n"), resolution_m=10.0)
    assert_allclose(np.diff(course.distance_m), 10.0)
    assert course.end_m == 100.0
    assert_allclose(course.columns["distance_m"], [0.0, 35.0, 100.0])


def test_tolerates_bom_spaces_and_blank_lines(tmp_path: Path) -> None:
    path = tmp_path / "route.csv"
    path.write_text(" distance_m , elevation_m\n\n0 , 5\n10, 6\n\n", encoding="utf-8-sig")
    course = read_course_csv(path)
    assert_allclose(course.elevation_m([0.0, 10.0]), [5.0, 6.0])


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_course_csv(tmp_path / "nowhere.csv")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        pytest.param("", ["empty", "distance_m", "elevation_m"], id="empty"),
        pytest.param("\n\n", ["empty"], id="blank"),
        pytest.param("distance_m\n0\n10\n", ["'elevation_m'"], id="missing-elevation"),
        pytest.param("elevation_m\n0\n10\n", ["'distance_m'"], id="missing-distance"),
        pytest.param(
            "distance_m,elevation_m,power_w\n0,0,1\n10,0,1\n",
            ["'power_w'", "valid columns", "heading_deg"],
            id="unknown",
        ),
        pytest.param("distance_m,elevation_m,distance_m\n0,0,0\n10,0,10\n", ["'distance_m'", "2 times"], id="twice"),
        pytest.param("distance_m,elevation_m\n0,0\n10,abc\n", ["row 3", "elevation_m", "'abc'"], id="non-numeric"),
        pytest.param("distance_m,elevation_m\n0,0\n10,\n", ["row 3", "elevation_m", "''"], id="empty-cell"),
        pytest.param("distance_m,elevation_m\n0,nan\n10,0\n", ["row 2", "elevation_m", "'nan'"], id="nan"),
        pytest.param("distance_m,elevation_m\n0,0\ninf,0\n", ["row 3", "distance_m", "'inf'"], id="inf"),
        pytest.param("distance_m,elevation_m\n0,0\n10,0,3\n", ["row 3", "3 cells"], id="ragged"),
        pytest.param("distance_m,elevation_m\n0,0\n20,0\n10,0\n", ["row 4", "distance_m", "increase"], id="decreasing"),
        pytest.param("distance_m,elevation_m\n0,0\n10,0\n10,1\n", ["row 4", "distance_m"], id="repeated"),
        pytest.param("distance_m,elevation_m\n0,0\n", ["at least two", "has 1"], id="one-row"),
        pytest.param("distance_m,elevation_m\n", ["at least two", "has 0"], id="header-only"),
        pytest.param(
            "distance_m,elevation_m,drag_coefficient_kg_per_m\n0,0,0.2\n10,0,-0.1\n",
            ["row 3", "drag_coefficient_kg_per_m", "-0.1", "above 0"],
            id="negative-drag",
        ),
        pytest.param(
            "distance_m,elevation_m,rolling_force_n\n0,0,-1\n10,0,5\n", ["row 2", "rolling_force_n", "-1"], id="rolling"
        ),
        pytest.param(
            "distance_m,elevation_m,speed_limit_mps\n0,0,10\n10,0,0\n", ["row 3", "speed_limit_mps", "0"], id="limit"
        ),
    ],
)
def test_bad_file(tmp_path: Path, text: str, expected: list[str]) -> None:
    path = write(tmp_path, text)
    with pytest.raises(InputError) as caught:
        read_course_csv(path)
    message = str(caught.value)
    assert str(path) in message
    for part in expected:
        assert part in message
