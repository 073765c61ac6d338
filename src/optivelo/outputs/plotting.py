"""Figures of the paper: the admissible domain (Fig. 3), a plan, and cruise speeds on a track (Fig. 5).

Every function returns a :class:`matplotlib.figure.Figure` drawn on the Agg
canvas, never through :mod:`matplotlib.pyplot`: no window opens, no global
figure is registered, and nothing needs closing. Given a ``path``, the figure is
also written there as a PNG (parent directories are created). Axes show people's
units: distance in km, speed in km/h, power in W.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.projections.polar import PolarAxes
from matplotlib.ticker import FuncFormatter

from optivelo.arrays import FloatArray
from optivelo.errors import InputError
from optivelo.ride.arcs import BoundaryArc
from optivelo.ride.domain import AdmissibleDomain
from optivelo.ride.plan import Plan
from optivelo.units import format_duration, format_energy, format_speed

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "SWEEP_OUTPUT_UNITS",
    "CruiseCurve",
    "plot_conditions",
    "plot_cruise_speeds",
    "plot_domain",
    "plot_plan",
    "plot_sweep",
]


KMH_PER_MPS = 3.6
"""Kilometres per hour in one metre per second."""

PHASE_COLOURS = {
    "max-power": "tab:red",
    "cruise": "tab:green",
    "coast": "tab:blue",
    "brake": "tab:purple",
    "limit": "tab:gray",
}
"""Shade of each kind of phase in :func:`plot_plan`."""

_ARCS = (
    ("forward_full_power", "from A, full power (η = 1)", "tab:red", "-"),
    ("forward_coast", "from A, coasting (η = 0)", "tab:blue", "-"),
    ("backward_full_power", "from B, full power (η = 1)", "tab:red", "--"),
    ("backward_coast", "from B, coasting (η = 0)", "tab:blue", "--"),
)
"""Attribute of :class:`~optivelo.ride.domain.AdmissibleDomain`, legend label, colour and style of each border arc."""


class CruiseCurve(Protocol):
    """Cruise speeds around a track for one wind speed: what :func:`plot_cruise_speeds` draws."""

    @property
    def wind_speed_mps(self) -> float:
        """Wind speed [m/s]."""
        ...

    @property
    def delta_deg(self) -> FloatArray:
        """Angular position on the track ``delta`` [deg]."""
        ...

    @property
    def cruise_speed_mps(self) -> FloatArray:
        """Optimal cruise speed at each ``delta`` [m/s]."""
        ...


def plot_domain(
    domain: AdmissibleDomain,
    plan: Plan | None = None,
    ax: Axes | None = None,
    path: str | os.PathLike[str] | None = None,
) -> Figure:
    """Draw the admissible domain in the (x, v) plane with the optimal path: the paper's Fig. 3.

    The area between the lower and the upper border is shaded; the four border
    arcs (from A and from B at ``eta = 1`` and ``eta = 0``) and the floor
    ``v_min`` are drawn; the optimal path is drawn bold with its switching
    points marked.

    Parameters
    ----------
    domain : AdmissibleDomain
        The domain of the problem.
    plan : Plan, optional
        The optimal ride to draw in it.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; a new figure when omitted.
    path : str or path-like, optional
        Where to write the figure as a PNG.

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding the axes.
    """
    if ax is None:
        figure = _new_figure((9.0, 5.5))
        ax = figure.add_subplot()
    else:
        root = ax.get_figure(root=True)
        assert root is not None, "axes always belong to a figure"
        figure = root
    x_km = domain.distance_m / 1000.0
    upper = domain.upper_mps * KMH_PER_MPS
    lower = domain.lower_mps * KMH_PER_MPS
    ax.fill_between(x_km, lower, upper, where=upper >= lower, color="0.9", label="admissible domain")
    for attribute, label, colour, style in _ARCS:
        arc: BoundaryArc = getattr(domain, attribute)
        x = _arc_points(arc, domain.distance_m)
        ax.plot(x / 1000.0, arc.speed(x) * KMH_PER_MPS, color=colour, linestyle=style, linewidth=1.0, label=label)
    floor = domain.min_speed_mps * KMH_PER_MPS
    ax.axhline(floor, color="0.4", linestyle=":", linewidth=1.0, label=f"floor v_min = {floor:.0f} km/h")
    start_speed = float(domain.forward_full_power.speed(domain.forward_full_power.origin_m)[0]) * KMH_PER_MPS
    end_speed = float(domain.backward_full_power.speed(domain.backward_full_power.origin_m)[0]) * KMH_PER_MPS
    highest = [start_speed, end_speed, *upper[np.isfinite(upper)]]
    if plan is not None:
        distance = plan.profile["distance_m"]
        speed = plan.profile["speed_mps"]
        ax.plot(distance / 1000.0, speed * KMH_PER_MPS, color="black", linewidth=2.5, label="optimal path")
        switches = np.array([p.start_m for p in plan.phases[1:]])
        if switches.size:
            ax.plot(
                switches / 1000.0,
                np.interp(switches, distance, speed) * KMH_PER_MPS,
                "o",
                color="black",
                markerfacecolor="white",
                markersize=6,
                zorder=5,
                label="switching points",
            )
        highest.append(float(speed.max()) * KMH_PER_MPS)
    ax.annotate("A", (x_km[0], start_speed), xytext=(6, 0), textcoords="offset points", va="center", weight="bold")
    ax.annotate("B", (x_km[-1], end_speed), xytext=(-14, 0), textcoords="offset points", va="center", weight="bold")
    ax.set_xlim(x_km[0], x_km[-1])
    ax.set_ylim(0.0, 1.15 * max(highest))
    ax.set_xlabel("distance x [km]")
    ax.set_ylabel("speed v [km/h]")
    ax.set_title("Admissible domain and optimal path")
    ax.legend(loc="lower center", fontsize="small", ncol=3)
    _save(figure, path)
    return figure


def plot_plan(plan: Plan, path: str | os.PathLike[str] | None = None, domain: AdmissibleDomain | None = None) -> Figure:
    """Draw elevation, speed and power of a plan against distance, phases shaded; the admissible domain below if given.

    Parameters
    ----------
    plan : Plan
        The ride to draw.
    path : str or path-like, optional
        Where to write the figure as a PNG.
    domain : AdmissibleDomain, optional
        The problem's admissible domain, drawn in a fourth panel by :func:`plot_domain`.

    Returns
    -------
    matplotlib.figure.Figure
        The figure: elevation [m], speed [km/h] and power [W] against distance [km].
    """
    panels = 3 if domain is None else 4
    figure = _new_figure((9.0, 2.6 * panels + 0.6))
    axes = figure.subplots(panels, 1, sharex=True, squeeze=False)[:, 0]
    profile = plan.profile
    x_km = profile["distance_m"] / 1000.0
    speed = profile["speed_mps"]
    elevation_ax, speed_ax, power_ax = axes[:3]
    elevation_ax.plot(x_km, profile["elevation_m"], color="tab:brown")
    elevation_ax.set_ylabel("elevation h [m]")
    elevation_ax.ticklabel_format(axis="y", useOffset=False)
    if np.ptp(profile["elevation_m"]) < 2.0:  # a flat course: metres, not the rounding of its samples
        middle = float(np.mean(profile["elevation_m"]))
        elevation_ax.set_ylim(middle - 5.0, middle + 5.0)
    speed_ax.plot(x_km, speed * KMH_PER_MPS, color="black", linewidth=1.5)
    speed_ax.set_ylabel("speed v [km/h]")
    power_ax.plot(x_km, profile["power_w"], color="black", linewidth=1.0, label="power η N(v)")
    power_ax.plot(
        x_km,
        plan.problem.rider.max_power(speed),
        color="tab:red",
        linestyle="--",
        linewidth=1.0,
        label="maximal power N(v)",
    )
    power_ax.set_ylabel("power [W]")
    power_ax.legend(loc="upper right", fontsize="small")
    for ax in axes[:3]:
        _shade_phases(ax, plan)
    span = plan.problem.course.length_m
    for p in plan.phases:
        if p.end_m - p.start_m > 0.1 * span:
            speed_ax.text(
                (p.start_m + p.end_m) / 2000.0,
                0.03,
                p.kind,
                transform=speed_ax.get_xaxis_transform(),
                ha="center",
                va="bottom",
                fontsize="small",
            )
    kinds = list(dict.fromkeys(p.kind for p in plan.phases))
    elevation_ax.legend(
        handles=[Patch(color=PHASE_COLOURS[k], alpha=0.2, label=k) for k in kinds],
        loc="upper right",
        fontsize="small",
        title="phases",
        title_fontsize="small",
    )
    if domain is not None:
        plot_domain(domain, plan, ax=axes[3])
        axes[3].set_title("")
    for ax in axes[:-1]:
        ax.set_xlabel("")
    axes[-1].set_xlabel("distance x [km]")
    axes[-1].set_xlim(x_km[0], x_km[-1])
    figure.suptitle(
        f"{plan.problem.course.name}: {format_duration(plan.time_s)}, {format_energy(plan.energy_j)}, "
        f"average {format_speed(plan.average_speed_mps)}"
    )
    _save(figure, path)
    return figure


def plot_cruise_speeds(results: Sequence[CruiseCurve], path: str | os.PathLike[str] | None = None) -> Figure:
    """Draw the optimal cruise speed against the angular position on a track, one line per wind speed (Fig. 5).

    Parameters
    ----------
    results : sequence of CruiseCurve
        For each wind speed [m/s], the angular positions ``delta`` [deg] and
        the cruise speeds there [m/s].
    path : str or path-like, optional
        Where to write the figure as a PNG.

    Returns
    -------
    matplotlib.figure.Figure
        The figure: cruise speed [km/h] against ``delta`` [deg], with a legend of wind speeds.
    """
    figure = _new_figure((8.0, 5.0))
    ax = figure.add_subplot()
    for result in results:
        ax.plot(result.delta_deg, result.cruise_speed_mps * KMH_PER_MPS, label=f"V_w = {result.wind_speed_mps:g} m/s")
    ax.set_xlim(0.0, 360.0)
    ax.set_xticks(np.arange(0.0, 361.0, 45.0))
    ax.set_xlabel("angular position δ [deg]")
    ax.set_ylabel("optimal cruise speed v [km/h]")
    ax.set_title("Optimal cruise speed on a circular track")
    ax.grid(True, linewidth=0.5, alpha=0.5)
    if results:
        ax.legend(title="wind speed", fontsize="small")
    _save(figure, path)
    return figure


def _new_figure(size_in: tuple[float, float]) -> Figure:
    figure = Figure(figsize=size_in, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _save(figure: Figure, path: str | os.PathLike[str] | None) -> None:
    if path is not None:
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(target, dpi=150)


def _arc_points(arc: BoundaryArc, grid_m: FloatArray) -> FloatArray:
    """Return the grid points an arc covers plus its two ends [m], in increasing order."""
    return np.unique(np.concatenate([grid_m[arc.covers(grid_m)], [arc.origin_m, arc.stop_m]]))


def _shade_phases(ax: Axes, plan: Plan) -> None:
    for p in plan.phases:
        ax.axvspan(p.start_m / 1000.0, p.end_m / 1000.0, color=PHASE_COLOURS[p.kind], alpha=0.12, linewidth=0)


W_PRIME_BALANCE_KEY = "w_prime_balance_j"
"""Profile array of the W' balance [J], drawn by :func:`plot_conditions` when a plan has it."""


