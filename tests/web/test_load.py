"""A uvicorn server on localhost: twenty plan requests at once each get their own, correct plan; a client that
goes away has its solve stopped."""

from __future__ import annotations

import multiprocessing
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import pytest
import uvicorn

from optivelo.io import bundled_course_path
from optivelo.web import service
from optivelo.web.app import create_app
from tests.helpers import PAPER_RIDER

TARGETS = ("0:06:00", "0:06:20", "0:06:40", "0:07:00", "0:07:20")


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


CLIENT = """
import socket, sys, time
head, body = open(sys.argv[1], "rb").read().split(b"\\r\\n\\r\\n", 1)
connection = socket.create_connection(("127.0.0.1", int(sys.argv[2])))
connection.sendall(head + b"\\r\\n\\r\\n" + body)
time.sleep(600)
"""
"""A client in a process of its own (a socket of this process would be inherited by the forked worker, and
closing it here would not close the connection): sends the request and waits until killed."""


@pytest.mark.slow
def test_a_client_that_goes_away_has_its_solve_stopped(url: str, tmp_path: Path) -> None:
    course = bundled_course_path("4078723797.fit").read_bytes()  # 57 km by collocation: tens of seconds
    form = {"rider": PAPER_RIDER, "target": "2:00:00", "resolution": "100"}
    request = httpx.Request("POST", f"{url}/api/plan", files={"course": ("ride.fit", course)}, data=form)
    head = "".join(f"{name}: {value}\r\n" for name, value in request.headers.items())
    message = tmp_path / "request.http"
    message.write_bytes(f"POST /api/plan HTTP/1.1\r\n{head}\r\n".encode() + request.read())
    before = {child.pid for child in multiprocessing.active_children()}  # e.g. joblib's idle workers of a sweep test

    def solves() -> list[int | None]:
        return [child.pid for child in multiprocessing.active_children() if child.pid not in before]

    client = subprocess.Popen([sys.executable, "-c", CLIENT, str(message), str(request.url.port)])
    try:
        deadline = time.monotonic() + 60.0
        while not solves() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert solves(), "no solve was started"
    finally:
        client.kill()
        client.wait()
    deadline = time.monotonic() + 10.0  # the server looks every 0.5 s, the worker every 0.2 s
    while solves() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not solves()
