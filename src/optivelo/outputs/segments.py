r"""A plan cut into segments a rider can follow, and the plan's headline figures.

A segment is a stretch of the course with one set of targets: the average power
over its time (what a power meter shows as the lap's average), the average speed,
the gradient, the split time and the elapsed time at its end. Segments come
either every ``length_m`` (per kilometre by default) or where the targets are
*steady*:

* Where the plan rides at full power, coasts or brakes (phases ``max-power``,
  ``coast``, ``brake``) the instruction is the power setting itself
  (``eta = 1`` or ``0``), whatever the speed does: each such phase is one segment.
* Elsewhere (``cruise``, ``limit``) a segment is grown point by point along the
  plan and closed at the first point that would take its power out of a band of
  width ``2 * power_tolerance_w`` (every point within ``power_tolerance_w`` of the
  middle of the band; 10 W by default) or its speed out of a band of width
  ``2 * speed_tolerance_mps`` (1 km/h by default), provided it already lasts
  ``min_duration_s`` (10 s by default): a rider cannot follow shorter steps.
  Segments never straddle a phase switch; only a phase's last segment and a
  phase shorter than ``min_duration_s`` can be shorter.

The headline figures include the normalised power of Coggan [1]_: the power
resampled at 1 s, its 30 s rolling mean, the fourth root of the mean of the
fourth powers.

References
----------
.. [1] H. Allen and A. R. Coggan, *Training and Racing with a Power Meter*,
   2nd ed., VeloPress, Boulder, CO, 2010 (normalised power, first published by
   A. R. Coggan in 2003).

Examples
--------
>>> import optivelo
>>> from optivelo.studies.examples import maronski1994_fig3_problem
>>> plan = optivelo.solve(maronski1994_fig3_problem(), "exact")
>>> frame = segments_frame(plan)
>>> len(frame), round(float(frame["split_s"].sum()), 6) == round(plan.time_s, 6)
(40, True)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.errors import InputError
from optivelo.ride.plan import Plan
from optivelo.units import format_duration, format_energy, format_speed

if TYPE_CHECKING:  # pandas and rich wait until a table is built or printed
    import pandas as pd
    from rich.console import Console

__all__ = [
    "BANG_BANG_PHASES",
    "DEFAULT_MIN_DURATION_S",
    "DEFAULT_POWER_TOLERANCE_W",
    "DEFAULT_SEGMENT_LENGTH_M",
    "DEFAULT_SPEED_TOLERANCE_MPS",
    "NORMALISED_POWER_WINDOW_S",
    "SEGMENT_COLUMNS",
    "Headline",
    "distance_bounds",
    "format_clock",
    "format_segments",
    "headline",
    "normalised_power_w",
    "power_each_second_w",
    "print_segments",
    "segment_bounds",
    "segment_columns",
    "segments_frame",
    "segments_from_bounds",
    "steady_bounds",
    "step_means",
]

SegmentBy = Literal["distance", "steady"]

DEFAULT_SEGMENT_LENGTH_M = 1000.0
"""Length of a segment when cutting by distance [m]."""
DEFAULT_POWER_TOLERANCE_W = 10.0
"""Half-width of the power band of a steady segment [W]."""
DEFAULT_SPEED_TOLERANCE_MPS = 1.0 / 3.6
"""Half-width of the speed band of a steady segment, 1 km/h [m/s]."""
DEFAULT_MIN_DURATION_S = 10.0
"""Shortest steady segment, except at the end of a phase [s]."""
NORMALISED_POWER_WINDOW_S = 30
"""Window of the rolling mean of normalised power [s] (Coggan)."""
BANG_BANG_PHASES = frozenset({"max-power", "coast", "brake"})
"""Phases whose instruction is the power setting alone: one steady segment each."""

SEGMENT_COLUMNS = {
    "segment": "number of the segment, from 1",
    "start_m": "distance at the start [m]",
    "end_m": "distance at the end [m]",
    "length_m": "length [m]",
    "split_s": "time to ride it [s]",
    "elapsed_s": "time from the start of the course to its end [s]",
    "power_w": "target power: the average over its time [W]",
    "power_min_w": "lowest power in it, averaged over each step of the plan's grid [W]",
    "power_max_w": "highest power in it, averaged over each step of the plan's grid [W]",
    "speed_mps": "average speed, length over split time [m/s]",
    "speed_min_mps": "lowest speed [m/s]",
    "speed_max_mps": "highest speed [m/s]",
    "grade": "average gradient, rise over length [-]",
    "climb_m": "rise from start to end [m]",
    "energy_j": "the rider's external work in it [J]",
    "phase": "the kind of phase covering most of it",
}
"""Columns of :func:`segments_frame`, SI units in the names."""


def segments_frame(
    plan: Plan,
    by: SegmentBy = "distance",
    length_m: float = DEFAULT_SEGMENT_LENGTH_M,
    power_tolerance_w: float = DEFAULT_POWER_TOLERANCE_W,
    speed_tolerance_mps: float = DEFAULT_SPEED_TOLERANCE_MPS,
    min_duration_s: float = DEFAULT_MIN_DURATION_S,
) -> pd.DataFrame:
    """Cut a plan into segments with their targets.

    Parameters
    ----------
    plan : Plan
        The ride.
    by : {"distance", "steady"}
        Every ``length_m``, or where the targets are steady (see the module).
    length_m : float
        Length of a segment when ``by="distance"`` [m]; the last one holds the rest.
    power_tolerance_w : float
        Half-width of the power band of a steady segment [W].
    speed_tolerance_mps : float
        Half-width of the speed band of a steady segment [m/s].
    min_duration_s : float
        Shortest steady segment, except at the end of a phase [s].

    Returns
    -------
    pandas.DataFrame
        One row per segment, the columns of :data:`SEGMENT_COLUMNS`.

    Raises
    ------
    InputError
        For an unknown ``by`` or a non-positive length or tolerance.
    """
    bounds = segment_bounds(plan, by, length_m, power_tolerance_w, speed_tolerance_mps, min_duration_s)
    return segments_from_bounds(plan, bounds)


def segment_bounds(
    plan: Plan,
    by: SegmentBy = "distance",
    length_m: float = DEFAULT_SEGMENT_LENGTH_M,
    power_tolerance_w: float = DEFAULT_POWER_TOLERANCE_W,
    speed_tolerance_mps: float = DEFAULT_SPEED_TOLERANCE_MPS,
    min_duration_s: float = DEFAULT_MIN_DURATION_S,
) -> FloatArray:
    """The distances where segments start and end [m], both ends of the course included.

    The parameters are those of :func:`segments_frame`.
    """
    distance = plan.profile["distance_m"]
    if by == "distance":
        return distance_bounds(float(distance[0]), float(distance[-1]), length_m)
    if by == "steady":
        _check_positive("segments.power_tolerance_w", power_tolerance_w, "W")
        _check_positive("segments.speed_tolerance_mps", speed_tolerance_mps, "m/s")
        if not np.isfinite(min_duration_s) or min_duration_s < 0.0:
            raise InputError("segments.min_duration_s", f"must be a duration of at least 0 s, got {min_duration_s!r}")
        return _phase_by_phase_bounds(plan, power_tolerance_w, speed_tolerance_mps, min_duration_s)
    raise InputError("segments.by", f'must be "distance" or "steady", got {by!r}')


def _phase_by_phase_bounds(
    plan: Plan, power_tolerance_w: float, speed_tolerance_mps: float, min_duration_s: float
) -> FloatArray:
    """Steady bounds [m]: each bang-bang phase whole, the others cut by :func:`steady_bounds`."""
    profile = plan.profile
    distance = profile["distance_m"]
    pieces = [distance[:1]]
    for phase in plan.phases:
        first, last = np.searchsorted(distance, [phase.start_m, phase.end_m])
        inside = slice(int(first), int(min(last, distance.size - 1)) + 1)
        if phase.kind in BANG_BANG_PHASES:
            pieces.append(distance[inside][-1:])
        else:
            stretch = (distance[inside], profile["time_s"][inside], profile["energy_j"][inside])
            pieces.append(steady_bounds(*stretch, power_tolerance_w, speed_tolerance_mps, min_duration_s)[1:])
    return np.unique(np.concatenate(pieces))


def distance_bounds(start_m: float, end_m: float, length_m: float) -> FloatArray:
    """Cuts every ``length_m`` from ``start_m`` to ``end_m`` [m], both ends included.

    A remainder shorter than a millionth of ``length_m`` is not a segment of its own.

    Examples
    --------
    >>> distance_bounds(0.0, 2500.0, 1000.0).tolist()
    [0.0, 1000.0, 2000.0, 2500.0]
    """
    _check_positive("segments.length_m", length_m, "m")
    inner = start_m + length_m * np.arange(1, np.ceil((end_m - start_m) / length_m))
    inner = inner[inner < end_m - 1e-6 * length_m]
    return np.concatenate([[start_m], inner, [end_m]])


def steady_bounds(
    distance_m: ArrayLike,
    time_s: ArrayLike,
    energy_j: ArrayLike,
    power_tolerance_w: float,
    speed_tolerance_mps: float,
    min_duration_s: float,
) -> FloatArray:
    """Cut a stretch of plan into steady pieces, greedily from its start (see the module).

    The power and the speed tested are their averages over each step between
    two points of the plan, which are unambiguous even where the power jumps.

    Parameters
    ----------
    distance_m, time_s, energy_j : array_like
        The plan at its points: distance [m], time [s], external work so far [J].
    power_tolerance_w : float
        Half-width of the power band [W].
    speed_tolerance_mps : float
        Half-width of the speed band [m/s].
    min_duration_s : float
        A piece is closed only once it lasts this long [s].

    Returns
    -------
    ndarray
        The distances of the cuts [m], both ends of the stretch included.

    Examples
    --------
    Power 100, 105, 150 and 152 W over four steps of 1 s at 10 m/s:

    >>> steady_bounds([0, 10, 20, 30, 40], [0, 1, 2, 3, 4], [0, 100, 205, 355, 507], 10.0, 1.0, 0.0).tolist()
    [0.0, 20.0, 40.0]
    """
    x = np.asarray(distance_m, dtype=float)
    if x.size < 2:
        return x
    t = np.asarray(time_s, dtype=float)
    step_power, step_speed = step_means(x, t, np.asarray(energy_j, dtype=float))
    p, v = step_power.tolist(), step_speed.tolist()
    cuts = [0]
    power_low = power_high = p[0]
    speed_low = speed_high = v[0]
    for k in range(1, len(p)):
        power_low, power_high = min(power_low, p[k]), max(power_high, p[k])
        speed_low, speed_high = min(speed_low, v[k]), max(speed_high, v[k])
        outside = power_high - power_low > 2.0 * power_tolerance_w or speed_high - speed_low > 2.0 * speed_tolerance_mps
        if outside and t[k] - t[cuts[-1]] >= min_duration_s:
            cuts.append(k)
            power_low = power_high = p[k]
            speed_low = speed_high = v[k]
    return x[[*cuts, x.size - 1]]


def step_means(distance_m: FloatArray, time_s: FloatArray, energy_j: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Average power [W] and speed [m/s] over each step between two consecutive points of a plan."""
    duration = np.diff(time_s)
    return np.diff(energy_j) / duration, np.diff(distance_m) / duration


