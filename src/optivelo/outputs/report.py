"""A self-contained HTML report of a plan: headline figures, a map, the pace card, plots, phases and inputs.

The page works offline: the style sheet is inline, the map is inline SVG
(:mod:`optivelo.outputs.routemap`), the figures are embedded as base64 PNG
images, and it loads no script, font or image from anywhere. The references are
plain text.

It is written for a rider or a coach: the headline figures are those of the
problem solved (the time asked for, or the energy, or the fastest ride with a
free finish; CP, W' and the W' left at the finish for a critical-power rider),
the inputs are shown as the user gave them (CdA, Crr and the air density, or
the paper's ``d`` and ``F``), a panel is drawn only when it carries information
(no wind panel in still air), and the admissible domain of the paper's method
is left to an appendix.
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
from optivelo.outputs.pacecard import format_pace_card, pace_card
from optivelo.outputs.plotting import W_PRIME_BALANCE_KEY, plot_conditions, plot_domain, plot_plan
from optivelo.outputs.routemap import route_map_svg
from optivelo.outputs.segments import format_segments, headline
from optivelo.ride.domain import AdmissibleDomain, admissible_domain
from optivelo.ride.plan import Plan, write_atomically
from optivelo.units import format_duration, format_energy, format_speed

__all__ = ["input_rows", "is_windy", "report_html", "write_report"]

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
.map svg { max-width: 100%; height: auto; border: 1px solid #ddd; border-radius: 0.4rem; }
"""


def report_html(plan: Plan, segments: pd.DataFrame | None = None, include_domain: bool = True) -> str:
    """The report of a plan as one HTML page.

    Parameters
    ----------
    plan : Plan
        The ride.
    segments : pandas.DataFrame, optional
        The pace card (:func:`~optivelo.outputs.pacecard.pace_card`, its default),
        or a table of :func:`~optivelo.outputs.segments.segments_frame`.
    include_domain : bool
        Whether to draw the admissible domain in an appendix (as costly to
        compute as a solve); it is left out where it cannot be built.

    Returns
    -------
    str
        The page.
    """
    frame = pace_card(plan) if segments is None else segments
    course = plan.problem.course
    domain = _domain(plan) if include_domain else None
    is_card = "target_power_w" in frame.columns
    table = format_pace_card(frame) if is_card else format_segments(frame)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_text(course.name)}: pacing plan</title><style>{_STYLE}</style></head><body>",
        f"<h1>{_text(course.name)}: pacing plan</h1>",
        f'<p class="subtitle">{_text(_objective_text(plan))}</p>',
        _cards(headline(plan).items() + _rider_cards(plan)),
        *_map(plan, frame),
        f'<h2>{"Pace card" if is_card else "Segments"}</h2><p class="note">{len(frame)} segments; '
        + (_CARD_NOTE if is_card else _SEGMENT_NOTE)
        + "</p>",
        table.to_html(index=False, border=0, classes="segments"),
        "<h2>The plan</h2>",
        _image(plot_plan(plan), "elevation, speed and power along the course"),
    ]
    if _has_conditions(plan):
        parts += ["<h2>Conditions</h2>", _image(plot_conditions(plan), "wind and W' balance along the course")]
    parts += [
        *pacing_block(plan),
        "<h2>Phases</h2>",
        _table(["phase", "from [km]", "to [km]", "length [m]"], _phase_rows(plan)),
        "<h2>Inputs</h2>",
        _table(["group", "quantity", "value"], input_rows(plan), css_class="inputs"),
        "<h2>Solver</h2>",
        _table(["quantity", "value"], _solver_rows(plan), css_class="inputs"),
        *_appendix(plan, domain),
        "<h2>References</h2><ol>",
        *(f"<li>{_text(reference)}</li>" for reference in REFERENCES),
        f'</ol><p class="note">Made by optivelo {_text(__version__)}.</p>',
        "</body></html>",
    ]
    return "\n".join(parts) + "\n"


