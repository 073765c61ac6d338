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
from optivelo.outputs.plotting import plot_conditions
from optivelo.outputs.report import input_rows, report_html, write_report
from optivelo.outputs.segments import segments_frame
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
    steady = segments_frame(fig3_plan, by="steady")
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
    assert len(_images(page)) == 1
    table = page[page.index('class="dataframe segments"'):]
    table = table[: table.index("</table>")]
    assert table.count("<tr") == len(steady) + 1  # the header and one row per segment
    assert page.count("<td>max-power</td>") == len(fig3_plan.phase("max-power")) * 2  # segments and phases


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
        CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={screenshot}", "--window-size=1200,2000",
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
