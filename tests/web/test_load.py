"""Twenty plan requests at once against a uvicorn server on localhost: each gets its own, correct plan."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import pytest
import uvicorn
from conftest import PAPER_RIDER

from optivelo.web import service
from optivelo.web.app import create_app

TARGETS = ("0:06:00", "0:06:20", "0:06:40", "0:07:00", "fastest")


@pytest.fixture(scope="module")
def url() -> Iterator[str]:
    """The application served by uvicorn in a thread, on a free port."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = int(probe.getsockname()[1])
    app = create_app(max_seconds=120.0, max_workers=2)
    server = uvicorn.Server(uvicorn.Config(app, port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30.0
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.05)
    assert server.started, "uvicorn did not start"
    yield f"http://127.0.0.1:{port}"
    server.should_exit = True
    thread.join(timeout=30.0)


@pytest.mark.slow
def test_twenty_concurrent_requests_all_answer_correctly(url: str, circle: Path, tmp_path: Path) -> None:
    course = circle.read_bytes()
    imported = service.import_upload(circle, service.CourseOptions())
    expected = {target: service.plan_course(imported, PAPER_RIDER, target, None, "auto", tmp_path)
                for target in TARGETS}  # fmt: skip

    def ask(index: int) -> tuple[str, httpx.Response]:
        target = TARGETS[index % len(TARGETS)]
        form = {"rider": PAPER_RIDER, "target": target}
        answer = httpx.post(f"{url}/api/plan", files={"course": ("circle.gpx", course)}, data=form, timeout=120.0)
        return target, answer

    with ThreadPoolExecutor(max_workers=20) as pool:
        answers = list(pool.map(ask, range(20)))
    for target, answer in answers:
        assert answer.status_code == 200, answer.text
        plan = answer.json()
        assert plan["time_s"] == pytest.approx(expected[target].time_s, rel=1e-12)
        assert plan["energy_j"] == pytest.approx(expected[target].energy_j, rel=1e-9)
