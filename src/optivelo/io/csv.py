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
from optivelo.bounds import DRAG_COEFFICIENT_KG_PER_M, ELEVATION_M, LENGTH_M, ROLLING_FORCE_N, SPEED_MPS, Bound
from optivelo.errors import InputError
from optivelo.model.course import Course
from optivelo.model.fields import Field

__all__ = ["COURSE_COLUMNS", "csv_course", "read_course_csv"]


REQUIRED_COLUMNS = ("distance_m", "elevation_m")
OPTIONAL_COLUMNS = ("heading_deg", "speed_limit_mps", "drag_coefficient_kg_per_m", "rolling_force_n")
COURSE_COLUMNS = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
"""The columns a course CSV file may have; the first two are required."""

_BOUNDS: dict[str, Bound] = {
    "elevation_m": ELEVATION_M,
    "speed_limit_mps": SPEED_MPS,
    "drag_coefficient_kg_per_m": DRAG_COEFFICIENT_KG_PER_M,
    "rolling_force_n": ROLLING_FORCE_N,
}
"""The range of each column that has one (:mod:`optivelo.bounds`)."""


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
    return csv_course(path, resolution_m, name)[0]


def csv_course(
    path: str | os.PathLike[str], resolution_m: float | None = None, name: str | None = None
) -> tuple[Course, tuple[str, ...]]:
    """Read a course from a CSV file (see :func:`read_course_csv`), with notes on what was done to it.

    Distances that do not start at 0 m are shifted to start there, and a note says so.
    """
    file = Path(path)
    header, rows = _read_rows(file)
    columns = _parse_columns(file, header, rows)
    notes = []
    if columns["distance_m"][0] != 0.0:
        notes.append(f"the file's distances start at {columns['distance_m'][0]:g} m; shifted to start at 0 m")
        columns["distance_m"] = columns["distance_m"] - columns["distance_m"][0]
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
    return course, tuple(notes)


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
    for column, bound in _BOUNDS.items():
        if column in columns:
            _check_bound(file, numbers, column, columns[column], bound)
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
    """Check that the distances increase strictly from row to row, over at most :data:`~optivelo.bounds.LENGTH_M`."""
    span = distance_m - distance_m[0]
    if np.any(span > LENGTH_M.high):
        i = int(np.argmax(span > LENGTH_M.high))
        raise InputError(
            str(file),
            f"row {rows[i]}, column distance_m: {distance_m[i]:g} m makes the course {span[i]:g} m long, "
            f"more than {LENGTH_M.describe()} ({LENGTH_M.what})",
        )
    steps = np.diff(distance_m)
    if np.any(steps <= 0.0):
        i = int(np.argmax(steps <= 0.0))
        raise InputError(
            str(file),
            f"row {rows[i + 1]}, column distance_m: {distance_m[i + 1]:g} m does not exceed {distance_m[i]:g} m "
            f"of row {rows[i]}; distances must increase strictly",
        )


def _check_bound(file: Path, rows: list[int], column: str, values: FloatArray, bound: Bound) -> None:
    """Check that a column's values lie within its bound, naming the first row outside."""
    low = values > bound.low if bound.low_open else values >= bound.low
    bad = ~(low & (values <= bound.high))
    if np.any(bad):
        i = int(np.argmax(bad))
        bound.check(str(file), float(values[i]), f"row {rows[i]}, column {column}: ")
