"""The course: distance grid, profile ``h(x)``, heading and per-point inputs.

Built-in courses reproduce the paper's examples: the cosine route of Fig. 2 and
the flat circular track of Fig. 4.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.bounds import LENGTH_M, MAX_GRID_POINTS, RESOLUTION_M, check_grid_points
from optivelo.errors import InputError
from optivelo.model.fields import Field

__all__ = ["Course", "circular_track", "maronski1994_fig2"]



@dataclass(frozen=True)
class Course:
    """A route from A to B.

    Parameters
    ----------
    distance_m : ndarray
        Grid of distances from the start [m], strictly increasing, both ends
        included. The solvers report their profiles on it (plus switching points).
    elevation_m : Field
        Profile ``h(x)`` [m]; its derivative is the grade ``h'(x)`` (eq. 2a).
    heading_deg : Field or None
        Compass bearing of travel [deg] (0 = north, 90 = east), needed for a wind
        vector; ``None`` when unknown.
    name : str
        A label for summaries and plots.
    speed_limit_mps : Field or None
        Greatest admissible speed ``v_max(x)`` [m/s] (eq. 29), if any.
    columns : dict of str to ndarray
        Further per-point inputs read from a file, on the file's own distances
        (``"distance_m"`` key): e.g. ``drag_coefficient_kg_per_m``, ``rolling_force_n``.
    """

    distance_m: FloatArray
    elevation_m: Field
    heading_deg: Field | None = None
    name: str = "course"
    speed_limit_mps: Field | None = None
    columns: dict[str, FloatArray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        x = np.asarray(self.distance_m, dtype=float)
        if x.ndim != 1 or x.size < 2 or not np.all(np.isfinite(x)) or np.any(np.diff(x) <= 0.0):
            raise InputError("course.distance_m", "must be at least two finite, strictly increasing distances in m")
        if x.size > MAX_GRID_POINTS:
            raise InputError(
                "course.distance_m",
                f"has {x.size:,} grid points, more than the {MAX_GRID_POINTS:,} allowed; resample it onto a coarser "
                "grid (course.resolution_m, optivelo plan --resolution)",
            )
        LENGTH_M.check("course.length_m", float(x[-1] - x[0]))
        object.__setattr__(self, "distance_m", x)

    @property
    def start_m(self) -> float:
        """Distance at A [m]."""
        return float(self.distance_m[0])

    @property
    def end_m(self) -> float:
        """Distance at B [m]."""
        return float(self.distance_m[-1])

    @property
    def length_m(self) -> float:
        """Length of the course [m]."""
        return self.end_m - self.start_m

    def grade(self, distance_m: ArrayLike) -> FloatArray:
        """Slope ``h'(x)`` [-] (rise over distance)."""
        return self.elevation_m.derivative(distance_m)

    @classmethod
    def from_samples(
        cls,
        distance_m: ArrayLike,
        elevation_m: ArrayLike,
        heading_deg: ArrayLike | None = None,
        resolution_m: float | None = None,
        name: str = "course",
        columns: dict[str, FloatArray] | None = None,
    ) -> Course:
        """A course from samples of elevation (and heading) at given distances.

        Parameters
        ----------
        distance_m : array_like
            Distances [m], strictly increasing.
        elevation_m : array_like
            Elevations [m] at those distances.
        heading_deg : array_like, optional
            Compass bearings of travel [deg]; unwrapped before interpolation.
        resolution_m : float, optional
            Step of a uniform grid to resample onto [m]; the samples' own
            distances when omitted.
        name : str
            Label of the course.
        columns : dict, optional
            Further per-point inputs at the same distances (see :class:`Course`).
        """
        x = np.asarray(distance_m, dtype=float)
        h = np.asarray(elevation_m, dtype=float)
        if x.ndim != 1 or x.size < 2:
            raise InputError("course.distance_m", f"needs at least two points, got {x.size}")
        if not np.all(np.isfinite(x)):
            raise InputError("course.distance_m", "has values that are not finite numbers")
        LENGTH_M.check("course.length_m", float(x[-1] - x[0]))
        steps = np.diff(x)
        if np.any(steps <= 0.0):
            i = int(np.argmax(steps <= 0.0))
            raise InputError(
                "course.distance_m",
                f"must increase strictly: row {i + 2} has {x[i + 1]!r} m after {x[i]!r} m",
            )
        if h.shape != x.shape or not np.all(np.isfinite(h)):
            raise InputError("course.elevation_m", "needs one finite elevation in m for every distance")
        heading = None
        if heading_deg is not None:
            psi = np.asarray(heading_deg, dtype=float)
            if psi.shape != x.shape or not np.all(np.isfinite(psi)):
                raise InputError("course.heading_deg", "needs one finite compass bearing in degrees for every distance")
            heading = Field.from_samples(x, np.unwrap(psi, period=360.0))
        grid = x
        if resolution_m is not None:
            grid = uniform_grid(x[0], x[-1], resolution_m)
        stored = {"distance_m": x, **(columns or {})}
        return cls(grid, Field.from_samples(x, h), heading, name, columns=stored)


