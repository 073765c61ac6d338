"""A self-contained HTML report of a plan: headline figures, plots, segments, phases and inputs.

The page works offline: the style sheet is inline, the figures are embedded as
base64 PNG images, and it loads no script, font or image from anywhere. The
references are plain text.
"""

from __future__ import annotations

import base64
import html
import io
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from optivelo import __version__
from optivelo.errors import OptiveloError
from optivelo.model.fields import Field
from optivelo.outputs.plotting import W_PRIME_BALANCE_KEY, plot_conditions, plot_plan
from optivelo.outputs.segments import format_segments, headline, segments_frame
from optivelo.ride.domain import AdmissibleDomain, admissible_domain
from optivelo.ride.plan import Plan, write_atomically
from optivelo.units import format_duration, format_energy, format_speed

__all__ = ["input_rows", "report_html", "write_report"]

Rows = list[tuple[str, str, str]]
"""Group, quantity and value (people's units) of each input."""

REFERENCES = (
    "R. Maroński, On optimal velocity during cycling, Journal of Biomechanics 27(2), 205-213, 1994, "
    "doi:10.1016/0021-9290(94)90210-0.",
    "H. Allen and A. R. Coggan, Training and Racing with a Power Meter, 2nd ed., VeloPress, 2010 (normalised power).",
)
"""What the report cites, as plain text."""

FIGURE_DPI = 110
"""Resolution of the embedded figures [dots per inch]."""

_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 2rem auto; max-width: 70rem;
       padding: 0 1rem; color: #222; background: #fff; }