_CARD_NOTE = (
    "no segment is shorter than 200 m or 20 s; power is the target (the segment's average over its time) "
    "to 5 W, range its lowest and highest over the plan's steps, speed to 0.5 km/h."
)
_SEGMENT_NOTE = "power is the average over each segment's time, range its lowest and highest over the plan's steps."


def _rider_cards(plan: Plan) -> list[tuple[str, str]]:
    """CP, W' and the W' left at the finish for a critical-power rider; the free finish's speed."""
    rider = plan.problem.rider
    cards = []
    if rider.critical_power_w is not None and rider.w_prime_j is not None:
        cards += [("critical power CP", f"{rider.critical_power_w:.0f} W"), ("W'", format_energy(rider.w_prime_j))]
        if W_PRIME_BALANCE_KEY in plan.profile:
            cards.append(("W' left at the finish", format_energy(float(plan.profile[W_PRIME_BALANCE_KEY][-1]))))
    if plan.problem.objective.free_end_speed:
        cards.append(("finish (free)", format_speed(float(plan.profile["speed_mps"][-1]))))
    return cards


def _map(plan: Plan, segments: pd.DataFrame) -> list[str]:
    """The map section: the route coloured by each segment's target power; nothing without positions."""
    course = plan.problem.course
    columns = course.columns
    if "latitude_deg" not in columns or "longitude_deg" not in columns:
        return []
    x = plan.profile["distance_m"]
    latitude = np.interp(x, columns["distance_m"], columns["latitude_deg"])
    longitude = np.interp(x, columns["distance_m"], columns["longitude_deg"])
    key = "target_power_w" if "target_power_w" in segments.columns else "power_w"
    which = np.clip(np.searchsorted(segments["end_m"].to_numpy(), x, side="left"), 0, len(segments) - 1)
    power = segments[key].to_numpy()[which]
    svg = route_map_svg(latitude, longitude, power, "target power [W]")
    return ["<h2>Map</h2>", f'<div class="map">{svg}</div>']


def _appendix(plan: Plan, domain: AdmissibleDomain | None) -> list[str]:
    """The admissible domain (the paper's Fig. 3) in an appendix, where it could be built."""
    if domain is None:
        return []
    return [
        "<h2>Appendix: the admissible domain</h2>",
        '<p class="note">The speeds the rider can reach at each point from the start and still finish as asked '
        "(between full power and coasting); the plan runs inside it (Maroński 1994, Fig. 3).</p>",
        _image(plot_domain(domain, plan), "admissible domain and the plan"),
    ]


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
    return is_windy(plan) or W_PRIME_BALANCE_KEY in plan.profile


def is_windy(plan: Plan) -> bool:
    """Whether the plan rode in any wind (some tail or cross component not zero)."""
    profile = plan.profile
    return bool(np.any(profile["wind_tail_mps"] != 0.0) or np.any(profile["wind_cross_mps"] != 0.0))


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


def pacing_block(plan: Plan) -> list[str]:
    """The report's block on what pacing buys: the plan against constant power and constant speed (if computed)."""
    rows = []
    power = plan.baselines.get("constant_power")
    if power is not None:
        rows.append([
            f"constant power {power['power_w']:.0f} W ({power['rule']})", format_duration(power["time_s"]),
            format_energy(power["energy_j"]), f"{power['peak_power_w']:.0f} W",
            f"{power['time_s'] - plan.time_s:.1f} s saved",
        ])  # fmt: skip
    speed = plan.baselines.get("constant_speed")
    if speed is not None:
        rows.append([
            f"constant speed {format_speed(speed['speed_mps'])} (same time)", format_duration(speed["time_s"]),
            format_energy(speed["energy_j"]), f"{speed['peak_power_w']:.0f} W",
            f"{(speed['energy_j'] - plan.energy_j) / 1000.0:.1f} kJ saved",
        ])  # fmt: skip
    if not rows:
        return []
    peak = float(np.max(plan.profile["power_w"]))
    rows.append(["the plan", format_duration(plan.time_s), format_energy(plan.energy_j), f"{peak:.0f} W", ""])
    return [
        '<h2>What pacing buys</h2><p class="note">The same course, rider and start ridden forward at a constant '
        "power spending the plan's energy, and at a constant speed in the plan's time.</p>",
        _table(["ride", "time", "energy", "peak power", "the plan"], rows),
    ]


