"""The page in a real browser: headless Chromium (Debian's ``chromium`` and ``chromium-driver``) by Selenium.

``optivelo serve`` runs in a subprocess on a free port; the browser uploads the
circle course, asks for a time, and must see the route, the plots, the figures
and the pace card, and download the FIT workout. A screenshot is checked not to
be blank and kept in the test's folder.
"""

from __future__ import annotations

import io
import os
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest

webdriver = pytest.importorskip("selenium.webdriver", reason="the browser test needs selenium (the test extra)")
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        CHROMIUM is None or CHROMEDRIVER is None,
        reason="Chromium or its driver not found: apt-get install -y chromium chromium-driver",
    ),
]
SRC = Path(__file__).resolve().parents[2] / "src"
RIDER = """# a rider file of optivelo plan
[rider]
mass_kg = 76.45
max_power_w = 906

[resistance]
cda_m2 = 0.3145
crr = 0.00667

[atmosphere]
temperature_c = 15
"""


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest.fixture(scope="module")
def server() -> Iterator[str]:
    """``optivelo serve`` on a free port, stopped after the tests."""
    port = free_port()
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
    process = subprocess.Popen(
        [sys.executable, "-m", "optivelo", "serve", "--port", str(port), "--max-seconds", "300"],
        env=environment, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )  # fmt: skip
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{url}/api/health", timeout=1.0).status_code == 200:
                    break
            except httpx.TransportError:
                time.sleep(0.2)
        else:
            pytest.fail(f"optivelo serve did not start: {process.stdout.read1().decode() if process.stdout else ''}")
        yield url
    finally:
        process.terminate()
        process.wait(timeout=20)


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=1400,1500",
                 "--disable-dev-shm-usage"):  # fmt: skip
        options.add_argument(flag)
    driver = webdriver.Chrome(options=options, service=webdriver.ChromeService(executable_path=str(CHROMEDRIVER)))
    driver.set_script_timeout(60)
    try:
        yield driver
    finally:
        driver.quit()


def test_a_dropped_course_becomes_a_plan_on_the_map(server: str, browser: object, circle: Path, tmp_path: Path) -> None:
    from PIL import Image

    driver = browser
    driver.get(server + "/")
    driver.find_element(By.ID, "course-file").send_keys(str(circle))
    rider = tmp_path / "rider.toml"  # about the paper's rider (750 N), in CdA and Crr, with a section the form lacks
    rider.write_text(RIDER, encoding="utf-8")
    driver.find_element(By.ID, "rider-file").send_keys(str(rider))
    WebDriverWait(driver, 10).until(lambda d: d.find_element(By.ID, "mass_kg").get_attribute("value") == "76.45")
    assert driver.find_element(By.ID, "brake_deceleration_mps2").get_attribute("value") == ""
    saved = driver.execute_script("return riderToml();")
    assert "cda_m2 = 0.3145" in saved
    assert "[atmosphere]\ntemperature_c = 15" in saved
    target = driver.find_element(By.ID, "target-time")
    target.clear()
    target.send_keys("0:06:30")
    driver.find_element(By.ID, "plan-button").click()
    wait = WebDriverWait(driver, 90)
    wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, "#downloads a[data-format=fit]"))

    cards = {card.find_element(By.TAG_NAME, "small").text: card.find_element(By.TAG_NAME, "b").text
             for card in driver.find_elements(By.CSS_SELECTOR, "#headline .card")}  # fmt: skip
    assert cards["distance"] == "4.00 km"
    assert cards["time"].startswith("0:06:30")
    points = driver.find_element(By.ID, "route-line").get_attribute("points").split()
    assert len(points) > 100
    assert len(driver.find_elements(By.CSS_SELECTOR, "#plots-svg polyline.curve")) == 3  # elevation, speed, power
    assert driver.find_elements(By.CSS_SELECTOR, "#plots-svg rect.phase")  # the phases behind the curves
    colours = [piece.get_attribute("stroke") for piece in driver.find_elements(By.CSS_SELECTOR, "#map-svg g polyline")]
    assert len(colours) == len(points) - 1
    assert colours[0] == "hsl(0, 80%, 45%)"  # the launch at full power: the top of the power scale
    assert len(set(colours)) > 1  # the route coloured by the target power: the launch, the cruise, the coast
    assert driver.find_elements(By.CSS_SELECTOR, "#segments-table tbody tr")
    assert "Planned" in driver.find_element(By.ID, "message").text

    link = driver.find_element(By.CSS_SELECTOR, "#downloads a[data-format=fit]").get_attribute("href")
    fetched = driver.execute_async_script(
        "const done = arguments[1]; fetch(arguments[0]).then(r => r.arrayBuffer().then(b => done([r.status, "
        "r.headers.get('content-type'), Array.from(new Uint8Array(b.slice(8, 12)))])));",
        link,
    )
    assert fetched[0] == 200
    assert fetched[1] == "application/vnd.ant.fit"
    assert bytes(fetched[2]) == b".FIT"

    png = driver.get_screenshot_as_png()
    (Path(os.environ.get("OPTIVELO_SCREENSHOT_DIR", tmp_path)) / "page.png").write_bytes(png)
    grey = np.asarray(Image.open(io.BytesIO(png)).convert("L"))
    assert np.mean(grey < 200) > 0.02  # the map, the plots and the figures: not a blank page


