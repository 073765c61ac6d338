"""Structure of the figures: axes, labels, lines, legends and the PNG files (no baseline images)."""

from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

import optivelo
from optivelo import Boundary, Objective, Problem, Resistance, Rider, admissible_domain, maronski1994_fig2
from optivelo.outputs.plotting import plot_cruise_speeds, plot_domain, plot_plan

BORDER_LINES = 5  # four border arcs and the floor


@pytest.fixture(scope="module")
def solved():
    """A short hilly course in the paper's setting: full power, cruise, full power."""
    problem = Problem(
        maronski1994_fig2(length_m=5000.0, hill_height_m=20.0, resolution_m=20.0),
        Rider.from_weight(750.0, 906.0),
        Resistance.constant(0.189, 5.0),
        Boundary(5.0 / 3.6, 55.0 / 3.6),
        Objective.min_energy(5000.0 / (40.0 / 3.6)),
    )
    return optivelo.solve(problem, "exact"), admissible_domain(problem)


@dataclass(frozen=True)
class Curve:
    wind_speed_mps: float
    delta_deg: np.ndarray
    cruise_speed_mps: np.ndarray


def _legend(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def _is_png(path):
    return path.stat().st_size > 0 and path.read_bytes().startswith(b"\x89PNG")


def test_domain_with_a_path(solved, tmp_path):
    plan, domain = solved
    target = tmp_path / "a" / "b" / "domain.png"
    figure = plot_domain(domain, plan, path=target)
    assert isinstance(figure, Figure)
    (ax,) = figure.axes
    assert ax.get_xlabel() == "distance x [km]"
    assert ax.get_ylabel() == "speed v [km/h]"
    assert len(ax.get_lines()) == BORDER_LINES + 2  # and the path and its switching points
    assert any(isinstance(c, PolyCollection) for c in ax.collections)  # the shaded domain
    legend = _legend(ax)
    assert "admissible domain" in legend
    assert "optimal path" in legend
    assert "switching points" in legend
    switches = ax.get_lines()[-1]
    assert len(switches.get_xdata()) == len(plan.phases) - 1
    assert switches.get_xdata() == pytest.approx([p.start_m / 1000.0 for p in plan.phases[1:]])
    assert _is_png(target)


def test_domain_alone_on_given_axes(solved):
    _, domain = solved
    figure = Figure()
    ax = figure.add_subplot()
    assert plot_domain(domain, ax=ax) is figure
    assert len(ax.get_lines()) == BORDER_LINES
    assert "optimal path" not in _legend(ax)
    assert ax.get_xlim() == pytest.approx((0.0, 5.0))


def test_plan_panels_and_phases(solved, tmp_path):
    plan, _ = solved
    target = tmp_path / "plan.png"
    figure = plot_plan(plan, target)
    elevation, speed, power = figure.axes
    assert elevation.get_ylabel() == "elevation h [m]"
    assert speed.get_ylabel() == "speed v [km/h]"
    assert power.get_ylabel() == "power [W]"
    assert power.get_xlabel() == "distance x [km]"
    assert _legend(elevation) == ["max-power", "cruise"]
    assert len(power.get_lines()) == 2  # power and maximal power
    assert len(speed.patches) == len(plan.phases)  # one shaded span per phase
    assert _is_png(target)


def test_plan_with_the_domain_panel(solved):
    plan, domain = solved
    figure = plot_plan(plan, domain=domain)
    assert len(figure.axes) == 4
    assert figure.axes[3].get_ylabel() == "speed v [km/h]"
    assert figure.axes[3].get_xlabel() == "distance x [km]"
    assert len(figure.axes[3].get_lines()) == BORDER_LINES + 2


def test_cruise_speeds_one_line_per_wind(tmp_path):
    delta = np.linspace(0.0, 360.0, 73)
    curves = [Curve(w, delta, 40.0 / 3.6 - w * np.cos(np.radians(delta)) / 3.0) for w in (1.0, 2.5, 4.0)]
    target = tmp_path / "fig5" / "cruise.png"
    figure = plot_cruise_speeds(curves, target)
    (ax,) = figure.axes
    assert ax.get_xlabel() == "angular position δ [deg]"
    assert ax.get_ylabel() == "optimal cruise speed v [km/h]"
    assert ax.get_xlim() == (0.0, 360.0)
    lines = ax.get_lines()
    assert len(lines) == 3
    assert _legend(ax) == ["V_w = 1 m/s", "V_w = 2.5 m/s", "V_w = 4 m/s"]
    assert lines[0].get_ydata() == pytest.approx(curves[0].cruise_speed_mps * 3.6)
    assert _is_png(target)


def test_figures_stay_out_of_pyplot(solved):
    plan, domain = solved
    before = plt.get_fignums()
    plot_domain(domain, plan)
    plot_plan(plan, domain=domain)
    plot_cruise_speeds([])
    assert plt.get_fignums() == before