def plot_conditions(plan: Plan, path: str | os.PathLike[str] | None = None) -> Figure:
    """Draw the wind along the route and, when the profile has it, the W' balance, against distance.

    Parameters
    ----------
    plan : Plan
        The ride; its profile's ``wind_tail_mps`` and ``wind_cross_mps`` [m/s],
        and ``w_prime_balance_j`` [J] if present.
    path : str or path-like, optional
        Where to write the figure as a PNG.

    Returns
    -------
    matplotlib.figure.Figure
        The figure: tail and cross wind [km/h] against distance [km] when the
        plan has any wind (or has no W' balance either), and the W' balance [kJ]
        when the profile has it.
    """
    profile = plan.profile
    has_balance = W_PRIME_BALANCE_KEY in profile
    windy = bool(np.any(profile["wind_tail_mps"] != 0.0) or np.any(profile["wind_cross_mps"] != 0.0))
    panels = int(windy) + int(has_balance) or 1
    figure = _new_figure((9.0, 2.8 * panels + 0.6))
    axes = figure.subplots(panels, 1, sharex=True, squeeze=False)[:, 0]
    x_km = profile["distance_m"] / 1000.0
    if windy or not has_balance:
        wind_ax = axes[0]
        wind_ax.axhline(0.0, color="0.6", linewidth=0.8)
        wind_ax.plot(x_km, profile["wind_tail_mps"] * KMH_PER_MPS, color="tab:green", label="tail wind (+ assisting)")
        wind_ax.plot(
            x_km,
            profile["wind_cross_mps"] * KMH_PER_MPS,
            color="tab:orange",
            linestyle="--",
            label="cross wind (+ from the left)",
        )
        wind_ax.set_ylabel("wind [km/h]")
        wind_ax.set_title("Wind along the route")
        wind_ax.legend(loc="upper right", fontsize="small")
    if has_balance:
        balance_ax = axes[-1]
        balance_ax.plot(x_km, profile[W_PRIME_BALANCE_KEY] / 1000.0, color="tab:purple", label="W\u2032 balance")
        balance_ax.axhline(0.0, color="tab:red", linestyle=":", linewidth=1.0, label="exhausted")
        balance_ax.set_ylabel("W\u2032 balance [kJ]")
        balance_ax.legend(loc="upper right", fontsize="small")
    for ax in axes:
        _shade_phases(ax, plan)
        ax.set_xlabel("")
    axes[-1].set_xlabel("distance x [km]")
    axes[-1].set_xlim(x_km[0], x_km[-1])
    _save(figure, path)
    return figure


