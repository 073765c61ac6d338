"""The HTML report (self-contained, offline, rendered by headless Chromium) and the conditions figure."""

from __future__ import annotations

import base64
import dataclasses
import io
import re
import shutil
import subprocess

import matplotlib.image
import numpy as np
import pytest
from matplotlib.figure import Figure

import optivelo as ov
from optivelo.model.course import Course
from optivelo.outputs.pacecard import pace_card
from optivelo.outputs.plotting import plot_conditions
from optivelo.outputs.report import input_rows, report_html, write_report
from tests.helpers import paper_problem

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def windy_plan():
    """A short hilly course in the paper's setting with a tail wind of 2 m/s."""
    course = ov.maronski1994_fig2(length_m=5000.0, hill_height_m=20.0, resolution_m=50.0)
    return ov.solve(paper_problem(course=course, objective=ov.Objective.min_energy(450.0), wind=ov.Wind.along(2.0)))


@pytest.fixture(scope="module")
def with_balance(windy_plan):
    balance = np.linspace(20e3, 4e3, windy_plan.profile["distance_m"].size)
    return dataclasses.replace(windy_plan, profile={**windy_plan.profile, "w_prime_balance_j": balance})


@pytest.fixture(scope="module")
def page(fig3_plan):
    return report_html(fig3_plan)


def _images(page):
    return re.findall(r'<img[^>]*src="data:image/png;base64,([^"]+)"', page)


def test_report_is_self_contained(page):
    assert page.startswith("<!DOCTYPE html>")
    assert not re.search(r"<script", page, re.IGNORECASE)
    assert not re.search(r"<link\b", page, re.IGNORECASE)
    assert not re.search(r"<iframe|<object|<embed|@import|url\(", page, re.IGNORECASE)
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", page, re.IGNORECASE)
    sources = re.findall(r"""\bsrc\s*=\s*["']([^"']*)""", page)
    assert sources
    assert all(source.startswith("data:image/png;base64,") for source in sources)
    for encoded in _images(page):
        image = matplotlib.image.imread(io.BytesIO(base64.b64decode(encoded)), format="png")
        assert image.shape[0] > 100
        assert image.shape[1] > 100


def test_report_contents(fig3_plan, page):
    card = pace_card(fig3_plan)
    assert "maronski1994-fig2: pacing plan" in page
    assert "1:00:00.0" in page  # the time
    assert "normalised power" in page
    assert f"{fig3_plan.energy_j / 1e3:.1f} kJ" in page  # the plan's energy, in kJ to 0.1
    # Regression pin, not a validation (the paper gives no energy): the exact engine's Fig. 3 energy, measured with
    # `optivelo example maronski1994-fig3` on 2026-12-17 (1143.451 kJ); the collocation engine agrees to 2.5e-7
    # (tests/engines/test_cross_engine.py).
    assert fig3_plan.energy_j == pytest.approx(1143.451e3, abs=1.0)
    assert "0.1890 kg/m" in page  # the paper's drag coefficient
    assert "76.45 kg" in page  # m g = 750 N
    assert "906 W" in page
    assert "still air" in page
    assert "55.0 km/h" in page
    assert "doi:10.1016/0021-9290(94)90210-0" in page
    assert "Conditions" not in page  # still air and no W' balance: no such figure
    assert "<h2>Map</h2>" not in page  # the paper's course has no positions
    assert len(_images(page)) == 2  # the plan, and the admissible domain in the appendix
    assert page.index("Appendix: the admissible domain") > page.index("<h2>Inputs</h2>")
    table = page[page.index('class="dataframe segments"') :]
    table = table[: table.index("</table>")]
    assert table.count("<tr") == len(card) + 1  # the header and one row per segment of the pace card
    assert page.count("<td>max-power</td>") == len(fig3_plan.phase("max-power"))  # in the phases


