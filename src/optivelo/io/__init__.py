"""Reading courses and rides from files: one reader per format."""

from .csv import COURSE_COLUMNS, read_course_csv

__all__ = ["COURSE_COLUMNS", "read_course_csv"]