def uniform_grid(start_m: float, end_m: float, resolution_m: float) -> FloatArray:
    """A uniform grid from ``start_m`` to ``end_m`` [m] with steps of at most ``resolution_m`` [m].

    Raises
    ------
    InputError
        For a step outside :data:`~optivelo.bounds.RESOLUTION_M`, or a grid of more than
        :data:`~optivelo.bounds.MAX_GRID_POINTS` points (checked before allocating it).
    """
    RESOLUTION_M.check("course.resolution_m", resolution_m)
    return np.linspace(start_m, end_m, check_grid_points(end_m - start_m, resolution_m))


def maronski1994_fig2(length_m: float = 40_000.0, hill_height_m: float = 400.0, resolution_m: float = 10.0) -> Course:
    r"""The route of the paper's Fig. 2.

    .. math:: h(x) = \tfrac12 h_m \left(\cos\frac{2\pi x}{x_B} - 1\right)

    With ``h_m = 400 m`` over 40 km the steepest slope is under 1.8 degrees. The
    paper gives no heading; the route is taken as straight, heading north.

    Parameters
    ----------
    length_m : float
        ``x_B`` [m].
    hill_height_m : float
        ``h_m`` [m] (the depth of the valley).
    resolution_m : float
        Step of the grid [m].
    """
    if not np.isfinite(length_m) or length_m <= 0.0:
        raise InputError("course.length_m", f"must be a positive length in m, got {length_m!r}")
    k = 2.0 * np.pi / length_m
    amplitude = 0.5 * hill_height_m
    elevation = Field.from_function(
        lambda x: amplitude * (np.cos(k * x) - 1.0),
        lambda x: -amplitude * k * np.sin(k * x),
    )
    return Course(uniform_grid(0.0, length_m, resolution_m), elevation, Field.constant(0.0), "maronski1994-fig2")


def circular_track(lap_length_m: float = 4_000.0, resolution_m: float = 10.0, start_heading_deg: float = 0.0) -> Course:
    """A flat circular track ridden clockwise (the paper's Fig. 4).

    The rider starts at the angular position ``delta = 0`` heading
    ``start_heading_deg``; the heading grows by 360 degrees over a lap, so
    ``delta = 360 x / lap_length_m`` [deg].

    Parameters
    ----------
    lap_length_m : float
        Length of one lap [m]. The paper gives none; the cruise speeds hardly depend on it.
    resolution_m : float
        Step of the grid [m].
    start_heading_deg : float
        Heading at the start [deg].
    """
    if not np.isfinite(lap_length_m) or lap_length_m <= 0.0:
        raise InputError("course.length_m", f"must be a positive length in m, got {lap_length_m!r}")
    turn_deg_per_m = 360.0 / lap_length_m
    heading = Field.from_function(
        lambda x: start_heading_deg + turn_deg_per_m * x,
        lambda x: np.full(np.shape(x), turn_deg_per_m),
    )
    return Course(uniform_grid(0.0, lap_length_m, resolution_m), Field.constant(0.0), heading, "maronski1994-fig4")