def test_report_of_a_windy_ride_with_a_w_prime_balance(with_balance, tmp_path):
    target = write_report(with_balance, tmp_path / "out" / "report.html", include_domain=False)
    page = target.read_text(encoding="utf-8")
    assert "Conditions" in page
    assert len(_images(page)) == 2
    rows = {(group, quantity): value for group, quantity, value in input_rows(with_balance)}
    assert rows[("wind", "wind")] == "along the route, + assisting: 7.2 km/h"
    assert rows[("objective", "least energy for the time")] == "0:07:30.0"
    assert list(tmp_path.joinpath("out").iterdir()) == [target]


def test_the_report_escapes_names(windy_plan):
    course = dataclasses.replace(windy_plan.problem.course, name="<b>Tour & Co</b>")
    plan = dataclasses.replace(windy_plan, problem=dataclasses.replace(windy_plan.problem, course=course))
    page = report_html(plan, include_domain=False)
    assert "<b>Tour" not in page
    assert "&lt;b&gt;Tour &amp; Co&lt;/b&gt;" in page


def test_conditions_wind_only(windy_plan, tmp_path):
    figure = plot_conditions(windy_plan, tmp_path / "wind.png")
    assert isinstance(figure, Figure)
    (wind,) = figure.axes
    assert wind.get_ylabel() == "wind [km/h]"
    assert wind.get_xlabel() == "distance x [km]"
    labels = [t.get_text() for t in wind.get_legend().get_texts()]
    assert labels == ["tail wind (+ assisting)", "cross wind (+ from the left)"]
    _zero, tail, cross = wind.get_lines()
    assert tail.get_ydata() == pytest.approx(np.full(windy_plan.profile["distance_m"].size, 7.2))
    assert cross.get_ydata() == pytest.approx(0.0)
    assert tail.get_xdata() == pytest.approx(windy_plan.profile["distance_m"] / 1000.0)
    assert len(wind.patches) == len(windy_plan.phases)
    assert (tmp_path / "wind.png").read_bytes().startswith(b"\x89PNG")


def test_conditions_with_the_w_prime_balance(with_balance):
    figure = plot_conditions(with_balance)
    wind, balance = figure.axes
    assert wind.get_xlabel() == ""
    assert balance.get_xlabel() == "distance x [km]"
    assert balance.get_ylabel() == "W\u2032 balance [kJ]"
    line, exhausted = balance.get_lines()
    assert line.get_ydata() == pytest.approx(with_balance.profile["w_prime_balance_j"] / 1000.0)
    assert exhausted.get_ydata() == pytest.approx([0.0, 0.0])


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed")
def test_chromium_renders_the_report(fig3_plan, page, tmp_path):
    html = tmp_path / "report.html"
    html.write_text(page, encoding="utf-8")
    screenshot = tmp_path / "report.png"
    command = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp_path / 'profile'}",
        f"--screenshot={screenshot}",
        "--window-size=1200,2000",
        html.as_uri(),
    ]
    # Chromium's helper processes outlive it: hand them a file, not a pipe to wait on.
    with (tmp_path / "chromium.log").open("wb") as log:
        subprocess.run(command, check=True, stdin=subprocess.DEVNULL, stdout=log, stderr=log, timeout=120)
    image = matplotlib.image.imread(screenshot)
    assert image.shape[:2] == (2000, 1200)
    rgb = np.round(image[..., :3] * 255.0).astype(np.uint32)
    colours = np.unique((rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2])
    assert colours.size > 50  # text and plots, not a blank page
    dark = np.mean(image[..., :3].mean(axis=2) < 0.5)
    assert 0.005 < dark < 0.5  # mostly white with dark text and lines


def with_positions(plan: ov.Plan) -> ov.Plan:
    """The plan on its course laid out as a quarter circle of positions around (46 N, 14 E)."""
    course = plan.problem.course
    x = course.distance_m
    angle = 0.5 * np.pi * x / x[-1]
    radius_m = 2.0 * x[-1] / np.pi
    columns = {
        "distance_m": x,
        "latitude_deg": 46.0 + np.degrees(radius_m * np.sin(angle) / 6_371_008.8),
        "longitude_deg": 14.0 + np.degrees(radius_m * (1 - np.cos(angle)) / (6_371_008.8 * np.cos(np.radians(46.0)))),
    }
    placed = Course(x, course.elevation_m, course.heading_deg, course.name, course.speed_limit_mps, columns)
    return dataclasses.replace(plan, problem=dataclasses.replace(plan.problem, course=placed))