def headline_time(driver: object) -> str:
    cards = {card.find_element(By.TAG_NAME, "small").text: card.find_element(By.TAG_NAME, "b").text
             for card in driver.find_elements(By.CSS_SELECTOR, "#headline .card")}  # fmt: skip
    return cards["time"]


def test_the_slider_previews_while_dragged_and_plans_on_release(server: str, browser: object, circle: Path) -> None:
    driver = browser
    driver.get(server + "/")
    driver.find_element(By.ID, "course-file").send_keys(str(circle))
    target = driver.find_element(By.ID, "target-time")
    target.clear()
    target.send_keys("0:06:30")
    driver.find_element(By.ID, "plan-button").click()
    wait = WebDriverWait(driver, 90)
    wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, "#downloads a[data-format=fit]"))
    slider = driver.find_element(By.ID, "slider")
    assert slider.is_displayed()
    assert slider.get_attribute("value") == "390"

    # the requests' grid steps recorded: the preview's is the plan's (a coarser one is slower, see the page)
    driver.execute_script(
        "window.sent = []; const original = window.fetch;"
        "window.fetch = (url, init) => { window.sent.push([init.body.get('resolution'), init.body.has('downloads'),"
        " init.body.has('preview')]);"
        " return original(url, init); };"
    )

    # dragged to 7:00: a preview of that plan, without its files (the links of 6:30 are gone)
    driver.execute_script("arguments[0].value = 420; arguments[0].dispatchEvent(new Event('input'));", slider)
    assert driver.find_element(By.ID, "slider-label").text == "0:07:00"
    preview = "Preview: the plan for 0:07:00"
    wait.until(lambda d: d.find_element(By.ID, "message").text.startswith(preview))
    assert headline_time(driver).startswith("0:07:00")
    assert not driver.find_elements(By.CSS_SELECTOR, "#downloads a")
    assert "release the slider" in driver.find_element(By.ID, "downloads").text
    assert not driver.find_elements(By.CSS_SELECTOR, ".stale")

    # released at 7:10: the plan with its files, and the goal's time follows the slider
    driver.execute_script("arguments[0].value = 430; arguments[0].dispatchEvent(new Event('input'));"
                          "arguments[0].dispatchEvent(new Event('change'));", slider)  # fmt: skip
    wait.until(lambda d: d.find_element(By.ID, "message").text.startswith("Planned"))
    assert headline_time(driver).startswith("0:07:10")
    assert driver.find_element(By.ID, "target-time").get_attribute("value") == "0:07:10"
    assert driver.find_elements(By.CSS_SELECTOR, "#downloads a[data-format=fit]")
    assert driver.execute_script("return window.sent;") == [["10", False, True], ["10", True, False]]  # preview, plan


