"""Choices and defaults that the command line shows in its ``--help``.

They live here, in a module that imports nothing, so that ``optivelo --help`` and
``optivelo --version`` build the argument parser without importing the engines,
NumPy or SciPy (start-up in well under a second); the modules that use them import
them from here.
"""

from __future__ import annotations

__all__ = [
    "DEFAULT_DRIVETRAIN_EFFICIENCY",
    "DEFAULT_MAX_GAP_M",
    "DEFAULT_RESOLUTION_M",
    "DEFAULT_SERVE_MAX_SECONDS",
    "METHODS",
]

METHODS = ("exact", "collocation", "auto")
"""The engines :func:`optivelo.solve` runs."""

DEFAULT_MAX_GAP_M = 500.0
"""The longest gap between the parts of a GPS file joined by a straight line unless given [m]."""

DEFAULT_RESOLUTION_M = 10.0
"""Step of the course grid of a GPS file unless given [m]."""

DEFAULT_DRIVETRAIN_EFFICIENCY = 0.976
"""Efficiency of chain and gears between a crank power meter and the wheel [-] (Martin et al. 1998)."""

DEFAULT_SERVE_MAX_SECONDS = 120.0
"""Longest a solve of ``optivelo serve`` may run before it is cut off [s]."""