SWEEP_OUTPUT_UNITS: dict[str, tuple[str, float]] = {
    "time_s": ("time [h:mm:ss]", 1.0),
    "energy_j": ("energy [kJ]", 1.0e-3),
    "average_power_w": ("average power [W]", 1.0),
    "average_speed_mps": ("average speed [km/h]", KMH_PER_MPS),
    "lagrange_multiplier": ("Lagrange multiplier λ", 1.0),
}
"""Axis label and factor from SI of each result of a sweep; :func:`plot_sweep` draws other columns as they are."""

TAB10 = colormaps["tab10"]
VIRIDIS = colormaps["viridis"]


def plot_sweep(
    frame: pd.DataFrame,
    output: str = "time_s",
    inputs: Sequence[str] = ("wind.from_deg",),
    path: str | os.PathLike[str] | None = None,
) -> Figure:
    """Draw one result of a sweep against one or two of its varied inputs.

    With one input, a line of the result against it; with two, a line per value
    of the second. When the first input is a direction in degrees (its key ends
    in ``_deg``, e.g. ``wind.from_deg``) the plot is polar, on a compass: north
    at the top, east to the right; the line closes round the circle when the
    directions go all the way round. Failed variants (NaN results) leave gaps,
    counted in the title.

    Parameters
    ----------
    frame : pandas.DataFrame
        A table of :func:`optivelo.studies.sweep.sweep`: columns of the varied inputs
        (dotted keys), of the results and ``status``.
    output : str
        The column to draw, one of :data:`SWEEP_OUTPUT_UNITS` in people's units
        (``time_s`` [s] as h:mm:ss, ``energy_j`` [J] in kJ, ``average_speed_mps``
        [m/s] in km/h, ``average_power_w`` [W]), or any numeric column as it is.
    inputs : sequence of str
        One or two input columns; the first on the horizontal (or angular) axis.
    path : str or path-like, optional
        Where to write the figure as a PNG.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, with a legend of the second input's values if there is one.

    Raises
    ------
    InputError
        For a column not in the table, a non-numeric output, other than one or
        two inputs, or rows sharing the inputs' values (another input varies:
        select its rows first).
    """
    columns = list(inputs)
    _check_sweep_columns(frame, output, columns)
    first = columns[0]
    polar = first.endswith("_deg")
    figure = _new_figure((7.5, 6.5) if polar else (8.0, 5.0))
    ax = figure.add_subplot(projection="polar" if polar else None)
    label, factor = SWEEP_OUTPUT_UNITS.get(output, (output, 1.0))
    groups = list(frame.groupby(columns[1], sort=True, dropna=False)) if len(columns) == 2 else [(None, frame)]
    for (value, group), colour in zip(groups, _line_colours(len(groups)), strict=True):
        ordered = group.sort_values(first)
        x, y = ordered[first].to_numpy(), ordered[output].to_numpy(dtype=float) * factor
        if polar:
            x, y = _around_compass(x.astype(float), y)
        ax.plot(
            x,
            y,
            marker="o",
            markersize=3,
            linewidth=1.2,
            color=colour,
            label=None if value is None else _sweep_value(value),
        )
    if output == "time_s":
        ax.yaxis.set_major_formatter(_duration_formatter(frame[output].to_numpy(dtype=float)))
    if isinstance(ax, PolarAxes):
        _compass(ax, frame[output].to_numpy(dtype=float) * factor)
        ax.set_xlabel(first)
    else:
        ax.set_xlabel(first)
        ax.set_ylabel(label)
    ax.grid(True, linewidth=0.5, alpha=0.5)
    failed = int((frame["status"] != "ok").sum()) if "status" in frame.columns else 0
    ax.set_title(f"{label} against {first}" + (f" ({failed} of {len(frame)} variants failed: gaps)" if failed else ""))
    if len(columns) == 2:
        figure.legend(title=columns[1], loc="outside right upper", fontsize="small")
    _save(figure, path)
    return figure