def segments_from_bounds(plan: Plan, bounds: FloatArray) -> pd.DataFrame:
    """The segments between consecutive ``bounds`` [m], both ends included, as a table of :data:`SEGMENT_COLUMNS`."""
    import pandas as pd

    return pd.DataFrame(segment_columns(plan, bounds))


def segment_columns(plan: Plan, bounds: FloatArray) -> dict[str, Any]:
    """The columns of :func:`segments_from_bounds` (arrays, and a list of str for ``phase``), without pandas."""
    profile = plan.profile
    x = profile["distance_m"]
    start, end = bounds[:-1], bounds[1:]
    time = np.interp(bounds, x, profile["time_s"])
    energy = np.interp(bounds, x, profile["energy_j"])
    elevation = np.interp(bounds, x, profile["elevation_m"])
    split = np.diff(time)
    step_power, _ = step_means(x, profile["time_s"], profile["energy_j"])
    power_low, power_high = _step_range(x, step_power, start, end)
    speed_low, speed_high = _point_range(x, profile["speed_mps"], start, end)
    return {
        "segment": np.arange(1, start.size + 1),
        "start_m": start,
        "end_m": end,
        "length_m": end - start,
        "split_s": split,
        "elapsed_s": time[1:],
        "power_w": np.diff(energy) / split,
        "power_min_w": power_low,
        "power_max_w": power_high,
        "speed_mps": (end - start) / split,
        "speed_min_mps": speed_low,
        "speed_max_mps": speed_high,
        "grade": np.diff(elevation) / (end - start),
        "climb_m": np.diff(elevation),
        "energy_j": np.diff(energy),
        "phase": [_main_phase(plan, a, b) for a, b in zip(start, end, strict=True)],
    }