def test_the_map_is_drawn_from_the_positions_coloured_by_the_card(windy_plan):
    plan = with_positions(windy_plan)
    page = report_html(plan, include_domain=False)
    assert page.index("<h2>Map</h2>") < page.index("<h2>Pace card</h2>")
    svg = page[page.index("<svg") : page.index("</svg>")]
    colours = set(re.findall(r'stroke="(#[0-9a-f]{6})"', svg))
    card = pace_card(plan)
    assert len(colours) >= min(3, card["target_power_w"].nunique())
    assert "target power [W]" in svg


def test_a_critical_power_rider_s_fastest_ride_reads_as_such(windy_plan):
    """No "energy of inf kJ": the fastest ride, CP and W', the W' left, and the free finish."""
    problem = windy_plan.problem
    rider = ov.Rider(problem.rider.mass_kg, 906.0, critical_power_w=300.0, w_prime_j=20_000.0)
    fastest = dataclasses.replace(
        problem, rider=rider, objective=ov.Objective.min_time(None, free_end_speed=True), wind=ov.Wind.still()
    )
    x = windy_plan.profile["distance_m"]
    profile = {**windy_plan.profile, "w_prime_balance_j": np.linspace(20e3, 1.5e3, x.size), "wind_tail_mps": 0 * x}
    plan = dataclasses.replace(windy_plan, problem=fastest, profile=profile)
    page = report_html(plan, include_domain=False)
    text = re.sub(r'src="data:image/png;base64,[^"]+"', "", page)  # the words, not the images' bytes
    assert not re.search(r"\binf\b", text)
    assert "the fastest ride, keeping the balance of W&#x27; at or above zero, finishing at any speed" in page
    assert "critical power CP" in page
    assert "W&#x27; left at the finish" in page
    assert "1.5 kJ" in page
    rows = {(group, quantity): value for group, quantity, value in input_rows(plan)}
    assert rows[("boundary", "finish speed v_B")] == "free"
    figure = plot_conditions(plan)
    assert [ax.get_ylabel() for ax in figure.axes] == ["W\u2032 balance [kJ]"]  # still air: no wind panel


def test_inputs_as_the_user_gave_them():
    scenario = {
        "course": {"builtin": "maronski1994-fig2", "length_m": 4000, "hill_height_m": 40},
        "rider": {"mass_kg": 80.0, "max_power_w": 900.0},
        "resistance": {"cda_m2": 0.3, "crr": 0.004, "air_density_kg_per_m3": 1.18},
        "boundary": {"start_speed_mps": 1.389, "end_speed_mps": 10.0},
        "objective": {"kind": "min-energy", "time_s": 400},
    }
    plan = ov.solve_scenario(scenario)
    rows = {(group, quantity): value for group, quantity, value in input_rows(plan)}
    assert rows[("resistance", "drag area CdA")] == "0.300 m²"
    assert rows[("resistance", "rolling coefficient Crr")] == "0.0040"
    assert rows[("resistance", "air density")] == "1.180 kg/m³"
    assert ("resistance", "drag coefficient d") not in rows


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed")
def test_chromium_shows_the_map(windy_plan, tmp_path):
    html = tmp_path / "report.html"
    html.write_text(report_html(with_positions(windy_plan), include_domain=False), encoding="utf-8")
    screenshot = tmp_path / "report.png"
    command = [
        CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={screenshot}", "--window-size=1200,1400",
        html.as_uri(),
    ]  # fmt: skip
    with (tmp_path / "chromium.log").open("wb") as log:
        subprocess.run(command, check=True, stdin=subprocess.DEVNULL, stdout=log, stderr=log, timeout=120)
    rgb = np.round(matplotlib.image.imread(screenshot)[..., :3] * 255.0)
    for colour in ((44, 123, 182), (215, 48, 39)):  # the easiest and the hardest colour of the route
        assert np.count_nonzero(np.all(np.abs(rgb - colour) <= 6, axis=2)) > 200
