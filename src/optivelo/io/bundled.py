"""Example course files shipped with optivelo (see ``optivelo/data/SOURCES.md`` for their origin and licence)."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from optivelo.errors import InputError

__all__ = ["BUNDLED_COURSES", "bundled_course_path"]

BUNDLED_COURSES = {
    "korita-zbevnica.gpx": "GPS track in two parts (8.6 km and 6.3 km, 722-1051 m), raw GPS elevation, no timestamps",
    "4078723797.fit": "a 57.6 km road ride, Garmin Edge 1000 with barometric altimeter and power meter, 229-568 m",
}
"""The bundled files by name, with what they are."""


def bundled_course_path(name: str) -> Path:
    """The path of a bundled example file.

    Parameters
    ----------
    name : str
        A key of :data:`BUNDLED_COURSES`, with or without its suffix.

    Raises
    ------
    InputError
        For an unknown name, listing the bundled files.

    Examples
    --------
    >>> bundled_course_path("korita-zbevnica").name
    'korita-zbevnica.gpx'
    """
    matches = [file for file in BUNDLED_COURSES if name in (file, Path(file).stem)]
    if not matches:
        raise InputError("course", f"no bundled file {name!r}; bundled: {', '.join(BUNDLED_COURSES)}")
    return Path(str(files("optivelo").joinpath("data", matches[0])))
