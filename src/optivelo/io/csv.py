r"""Courses from CSV files: one row per point, one column per quantity, SI units in the names.

The header names the columns; ``distance_m`` and ``elevation_m`` are required,
the others of :data:`COURSE_COLUMNS` optional. Rows are counted as in a
spreadsheet: the header is row 1.

Examples
--------
>>> import pathlib, tempfile
>>> path = pathlib.Path(tempfile.mkdtemp()) / "flat.csv"
>>> _ = path.write_text("distance_m,elevation_m\n0,100\n500,100\n1000,100\n")
>>> course = read_course_csv(path)
>>> course.length_m, course.name
(1000.0, 'flat')
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from pathlib import Path

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.errors import InputError
from optivelo.model.course import Course
from optivelo.model.fields import Field

__all__ = ["COURSE_COLUMNS", "read_course_csv"]


REQUIRED_COLUMNS = ("distance_m", "elevation_m")
OPTIONAL_COLUMNS = ("heading_deg", "speed_limit_mps", "drag_coefficient_kg_per_m", "rolling_force_n")
COURSE_COLUMNS = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
"""The columns a course CSV file may have; the first two are required."""

_LOWER_BOUNDS = {
    "speed_limit_mps": (0.0, False, "a positive speed in m/s"),
    "drag_coefficient_kg_per_m": (0.0, False, "a positive drag coefficient in kg/m (the paper uses 0.189)"),
    "rolling_force_n": (0.0, True, "a force of at least 0 N"),
}
"""Per column: the lower bound, whether it is admissible itself, and what is valid."""


def read_course_csv(path: str | os.PathLike[str], resolution_m: float | None = None, name: str | None = None) -> Course:
    """Read a course from a CSV file.

    Parameters
    ----------
    path : str or path-like
        The CSV file: a header row naming columns of :data:`COURSE_COLUMNS`,
        then one row of numbers per point, distances strictly increasing.
    resolution_m : float, optional
        Step of a uniform grid to resample the course onto [m]; the file's own
        distances when omitted.
    name : str, optional
        Label of the course; the file name without its extension by default.

    Returns
    -------
    Course
        Elevation and heading interpolated (PCHIP) between the rows; the speed
        limit, if given, as :attr:`Course.speed_limit_mps`; every column but
        ``elevation_m`` also raw in :attr:`Course.columns`.

    Raises
    ------
    InputError
        Naming the file, and the row and column at fault.
    """
    file = Path(path)
    header, rows = _read_rows(file)
    columns = _parse_columns(file, header, rows)
    x = columns["distance_m"]
    extra = {key: values for key, values in columns.items() if key in OPTIONAL_COLUMNS}
    course = Course.from_samples(
        x,
        columns["elevation_m"],
        heading_deg=columns.get("heading_deg"),
        resolution_m=resolution_m,
        name=file.stem if name is None else name,
        columns=extra,
    )
    if "speed_limit_mps" in columns:
        course = dataclasses.replace(course, speed_limit_mps=Field.from_samples(x, columns["speed_limit_mps"]))
    return course


def _read_rows(file: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Read the header's column names and the non-blank data rows with their row numbers."""
    try:
        with file.open(newline="", encoding="utf-8-sig") as stream:
            reader = csv.reader(stream)
            lines = [(reader.line_num, row) for row in reader if any(cell.strip() for cell in row)]
    except FileNotFoundError:
        raise InputError(str(file), "no such file; give the path of a CSV course file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise InputError(str(file), f"cannot be read as a CSV file: {error}") from None
    if not lines:
        raise InputError(str(file), f"is empty; it needs a header row with at least {', '.join(REQUIRED_COLUMNS)}")
    (_, header), *rows = lines
    return [cell.strip() for cell in header], rows


def _parse_columns(file: Path, header: list[str], rows: list[tuple[int, list[str]]]) -> dict[str, FloatArray]:
    """Parse the columns into arrays of finite numbers, checked for physical sense."""
    _check_header(file, header)
    if len(rows) < 2:
        raise InputError(str(file), f"needs at least two rows of points below the header, has {len(rows)}")
    values = np.empty((len(rows), len(header)))
    for i, (number, row) in enumerate(rows):
        if len(row) != len(header):
            raise InputError(str(file), f"row {number} has {len(row)} cells, the header has {len(header)} columns")
        values[i] = [_number(file, number, column, cell) for column, cell in zip(header, row, strict=True)]
    columns = {column: values[:, j] for j, column in enumerate(header)}
    numbers = [number for number, _ in rows]
    _check_distances(file, numbers, columns["distance_m"])
    for column, (bound, inclusive, valid) in _LOWER_BOUNDS.items():
        if column in columns:
            _check_lower_bound(file, numbers, column, columns[column], bound, inclusive, valid)
    return columns


def _check_header(file: Path, header: list[str]) -> None:
    """Check that every column is known, none comes twice and the required ones are there."""
    for column in header:
        if column not in COURSE_COLUMNS:
            raise InputError(
                str(file), f"unknown column {column!r} in the header; valid columns: {', '.join(COURSE_COLUMNS)}"
            )
        if header.count(column) > 1:
            raise InputError(str(file), f"column {column!r} appears {header.count(column)} times in the header")
    for column in REQUIRED_COLUMNS:
        if column not in header:
            raise InputError(
                str(file), f"has no column {column!r}; the header must name at least {', '.join(REQUIRED_COLUMNS)}"
            )


def _number(file: Path, row: int, column: str, cell: str) -> float:
    """Parse one cell as a finite number."""
    text = cell.strip()
    try:
        value = float(text)
    except ValueError:
        raise InputError(str(file), f"row {row}, column {column}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InputError(str(file), f"row {row}, column {column}: {text!r} is not a finite number")
    return value


def _check_distances(file: Path, rows: list[int], distance_m: FloatArray) -> None:
    """Check that the distances increase strictly from row to row."""
    steps = np.diff(distance_m)
    if np.any(steps <= 0.0):
        i = int(np.argmax(steps <= 0.0))
        raise InputError(
            str(file),
            f"row {rows[i + 1]}, column distance_m: {distance_m[i + 1]:g} m does not exceed {distance_m[i]:g} m "
            f"of row {rows[i]}; distances must increase strictly",
        )


def _check_lower_bound(
    file: Path, rows: list[int], column: str, values: FloatArray, bound: float, inclusive: bool, valid: str
) -> None:
    """Check that a column's values are at least (``inclusive``) or above ``bound``."""
    bad = values < bound if inclusive else values <= bound
    if np.any(bad):
        i = int(np.argmax(bad))
        raise InputError(str(file), f"row {rows[i]}, column {column}: {values[i]:g} is not {valid}")
