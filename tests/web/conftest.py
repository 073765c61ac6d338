"""Fixtures of the web tests: a small course, a rider file, and the application's test client."""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from pyproj import Geod

pytest.importorskip("starlette", reason="the web tests need the web extra: pip install 'optivelo[web]'")
pytest.importorskip("httpx", reason="the web tests need httpx (the test extra)")

with warnings.catch_warnings():  # Starlette 1.x would rather have httpx2; httpx works the same here
    warnings.simplefilter("ignore")
    from starlette.testclient import TestClient

from optivelo.web.app import create_app

"""The paper's rider and resistance, as a rider file."""


def circle_gpx(length_m: float = 4000.0, points: int = 201) -> str:
    """A flat circle of ``length_m`` at 200 m altitude near Warsaw, as GPX text."""
    azimuth = 270.0 + 360.0 * np.arange(points) / (points - 1)
    radius = np.full(points, length_m / 2 / np.pi)
    lon, lat, _ = Geod(ellps="WGS84").fwd(np.full(points, 21.0), np.full(points, 52.2), azimuth, radius)
    track = "".join(f'<trkpt lat="{a:.9f}" lon="{o:.9f}"><ele>200</ele></trkpt>' for a, o in zip(lat, lon, strict=True))
    return f'<?xml version="1.0"?><gpx version="1.1"><trk><trkseg>{track}</trkseg></trk></gpx>'


@pytest.fixture(scope="session")
def circle(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The 4 km circle as a GPX file."""
    path = tmp_path_factory.mktemp("web") / "circle.gpx"
    path.write_text(circle_gpx(), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    """The application with a 300 s budget per plan (the machine running the tests may be loaded)."""
    with TestClient(create_app(max_seconds=300.0, max_workers=2), raise_server_exceptions=False) as test_client:
        yield test_client
