"""Reading courses and rides from files: one reader per format."""

from optivelo.io.bundled import BUNDLED_COURSES, bundled_course_path
from optivelo.io.courses import (
    COURSE_SUFFIXES,
    ImportedCourse,
    course_from_track,
    import_course,
    read_course,
    read_track,
)
from optivelo.io.csv import COURSE_COLUMNS, read_course_csv
from optivelo.io.track import Track

__all__ = [
    "BUNDLED_COURSES",
    "COURSE_COLUMNS",
    "COURSE_SUFFIXES",
    "ImportedCourse",
    "Track",
    "bundled_course_path",
    "course_from_track",
    "import_course",
    "read_course",
    "read_course_csv",
    "read_track",
]