def _step_range(
    distance_m: FloatArray, step_values: FloatArray, start_m: FloatArray, end_m: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Lowest and highest of per-step ``step_values`` over the steps that overlap each ``[start_m, end_m]``."""
    first = np.searchsorted(distance_m, start_m, side="right") - 1
    last = np.maximum(np.searchsorted(distance_m, end_m, side="left"), first + 1)
    low = np.array([step_values[a:b].min() for a, b in zip(first, last, strict=True)])
    high = np.array([step_values[a:b].max() for a, b in zip(first, last, strict=True)])
    return low, high


def _point_range(
    distance_m: FloatArray, values: FloatArray, start_m: FloatArray, end_m: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Lowest and highest of a continuous quantity on each ``[start_m, end_m]``, its interpolated ends included."""
    at_start = np.interp(start_m, distance_m, values)
    at_end = np.interp(end_m, distance_m, values)
    low, high = np.minimum(at_start, at_end), np.maximum(at_start, at_end)
    first = np.searchsorted(distance_m, start_m, side="left")
    last = np.searchsorted(distance_m, end_m, side="right")
    for i, (a, b) in enumerate(zip(first, last, strict=True)):
        if b > a:
            low[i] = min(low[i], values[a:b].min())
            high[i] = max(high[i], values[a:b].max())
    return low, high


def _main_phase(plan: Plan, start_m: float, end_m: float) -> str:
    """The kind of the phase that covers most of ``[start_m, end_m]``."""
    overlaps = [min(end_m, p.end_m) - max(start_m, p.start_m) for p in plan.phases]
    return plan.phases[int(np.argmax(overlaps))].kind


def _check_positive(field: str, value: float, unit: str) -> None:
    if not np.isfinite(value) or value <= 0.0:
        raise InputError(field, f"must be a positive number in {unit}, got {value!r}")


def format_segments(segments: pd.DataFrame) -> pd.DataFrame:
    """The segments in people's units, as text: km, W, km/h, %, h:mm:ss.

    Parameters
    ----------
    segments : pandas.DataFrame
        A table of :func:`segments_frame`.

    Returns
    -------
    pandas.DataFrame
        One column of strings per quantity a rider reads, the unit in its name.
    """
    import pandas as pd

    lows, highs = segments["power_min_w"], segments["power_max_w"]
    return pd.DataFrame(
        {
            "#": segments["segment"].astype(str),
            "from [km]": [f"{x / 1000.0:.2f}" for x in segments["start_m"]],
            "to [km]": [f"{x / 1000.0:.2f}" for x in segments["end_m"]],
            "power [W]": [f"{round(p) + 0:.0f}" for p in segments["power_w"]],
            "range [W]": [f"{round(low) + 0:.0f}-{round(high) + 0:.0f}" for low, high in zip(lows, highs, strict=True)],
            "speed [km/h]": [f"{v * 3.6:.1f}" for v in segments["speed_mps"]],
            "grade [%]": [f"{round(g * 100.0, 1) + 0.0:+.1f}" for g in segments["grade"]],
            "split": [format_clock(t) for t in segments["split_s"]],
            "elapsed": [format_clock(t) for t in segments["elapsed_s"]],
            "phase": segments["phase"].astype(str),
        }
    )


def format_clock(time_s: float) -> str:
    """A duration [s] as ``"h:mm:ss"``, to the nearest second.

    Examples
    --------
    >>> format_clock(3599.6), format_clock(75.2)
    ('1:00:00', '0:01:15')
    """
    if not np.isfinite(time_s):
        return str(time_s)
    hours, rest = divmod(round(time_s), 3600)
    minutes, seconds = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{seconds:02d}"


def print_segments(plan: Plan, segments: pd.DataFrame | None = None, console: Console | None = None) -> None:
    """Print the headline figures and the segment table in the terminal (people's units).

    Parameters
    ----------
    plan : Plan
        The ride.
    segments : pandas.DataFrame, optional
        A table of :func:`segments_frame`; steady segments (``by="steady"``) when omitted.
    console : rich.console.Console, optional
        Where to print; standard output when omitted.
    """
    from rich import box
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    frame = segments_frame(plan, by="steady") if segments is None else segments
    table = Table(
        title=Text(f"{plan.problem.course.name}: pacing plan"),
        caption=Text(headline(plan).one_line()),
        box=box.SIMPLE_HEAD,
        pad_edge=False,
        show_edge=False,
        collapse_padding=True,
    )
    text = format_segments(frame)
    for column in text.columns:
        header = Text(column.replace(" [", "\n["))
        table.add_column(header, justify="left" if column == "phase" else "right", no_wrap=True)
    for row in text.itertuples(index=False):
        table.add_row(*(Text(cell) for cell in row))
    (console or Console()).print(table)


@dataclass(frozen=True)
class Headline:
    """The figures a rider looks at first.

    Attributes
    ----------
    distance_m : float
        Length of the course [m].
    time_s : float
        Time from start to finish [s].
    energy_j : float
        The rider's external work [J].
    average_power_w : float
        Work over time [W].
    normalised_power_w : float
        Coggan's normalised power [W] (see :func:`normalised_power_w`).
    average_speed_mps : float
        Length over time [m/s].
    max_power_w : float
        Highest power of the plan [W].
    """

    distance_m: float
    time_s: float
    energy_j: float
    average_power_w: float
    normalised_power_w: float
    average_speed_mps: float
    max_power_w: float

    @property
    def variability_index(self) -> float:
        """Normalised over average power [-]: 1 for a perfectly even ride."""
        return self.normalised_power_w / self.average_power_w

    def items(self) -> list[tuple[str, str]]:
        """Label and value of each figure in people's units (km, h:mm:ss, kJ, W, km/h)."""
        return [
            ("distance", f"{self.distance_m / 1000.0:.2f} km"),
            ("time", format_duration(self.time_s)),
            ("average speed", format_speed(self.average_speed_mps)),
            ("energy", format_energy(self.energy_j)),
            ("average power", f"{self.average_power_w:.0f} W"),
            ("normalised power", f"{self.normalised_power_w:.0f} W"),
            ("variability index", f"{self.variability_index:.2f}"),
            ("highest power", f"{self.max_power_w:.0f} W"),
        ]

    def one_line(self) -> str:
        """The figures on one line."""
        return ", ".join(f"{label} {value}" for label, value in self.items())


def headline(plan: Plan) -> Headline:
    """The headline figures of a plan.

    Examples
    --------
    >>> import optivelo
    >>> from optivelo.studies.examples import maronski1994_fig3_problem
    >>> figures = headline(optivelo.solve(maronski1994_fig3_problem(), "exact"))
    >>> round(figures.average_power_w), round(figures.normalised_power_w)
    (318, 424)
    """
    profile = plan.profile
    return Headline(
        distance_m=plan.problem.course.length_m,
        time_s=plan.time_s,
        energy_j=plan.energy_j,
        average_power_w=plan.average_power_w,
        normalised_power_w=normalised_power_w(profile["time_s"], profile["energy_j"]),
        average_speed_mps=plan.average_speed_mps,
        max_power_w=float(profile["power_w"].max()),
    )


def power_each_second_w(time_s: ArrayLike, energy_j: ArrayLike) -> FloatArray:
    """The average power over each second of a ride [W], as a power meter records it.

    Parameters
    ----------
    time_s : array_like
        Time at the points of the plan [s], increasing.
    energy_j : array_like
        External work done by then [J].

    Returns
    -------
    ndarray
        The power over each whole second from the start [W]; the last sample
        also covers the remaining fraction of a second.
    """
    t = np.asarray(time_s, dtype=float)
    ticks = np.append(np.arange(t[0], t[-1] - 1e-6, 1.0), t[-1])
    return np.diff(np.interp(ticks, t, np.asarray(energy_j, dtype=float))) / np.diff(ticks)


def normalised_power_w(time_s: ArrayLike, energy_j: ArrayLike, window_s: int = NORMALISED_POWER_WINDOW_S) -> float:
    r"""Coggan's normalised power of a ride [W].

    .. math:: NP = \left(\overline{\bar P_{30}^{\,4}}\right)^{1/4}

    with :math:`\bar P_{30}` the rolling mean over ``window_s`` of the power
    resampled at 1 s (:func:`power_each_second_w`), over full windows only; a
    ride shorter than the window is one window.

    Parameters
    ----------
    time_s : array_like
        Time at the points of the plan [s], increasing.
    energy_j : array_like
        External work done by then [J].
    window_s : int
        Width of the rolling mean [s].

    Examples
    --------
    >>> round(normalised_power_w([0.0, 60.0, 120.0], [0.0, 0.0, 24000.0]), 1)
    318.4
    """
    power = power_each_second_w(time_s, energy_j)
    width = min(window_s, power.size)
    rolling = np.convolve(power, np.full(width, 1.0 / width), mode="valid")
    return float(np.mean(rolling**4) ** 0.25)