h1 { margin-bottom: 0.2rem; } h2 { margin-top: 2rem; border-bottom: 1px solid #ddd; padding-bottom: 0.2rem; }
.subtitle { color: #555; margin-top: 0; }
.cards { display: flex; flex-wrap: wrap; gap: 0.8rem; }
.card { border: 1px solid #ddd; border-radius: 0.4rem; padding: 0.6rem 1rem; min-width: 8rem; }
.card .label { color: #666; font-size: 0.85rem; } .card .value { font-size: 1.4rem; font-weight: 600; }
img { max-width: 100%; height: auto; }
table { border-collapse: collapse; font-size: 0.9rem; }
th, td { padding: 0.2rem 0.6rem; border-bottom: 1px solid #eee; text-align: right; }
th { background: #f4f4f4; } td:last-child, th:last-child { text-align: left; }
table.inputs td, table.inputs th { text-align: left; }
.note { color: #666; font-size: 0.85rem; }
"""


def report_html(plan: Plan, segments: pd.DataFrame | None = None, include_domain: bool = True) -> str:
    """The report of a plan as one HTML page.

    Parameters
    ----------
    plan : Plan
        The ride.
    segments : pandas.DataFrame, optional
        A table of :func:`~optivelo.outputs.segments.segments_frame`; steady segments when omitted.
    include_domain : bool
        Whether to draw the admissible domain below the plan (as costly to
        compute as a solve); it is left out where it cannot be built.

    Returns
    -------
    str
        The page.
    """
    frame = segments_frame(plan, by="steady") if segments is None else segments
    course = plan.problem.course
    domain = _domain(plan) if include_domain else None
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_text(course.name)}: pacing plan</title><style>{_STYLE}</style></head><body>",
        f"<h1>{_text(course.name)}: pacing plan</h1>",
        f'<p class="subtitle">{_text(_objective_text(plan))}</p>',
        _cards(headline(plan).items()),
        "<h2>The plan</h2>",
        _image(plot_plan(plan, domain=domain), "elevation, speed and power along the course"),
    ]
    if _has_conditions(plan):
        parts += ["<h2>Conditions</h2>", _image(plot_conditions(plan), "wind and W' balance along the course")]
    parts += [
        f'<h2>Segments</h2><p class="note">{len(frame)} segments; power is the average over each segment\'s '
        "time, range its lowest and highest over the plan's steps.</p>",
        format_segments(frame).to_html(index=False, border=0, classes="segments"),
        "<h2>Phases</h2>",
        _table(["phase", "from [km]", "to [km]", "length [m]"], _phase_rows(plan)),
        "<h2>Inputs</h2>",
        _table(["group", "quantity", "value"], input_rows(plan), css_class="inputs"),
        "<h2>Solver</h2>",
        _table(["quantity", "value"], _solver_rows(plan), css_class="inputs"),
        "<h2>References</h2><ol>",
        *(f"<li>{_text(reference)}</li>" for reference in REFERENCES),
        f'</ol><p class="note">Made by optivelo {_text(__version__)}.</p>',
        "</body></html>",
    ]
    return "\n".join(parts) + "\n"


def write_report(
    plan: Plan, path: str | os.PathLike[str], segments: pd.DataFrame | None = None, include_domain: bool = True
) -> Path:
    """Write the report of :func:`report_html` to ``path``, atomically; give the path."""
    return write_atomically(path, report_html(plan, segments, include_domain).encode("utf-8"))


def _domain(plan: Plan) -> AdmissibleDomain | None:
    try:
        return admissible_domain(plan.problem)
    except OptiveloError:
        return None


def _has_conditions(plan: Plan) -> bool:
    profile = plan.profile
    windy = bool(np.any(profile["wind_tail_mps"] != 0.0) or np.any(profile["wind_cross_mps"] != 0.0))
    return windy or W_PRIME_BALANCE_KEY in profile


def _text(value: object) -> str:
    return html.escape(str(value))


def _image(figure: Figure, description: str) -> str:
    """A figure as an ``<img>`` holding its PNG."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=FIGURE_DPI)
    encoded = base64.b64encode(buffer.getvalue()).decode("ascii")
    return f'<p><img alt="{_text(description)}" src="data:image/png;base64,{encoded}"></p>'


def _cards(items: Iterable[tuple[str, str]]) -> str:
    cards = "".join(
        f'<div class="card"><div class="label">{_text(label)}</div><div class="value">{_text(value)}</div></div>'
        for label, value in items
    )
    return f'<div class="cards">{cards}</div>'


def _table(header: list[str], rows: Iterable[Iterable[str]], css_class: str = "") -> str:
    head = "".join(f"<th>{_text(cell)}</th>" for cell in header)
    body = "".join("<tr>" + "".join(f"<td>{_text(cell)}</td>" for cell in row) + "</tr>" for row in rows)
    attribute = f' class="{css_class}"' if css_class else ""
    return f"<table{attribute}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _objective_text(plan: Plan) -> str:
    objective = plan.problem.objective
    length = f"{plan.problem.course.length_m / 1000.0:.2f} km"
    if objective.kind == "min-energy":
        return f"{length}: the least energy to ride it in {format_duration(objective.target)}"
    return f"{length}: the shortest time on an energy of {format_energy(objective.target)}"


def _phase_rows(plan: Plan) -> list[list[str]]:
    return [
        [p.kind, f"{p.start_m / 1000.0:.3f}", f"{p.end_m / 1000.0:.3f}", f"{p.end_m - p.start_m:.0f}"]
        for p in plan.phases
    ]


def _along(values: np.ndarray, unit: str, digits: int) -> str:
    """A quantity along the course: its value if constant, else its range."""
    low, high = float(np.min(values)), float(np.max(values))
    if np.isclose(low, high):
        return f"{low:.{digits}f} {unit}"
    return f"{low:.{digits}f} to {high:.{digits}f} {unit} along the course"


def input_rows(plan: Plan) -> Rows:
    """The inputs of a plan's problem in people's units: course, rider, resistance, wind, boundary, objective.

    Quantities that vary along the course are given by their range over the plan.
    """
    problem = plan.problem
    profile = plan.profile
    course = problem.course
    rider = problem.rider
    boundary = problem.boundary
    max_power = rider.max_power(profile["speed_mps"])
    return [
        ("course", "name", course.name),
        ("course", "length", f"{course.length_m / 1000.0:.3f} km"),
        ("course", "elevation", _along(profile["elevation_m"], "m", 0)),
        ("course", "heading", "unknown" if course.heading_deg is None else _heading_text(course.heading_deg)),
        ("rider", "mass (rider and bicycle)", f"{rider.mass_kg:.2f} kg"),
        ("rider", "maximal power N(v)", _along(max_power, "W", 0).replace("along the course", "at the plan's speeds")),
        ("resistance", "drag coefficient d", _along(profile["drag_coefficient_kg_per_m"], "kg/m", 4)),
        ("resistance", "rolling resistance F", _along(profile["rolling_force_n"], "N", 2)),
        ("resistance", "gravity g", f"{problem.gravity_mps2:.3f} m/s²"),
        ("wind", "wind", _wind_text(plan)),
        ("boundary", "start speed v_A", format_speed(boundary.start_speed_mps)),
        ("boundary", "finish speed v_B", format_speed(boundary.end_speed_mps)),
        ("boundary", "lowest speed v_min", format_speed(boundary.floor_mps)),
        _objective_row(plan),
    ]


def _objective_row(plan: Plan) -> tuple[str, str, str]:
    objective = plan.problem.objective
    if objective.kind == "min-energy":
        return ("objective", "least energy for the time", format_duration(objective.target))
    return ("objective", "shortest time for the energy", format_energy(objective.target))


def _heading_text(heading_deg: Field) -> str:
    if heading_deg.constant_value is not None:
        return f"{heading_deg.constant_value % 360.0:.0f}° (straight)"
    return "varies along the course"


def _wind_text(plan: Plan) -> str:
    wind = plan.problem.wind
    profile = plan.profile
    if wind.along_mps is not None:
        if np.all(profile["wind_tail_mps"] == 0.0):
            return "still air"
        return "along the route, + assisting: " + _along(profile["wind_tail_mps"] * 3.6, "km/h", 1)
    return (
        f"{format_speed(wind.speed_mps)} ({wind.speed_mps:.1f} m/s) from {wind.from_deg % 360.0:.0f}°; "
        f"tail component {_along(profile['wind_tail_mps'] * 3.6, 'km/h', 1)}"
    )


def _solver_rows(plan: Plan) -> list[tuple[str, str]]:
    multiplier = (
        f"{plan.lagrange_multiplier:.4g} W"
        if plan.problem.objective.kind == "min-energy"
        else f"{plan.lagrange_multiplier:.4g} s/J"
    )
    seconds = plan.solver.get("seconds", float("nan"))
    return [
        ("method", str(plan.solver.get("method", "?"))),
        ("solve time", f"{seconds * 1000.0:.1f} ms"),
        ("Lagrange multiplier", multiplier),
        ("re-simulation: time off by", f"{plan.verification.get('time_error_s', float('nan')):.1e} s"),
        ("re-simulation: energy off by", f"{plan.verification.get('energy_error_j', float('nan')):.1e} J"),
    ]