def test_a_stale_preview_is_not_shown(server: str, browser: object, circle: Path) -> None:
    # the answer of the slider's first preview comes last (held back in the page, past the request's abort):
    # the page shows the plan of the time the slider was last moved to, not the stale one
    driver = browser
    driver.get(server + "/")
    driver.find_element(By.ID, "course-file").send_keys(str(circle))
    target = driver.find_element(By.ID, "target-time")
    target.clear()
    target.send_keys("0:06:30")
    driver.find_element(By.ID, "plan-button").click()
    wait = WebDriverWait(driver, 90)
    wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, "#downloads a[data-format=fit]"))
    driver.execute_script(
        "window.held = 0; const original = window.fetch;"
        "window.fetch = (url, init) => {"
        "  if (init.body.get('target') !== '0:07:00') return original(url, init);"
        "  return original(url, { ...init, signal: undefined }).then(answer => answer.json()).then(body => new Promise("
        "    done => setTimeout(() => { window.held += 1; done(new Response(JSON.stringify(body))); }, 4000)));"
        "};"
    )
    slider = driver.find_element(By.ID, "slider")
    driver.execute_script("arguments[0].value = 420; arguments[0].dispatchEvent(new Event('input'));", slider)
    time.sleep(1.0)  # the first preview sent (after the page's 250 ms pause), its answer held back
    driver.execute_script("arguments[0].value = 440; arguments[0].dispatchEvent(new Event('input'));", slider)
    wait.until(lambda d: d.find_element(By.ID, "message").text.startswith("Preview: the plan for 0:07:20"))
    wait.until(lambda d: d.execute_script("return window.held;") == 1)  # the stale answer has come
    time.sleep(0.5)
    assert headline_time(driver).startswith("0:07:20")
    assert driver.find_element(By.ID, "message").text.startswith("Preview: the plan for 0:07:20")


def test_an_infeasible_goal_is_explained_on_the_page(server: str, browser: object, circle: Path) -> None:
    driver = browser
    driver.get(server + "/")
    driver.find_element(By.ID, "course-file").send_keys(str(circle))
    target = driver.find_element(By.ID, "target-time")
    target.clear()
    target.send_keys("0:03:00")
    driver.find_element(By.ID, "plan-button").click()
    WebDriverWait(driver, 60).until(lambda d: "cannot" in d.find_element(By.ID, "message").text)
    assert "warn" in driver.find_element(By.ID, "message").get_attribute("class")


def test_a_weather_file_is_planned_in(server: str, browser: object, circle: Path) -> None:
    driver = browser
    driver.get(server + "/")
    driver.find_element(By.ID, "course-file").send_keys(str(circle))
    driver.find_element(By.ID, "weather-file").send_keys(str(Path(__file__).resolve().parents[1] / "data"
                                                              / "open-meteo-westerly.json"))  # fmt: skip
    driver.execute_script("document.getElementById('start').value = '2026-06-01T09:00';")
    target = driver.find_element(By.ID, "target-time")
    target.clear()
    target.send_keys("0:06:00")
    sent = "window.sent = []; const original = window.fetch; window.fetch = (url, init) => {"
    sent += " window.sent.push([init.body.get('start'), init.body.get('weather').name]); return original(url, init); };"
    driver.execute_script(sent)
    driver.find_element(By.ID, "plan-button").click()
    WebDriverWait(driver, 90).until(lambda d: d.find_element(By.ID, "message").text.startswith("Planned"))
    assert headline_time(driver).startswith("0:06:00")
    assert driver.execute_script("return window.sent;") == [["2026-06-01T09:00", "open-meteo-westerly.json"]]


def test_the_fastest_ride_of_a_critical_power_rider_draws_its_w_prime_balance(
    server: str, browser: object, circle: Path
) -> None:
    driver = browser
    driver.get(server + "/")
    driver.find_element(By.ID, "course-file").send_keys(str(circle))
    for field, value in (("critical_power_w", "300"), ("w_prime_kj", "15")):
        driver.find_element(By.ID, field).send_keys(value)
    driver.find_element(By.ID, "goal-fastest").click()
    driver.find_element(By.ID, "plan-button").click()
    WebDriverWait(driver, 120).until(lambda d: d.find_element(By.ID, "message").text.startswith("Planned"))
    curves = driver.find_elements(By.CSS_SELECTOR, "#plots-svg polyline.curve")
    assert len(curves) == 4  # elevation, speed, power, and the balance of W'
    assert curves[-1].get_attribute("stroke") == "#7d3c98"  # the balance's colour
    assert len(curves[-1].get_attribute("points").split()) > 100
    labels = driver.find_element(By.ID, "plots-svg").text
    assert "W\u2032 balance [kJ]" in labels  # the prime of W'