def _check_sweep_columns(frame: pd.DataFrame, output: str, inputs: list[str]) -> None:
    """Check that the table has the output and the one or two inputs, and one row per value of the inputs."""
    if not 1 <= len(inputs) <= 2:
        raise InputError("inputs", f"give one or two varied inputs to draw against, got {inputs}")
    for field, column in [*(("inputs", c) for c in inputs), ("output", output)]:
        if column not in frame.columns:
            known = ", ".join(map(str, frame.columns))
            raise InputError(field, f"no column {column!r} in the sweep's table; its columns: {known}")
    if frame[output].dtype.kind not in "iuf":
        raise InputError("output", f"the column {output!r} is not numeric; give a result such as time_s or energy_j")
    if frame.duplicated(subset=inputs).any():
        raise InputError(
            "inputs",
            f"several rows share the same {' and '.join(inputs)}: another input varies too; select its rows first",
        )


def _around_compass(directions_deg: FloatArray, values: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Give the polar angles [rad] and values, the first point repeated after the last when the directions go round.

    The directions go round when the step from the last back to the first
    (through 360 deg) is no longer than the longest step between two of them.
    """
    steps = np.diff(directions_deg)
    if directions_deg.size > 2 and directions_deg[0] + 360.0 - directions_deg[-1] <= steps.max():
        directions_deg = np.append(directions_deg, directions_deg[0] + 360.0)
        values = np.append(values, values[0])
    return np.deg2rad(directions_deg), values


def _compass(ax: PolarAxes, values: FloatArray) -> None:
    """Turn polar axes into a compass (north up, clockwise), the radii spanning the values with a margin."""
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    finite = values[np.isfinite(values)]
    if finite.size:
        low, high = float(finite.min()), float(finite.max())
        margin = 0.15 * (high - low) or 0.05 * abs(high) or 1.0
        ax.set_ylim(low - margin, high + margin)


def _duration_formatter(times_s: FloatArray) -> FuncFormatter:
    """Label ticks of time [s] as h:mm:ss, with as many decimals of a second as the spread of the times needs."""
    finite = times_s[np.isfinite(times_s)]
    spread_s = float(finite.max() - finite.min()) if finite.size else 0.0
    decimals = 0 if spread_s >= 10.0 else 1 if spread_s >= 1.0 else 2

    def label(time_s: float, _position: int | None = None) -> str:
        minutes, seconds = divmod(round(time_s, decimals), 60.0)
        hours, minutes = divmod(int(minutes), 60)
        return f"{hours}:{minutes:02d}:{seconds:0{3 + decimals if decimals else 2}.{decimals}f}"

    return FuncFormatter(label)


def _line_colours(count: int) -> list[tuple[float, float, float, float]]:
    """Give a colour per line: of tab10 up to ten lines, else along viridis (ordered like the values)."""
    if count <= TAB10.N:
        return [TAB10(i) for i in range(count)]
    return [VIRIDIS(fraction) for fraction in np.linspace(0.0, 0.9, count)]


def _sweep_value(value: object) -> str:
    """Show an input's value in a legend: a float in short form."""
    return f"{value:g}" if isinstance(value, float) else str(value)