def _objective_text(plan: Plan) -> str:
    objective = plan.problem.objective
    length = f"{plan.problem.course.length_m / 1000.0:.2f} km"
    if objective.kind == "min-energy":
        return f"{length}: the least energy to ride it in {format_duration(objective.target)}"
    if objective.energy_j is None:
        limit = "keeping the balance of W' at or above zero" if plan.problem.rider.has_w_prime else "at full power"
        finish = ", finishing at any speed" if objective.free_end_speed else ""
        return f"{length}: the fastest ride, {limit}{finish}"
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
        *_rider_rows(plan),
        *_resistance_rows(plan),
        ("resistance", "gravity g", f"{problem.gravity_mps2:.3f} m/s²"),
        ("wind", "wind", _wind_text(plan)),
        ("boundary", "start speed v_A", format_speed(boundary.start_speed_mps)),
        (
            "boundary",
            "finish speed v_B",
            "free" if problem.objective.free_end_speed else format_speed(boundary.end_speed_mps),
        ),
        ("boundary", "lowest speed v_min", format_speed(boundary.floor_mps)),
        _objective_row(plan),
    ]


def _rider_rows(plan: Plan) -> Rows:
    """The rider's critical power, W', brakes and grip, where given."""
    rider = plan.problem.rider
    rows: Rows = []
    if rider.critical_power_w is not None and rider.w_prime_j is not None:
        rows += [("rider", "critical power CP", f"{rider.critical_power_w:.0f} W"),
                 ("rider", "W'", format_energy(rider.w_prime_j))]  # fmt: skip
    if rider.brake_deceleration_mps2 is not None:
        rows.append(("rider", "hardest braking", f"{rider.brake_deceleration_mps2:.1f} m/s²"))
    if rider.lateral_acceleration_mps2 is not None:
        rows.append(("rider", "cornering (lateral acceleration)", f"{rider.lateral_acceleration_mps2:.1f} m/s²"))
    return rows


def _resistance_rows(plan: Plan) -> Rows:
    """CdA, Crr and the air density as the user gave them; the paper's d and F where those were given."""
    given = plan.problem.resistance.given
    profile = plan.profile
    rows: Rows = []
    if "cda_m2" in given:
        rows.append(("resistance", "drag area CdA", f"{given['cda_m2']:.3f} m²"))
        if "air_density_kg_per_m3" in given:
            rows.append(("resistance", "air density", f"{given['air_density_kg_per_m3']:.3f} kg/m³"))
        else:
            density = 2.0 * profile["drag_coefficient_kg_per_m"] / given["cda_m2"]
            rows.append(("resistance", "air density (weather, elevation)", _along(density, "kg/m³", 3)))
    else:
        rows.append(("resistance", "drag coefficient d", _along(profile["drag_coefficient_kg_per_m"], "kg/m", 4)))
    if "crr" in given:
        rows.append(("resistance", "rolling coefficient Crr", f"{given['crr']:.4f}"))
        if not plan.problem.resistance.rolling_force_n.is_constant:
            rows.append(("resistance", "rolling resistance F (surfaces)", _along(profile["rolling_force_n"], "N", 2)))
    else:
        rows.append(("resistance", "rolling resistance F", _along(profile["rolling_force_n"], "N", 2)))
    return rows


def _objective_row(plan: Plan) -> tuple[str, str, str]:
    objective = plan.problem.objective
    if objective.kind == "min-energy":
        return ("objective", "least energy for the time", format_duration(objective.target))
    if objective.energy_j is None:
        return (
            "objective",
            "shortest time",
            "no energy budget" + (", W' balance >= 0" if plan.problem.rider.has_w_prime else ""),
        )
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
