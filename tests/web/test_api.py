"""``POST /api/plan`` through the framework's test client: the CLI's plan, each error's status, hostile uploads."""

from __future__ import annotations

import argparse
import itertools
import json
import re
import tempfile
import time
from pathlib import Path
from typing import Any

import pytest
from starlette.testclient import TestClient

from optivelo.commands import plan as plan_command
from optivelo.engines.collocation.options import TIME_RTOL
from optivelo.io import bundled_course_path
from optivelo.units import format_duration
from optivelo.web import service
from optivelo.web.app import create_app
from tests.helpers import PAPER_RIDER

BOMB = """<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol1 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol2 "&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
 <!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
 <!ENTITY lol5 "&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;">
 <!ENTITY lol6 "&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;">
 <!ENTITY lol7 "&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;">
 <!ENTITY lol8 "&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;">
 <!ENTITY lol9 "&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;">
]>
<{root}><trk><name>&lol9;</name><trkseg><trkpt lat="52" lon="21"><ele>1</ele></trkpt></trkseg></trk></{root}>
"""
"""A 'billion laughs' file: ten levels of entities that would expand to 10^9 strings."""


def post(client: TestClient, course: Path | tuple[str, bytes], target: str = "6:00", rider: str = PAPER_RIDER,
         **fields: str) -> object:  # fmt: skip
    name, content = (course.name, course.read_bytes()) if isinstance(course, Path) else course
    form = {"rider": rider, "target": target, **fields}
    return client.post("/api/plan", files={"course": (name, content)}, data=form)


def cli_plan(tmp_path: Path, course: Path, *options: str) -> dict[str, object]:
    """The plan JSON of ``optivelo plan`` on the same inputs."""
    rider = tmp_path / "rider.toml"
    rider.write_text(PAPER_RIDER if "--rider" not in options else "", encoding="utf-8")
    out = tmp_path / "cli.json"
    parser = argparse.ArgumentParser(prog="optivelo")
    plan_command.add_parser(parser.add_subparsers())
    args = parser.parse_args(["plan", str(course), "--rider", str(rider), *options, "--json", str(out)])
    args.command(args)
    return json.loads(out.read_text())


def test_the_circle_is_planned_as_by_the_cli(client: TestClient, circle: Path, tmp_path: Path) -> None:
    answer = post(client, circle, "6:00", wind="5@0")
    assert answer.status_code == 200
    assert answer.headers["content-type"] == "application/json"
    web = answer.json()
    cli = cli_plan(tmp_path, circle, "--time", "6:00", "--wind", "5@0")
    assert web["time_s"] == pytest.approx(360.0, abs=1e-6)
    assert web["time_s"] == pytest.approx(cli["time_s"], rel=1e-12)
    assert web["energy_j"] == pytest.approx(cli["energy_j"], rel=1e-9)
    assert web["phases"] == cli["phases"]
    assert web["profile"]["speed_mps"] == pytest.approx(cli["profile"]["speed_mps"], rel=1e-9)


@pytest.mark.slow
@pytest.mark.long  # the real korita course from standing with its corner limits: minutes of collocation
def test_the_bundled_course_is_planned_as_by_the_cli(client: TestClient, tmp_path: Path) -> None:
    # by collocation (auto: the exact construction refuses this course), with the limits of its corners
    course = bundled_course_path("korita-zbevnica.gpx")
    answer = post(client, course, "0:25:10", part="2", resolution="200")
    assert answer.status_code == 200, answer.text
    web = answer.json()
    cli = cli_plan(tmp_path, course, "--time", "0:25:10", "--part", "2", "--resolution", "200")
    assert web["time_s"] == pytest.approx(1510.0, rel=1e-6)
    assert web["time_s"] == pytest.approx(cli["time_s"], rel=1e-12)
    assert web["energy_j"] == pytest.approx(cli["energy_j"], rel=1e-9)
    assert web["solver"]["method"] == cli["solver"]["method"] == "collocation"
    assert web["profile"]["distance_m"][-1] == pytest.approx(6321.0, abs=10.0)  # part 2: 6.32 km along the road


@pytest.mark.parametrize(
    ("rider", "key", "words"),
    [("[rider]\nmass_kg = 80\nmax_power_w = 900\n", "resistance", "needs a [resistance] section"),
     (PAPER_RIDER.replace("weight_n", "weight_kg"), "rider.weight_kg", "unknown key"),
     ("[rider\nmass_kg = 80", "rider", "is not valid TOML"),
     (PAPER_RIDER + "[pedals]\nx = 1\n", "[pedals]", "unknown section")],
)  # fmt: skip
def test_a_bad_rider_file_is_a_400_naming_the_key(
    client: TestClient, circle: Path, rider: str, key: str, words: str
) -> None:
    answer = post(client, circle, rider=rider)
    assert answer.status_code == 400
    assert answer.json()["key"] == key
    assert words in answer.json()["error"]
    assert answer.json()["error"].count(f"{key}: ") <= 1  # the key at fault said once, not "rider.x: rider.x: ..."
    assert "rider.toml" not in answer.json()["error"]  # nor the server's temporary file


@pytest.mark.parametrize(
    ("fields", "key"),
    [({"target": "soon"}, "target"), ({"target": "-300"}, "target"), ({"target": "0kJ"}, "target"),
     ({"wind": "west"}, "wind"), ({"format": "pdf"}, "format"), ({"resolution": "0.001"}, "resolution"),
     ({"part": "two"}, "part"), ({"method": "guess"}, "method"), ({"target": ""}, "target")],
)  # fmt: skip
def test_a_bad_field_is_a_400_naming_it(client: TestClient, circle: Path, fields: dict[str, str], key: str) -> None:
    answer = post(client, circle, **{"target": "6:00", **fields})
    assert answer.status_code == 400, answer.text
    assert answer.json()["key"] == key


def test_a_missing_course_is_a_400(client: TestClient) -> None:
    answer = client.post("/api/plan", data={"rider": PAPER_RIDER, "target": "6:00"})
    assert answer.status_code == 400
    assert answer.json()["key"] == "course"


def test_an_infeasible_time_is_a_422_with_the_limit(client: TestClient, circle: Path) -> None:
    # 3 min for 4 km: faster than full power all the way from standing, the shortest possible time
    answer = post(client, circle, "0:03:00")
    assert answer.status_code == 422
    body = answer.json()
    assert body["kind"] == "infeasible"
    assert "shorter than the shortest possible time" in body["error"]
    assert body["limit"] > 180.0
    assert format_duration(body["limit"]) in body["error"]
    slower = post(client, circle, format_duration(1.02 * body["limit"]))  # a little longer is a plan
    assert slower.status_code == 200, slower.text
    refused = post(client, circle, "fastest")  # the paper's rider has no CP and W'
    assert refused.status_code == 400
    assert refused.json()["key"] == "rider.critical_power_w"


def test_an_upload_over_the_limit_is_a_413(client: TestClient) -> None:
    answer = post(client, ("big.gpx", b" " * (21 * 1024 * 1024)))
    assert answer.status_code == 413
    assert "20 MB" in answer.json()["error"]


def test_the_file_limit_holds_inside_the_form_allowance_and_without_content_length() -> None:
    with TestClient(create_app(max_upload_bytes=1000)) as small:
        answer = small.post("/api/plan", files={"course": ("c.gpx", b"x" * 5000)}, data={"target": "6:00"})
        assert answer.status_code == 413
        chunks = iter([b"--x\r\n" + b"x" * 600_000] * 3)  # streamed: no Content-Length, counted as it arrives
        streamed = small.post("/api/plan", content=chunks, headers={"content-type": "multipart/form-data; boundary=x"})
        assert streamed.status_code == 413


def test_a_course_too_long_for_the_page_is_a_400_naming_the_resolution(client: TestClient) -> None:
    rows = service.MAX_GRID_POINTS + 1000  # a 1,010 km course on a 10 m grid, well under the upload limit
    content = "distance_m,elevation_m\n" + "".join(f"{10 * k},{100 + (k % 50)}\n" for k in range(rows))
    assert len(content) < 20 * 1024 * 1024
    answer = post(client, ("long.csv", content.encode()))
    assert answer.status_code == 400, answer.text
    assert answer.json()["key"] == "resolution"
    assert f"{rows} points" in answer.json()["error"]


@pytest.mark.parametrize(("name", "root"), [("bomb.gpx", "gpx"), ("bomb.tcx", "TrainingCenterDatabase")])
def test_entity_expansion_is_refused(client: TestClient, name: str, root: str) -> None:
    answer = post(client, (name, BOMB.replace("{root}", root).encode()))
    assert answer.status_code == 400
    assert answer.json()["key"] == "course"
    assert "amplification" in answer.json()["error"]
    assert "/tmp" not in answer.json()["error"]  # the message names the upload, not the server's files


@pytest.mark.parametrize(("name", "content"), [("junk.fit", bytes(range(256)) * 40), ("junk.csv", b"\xff\xfe\x00a,b"),
                                               ("course.exe", b"MZ"), ("empty.gpx", b"")])  # fmt: skip
def test_junk_is_refused_with_a_400(client: TestClient, name: str, content: bytes) -> None:
    answer = post(client, (name, content))
    assert answer.status_code == 400, answer.text
    assert answer.json()["key"] == "course"


def test_a_fit_file_failing_its_checksum_names_the_field_that_reads_it_anyway(client: TestClient) -> None:
    course = Path(__file__).parent.parent / "data" / "broken" / "header-crc.fit"
    refused = post(client, course, "0:02:00", resolution="5")
    assert refused.status_code == 400, refused.text
    assert refused.json()["key"] == "course"
    assert "fails its checksum (CRC)" in refused.json()["error"]
    assert "ignore_crc=1" in refused.json()["error"]
    assert "--ignore-crc" not in refused.json()["error"]  # the command line's flag is not the page's
    answer = post(client, course, "0:02:00", resolution="5", ignore_crc="1")
    assert answer.status_code == 200, answer.text
    assert answer.json()["time_s"] == pytest.approx(120.0, rel=TIME_RTOL)


@pytest.mark.parametrize(
    ("file_format", "media_type", "opening"),
    [("json", "application/json", b"{"), ("fit", "application/vnd.ant.fit", b".FIT"),
     ("fit-course", "application/vnd.ant.fit", b".FIT"), ("gpx", "application/gpx+xml", b"<?xml"),
     ("csv", "text/csv; charset=utf-8", b"distance_m"), ("html", "text/html; charset=utf-8", b"<!DOCTYPE html>")],
)  # fmt: skip
def test_each_format_has_its_content_type(
    client: TestClient, circle: Path, file_format: str, media_type: str, opening: bytes
) -> None:
    answer = post(client, circle, format=file_format)
    assert answer.status_code == 200, answer.text
    assert answer.headers["content-type"] == media_type
    head = answer.content[8:12] if file_format.startswith("fit") else answer.content[: len(opening)]
    assert head == opening
    assert service.FORMATS[file_format].filename in answer.headers["content-disposition"]


def test_the_view_has_the_route_and_downloads(client: TestClient, circle: Path) -> None:
    answer = post(client, circle, "6:00", format="view", downloads="1")
    assert answer.status_code == 200
    view = answer.json()
    assert view["plan"]["time_s"] == pytest.approx(360.0)
    route = view["route"]
    assert not route["synthetic"]
    assert min(route["latitude_deg"]) > 52.19
    assert max(route["latitude_deg"]) < 52.22
    assert view["segments"]["rows"]
    assert view["headline"][0][0] == "distance"
    for file_format, link in view["downloads"].items():
        download = client.get(link)
        assert download.status_code == 200
        assert download.headers["content-type"] == service.FORMATS[file_format].media_type
    assert client.get(link.replace(link.split("/")[3], "0" * 32)).status_code == 404


def test_a_solve_over_the_budget_is_cut_off_with_a_504(circle: Path) -> None:
    with TestClient(create_app(max_seconds=0.001)) as hurried:
        answer = post(hurried, circle)
    assert answer.status_code == 504
    assert "0.001 s" in answer.json()["error"]


def test_an_unforeseen_error_is_a_500_without_traceback(
    client: TestClient, circle: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(*args: object) -> None:
        raise RuntimeError("secret internals")

    monkeypatch.setattr(service, "plan_course", broken)
    answer = post(client, circle, "6:05")  # a time no other test asks for: a request made before has its answer kept
    assert answer.status_code == 500
    assert answer.json() == {"error": "internal error; the server's log has the details"}


def test_the_page_is_self_contained(client: TestClient) -> None:
    page = client.get("/")
    assert page.status_code == 200
    assert page.headers["content-type"].startswith("text/html")
    assert 'id="course-file"' in page.text
    assert 'id="plan-button"' in page.text
    assert "<script src" not in page.text
    assert "http://" not in page.text
    assert "https://" not in page.text
    assert client.get("/api/examples/korita-zbevnica.gpx").content.startswith(b"<?xml")
    assert client.get("/api/examples/nothing.gpx").status_code == 404


def test_a_course_read_once_is_kept_for_the_next_request(circle: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with TestClient(create_app()) as fresh:
        assert post(fresh, circle).status_code == 200
        courses = fresh.app.state.server.courses
        deadline = time.monotonic() + 30.0  # read again by the server in the background
        while not len(courses) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert len(courses) == 1

        def unreadable(*args: object) -> None:
            raise AssertionError("the course was read again")

        monkeypatch.setattr(service, "import_upload", unreadable)  # the forked worker inherits it
        again = post(fresh, circle, "6:10")
        assert again.status_code == 200, again.text
        assert again.json()["time_s"] == pytest.approx(370.0)


def _plan_fields(answer: object) -> dict[str, object]:
    """What a plan is, without the solver's record (its seconds differ from solve to solve)."""
    plan = answer.json()  # type: ignore[attr-defined]
    return {key: plan[key] for key in ("time_s", "energy_j", "lagrange_multiplier", "phases", "profile")}


def test_the_slider_re_plan_is_the_fresh_plan(
    client: TestClient, circle: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the slider's path: the course read once and kept by the server, then a request made again kept whole
    with TestClient(create_app()) as slider:
        assert post(slider, circle, "6:40").status_code == 200
        courses = slider.app.state.server.courses
        deadline = time.monotonic() + 30.0
        while not len(courses) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert len(courses) == 1
        moved = post(slider, circle, "6:50")  # planned from the kept course
        assert moved.status_code == 200, moved.text
        fresh = post(client, circle, "6:50")  # another server, which reads the file in its worker
        assert fresh.status_code == 200, fresh.text
        assert _plan_fields(moved) == _plan_fields(fresh)

        def unplannable(*args: object) -> None:
            raise AssertionError("planned again")

        monkeypatch.setattr(service, "plan_course", unplannable)  # a worker would inherit it
        back = post(slider, circle, "6:50")  # the slider back at 6:50: the same verified plan, not planned again
        assert back.status_code == 200, back.text
        assert back.content == moved.content
        assert post(slider, circle, "6:55").status_code == 500  # a new time is planned (and here fails)


def test_the_view_names_the_uploaded_course(client: TestClient, circle: Path) -> None:
    answer = post(client, ("my ride.gpx", circle.read_bytes()), "6:00", format="view")
    assert answer.status_code == 200, answer.text
    assert answer.json()["course"]["name"] == "my ride"


@pytest.mark.slow
def test_the_slider_re_plans_from_the_last_plan_and_gets_the_cold_plan(circle: Path) -> None:
    # the collocation engine's path (the circle alone would be the exact engine's): 6:40, then the slider at 6:50
    with TestClient(create_app()) as slider, TestClient(create_app()) as cold:
        assert post(slider, circle, "6:40", method="collocation").status_code == 200
        assert len(slider.app.state.server.warm_starts) == 1
        moved = post(slider, circle, "6:50", method="collocation", preview="1")  # the slider dragged to 6:50
        fresh = post(cold, circle, "6:50", method="collocation")
        released = post(slider, circle, "6:50", method="collocation")  # let go there: planned as the command does
        for answer in (moved, fresh, released):
            assert answer.status_code == 200, answer.text
        warm_plan, cold_plan = moved.json(), fresh.json()
        assert "warm_start" in warm_plan["solver"]
        assert warm_plan["solver"]["preview"] is True
        assert "warm_start" not in cold_plan["solver"]
        assert "preview" not in cold_plan["solver"]
        assert warm_plan["verification"]
        assert abs(warm_plan["verification"]["time_error_s"]) <= TIME_RTOL * 410.0  # re-simulated, checked
        assert warm_plan["time_s"] == pytest.approx(410.0, rel=1e-6)
        assert warm_plan["energy_j"] == pytest.approx(cold_plan["energy_j"], rel=1e-4)
        assert _plan_fields(released) == _plan_fields(fresh)  # the release is the cold plan, not a re-plan
        # a time beyond the reach of the last plan: the cold path's answer
        too_fast, cold_too_fast = (post(server, circle, "3:00", method="collocation", preview="1")
                                   for server in (slider, cold))  # fmt: skip
        assert too_fast.status_code == cold_too_fast.status_code == 422
        assert too_fast.json() == cold_too_fast.json()


@pytest.mark.slow
def test_a_preview_on_a_coarser_grid_is_a_verified_plan_warm_started_apart_from_the_plan(circle: Path) -> None:
    # the page's slider: a plan on the 10 m grid, previews on a 40 m grid while dragged, the plan on release
    with TestClient(create_app()) as slider:
        first = post(slider, circle, "6:40", method="collocation", resolution="10")
        preview = post(slider, circle, "6:50", method="collocation", resolution="40", preview="1")
        dragged = post(slider, circle, "7:00", method="collocation", resolution="40", preview="1")
        released = post(slider, circle, "7:00", method="collocation", resolution="10")
        assert len(slider.app.state.server.warm_starts) == 2  # one for each grid
    for answer in (first, preview, dragged, released):
        assert answer.status_code == 200, answer.text
    preview_plan, dragged_plan, released_plan = preview.json(), dragged.json(), released.json()
    for plan, time_s in ((preview_plan, 410.0), (dragged_plan, 420.0), (released_plan, 420.0)):
        assert plan["time_s"] == pytest.approx(time_s, rel=1e-6)
        assert abs(plan["verification"]["time_error_s"]) <= TIME_RTOL * time_s  # re-simulated, checked
    steps = [max(b - a for a, b in itertools.pairwise(plan["profile"]["distance_m"]))
             for plan in (preview_plan, released_plan)]  # fmt: skip
    assert steps[0] == pytest.approx(40.0, rel=1e-3)  # the coarse grid
    assert steps[1] == pytest.approx(10.0, rel=1e-3)
    # a coarse preview never starts from a fine plan; the plan on release starts from none
    assert "warm_start" not in preview_plan["solver"]
    assert warm_from_s(dragged_plan) == pytest.approx(410.0, abs=1.0)  # the preview at 6:50
    assert "warm_start" not in released_plan["solver"]


@pytest.mark.slow
def test_a_preview_starts_from_the_kept_plan_of_the_nearest_time(circle: Path) -> None:
    # a slider dragged out to 7:30 and back to 6:45: the preview at 6:45 starts from the plan at 6:40
    with TestClient(create_app()) as slider:
        answers = [post(slider, circle, target, method="collocation", **fields) for target, fields in
                   (("6:40", {}), ("7:30", {"preview": "1"}), ("6:45", {"preview": "1"}))]  # fmt: skip
        kept = next(iter(slider.app.state.server.warm_starts._entries.values()))
    for answer in answers:
        assert answer.status_code == 200, answer.text
    far, back = answers[1].json(), answers[2].json()
    assert warm_from_s(far) == pytest.approx(400.0, abs=1.0)
    assert warm_from_s(back) == pytest.approx(400.0, abs=1.0)  # not the preview at 7:30
    assert back["time_s"] == pytest.approx(405.0, rel=1e-6)
    assert abs(back["verification"]["time_error_s"]) <= TIME_RTOL * 405.0
    assert sorted(target for target, _ in kept) == [400.0, 405.0, 450.0]


def warm_from_s(plan: dict[str, Any]) -> float:
    """The time of the plan a re-plan started from [s] (the solver's ``warm_start`` says it, the launch left out)."""
    found = re.search(r"target ([0-9.]+) s", plan["solver"]["warm_start"])
    assert found is not None, plan["solver"]["warm_start"]
    return float(found.group(1))


def test_nothing_is_left_in_the_temporary_directory(
    circle: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # every kind of answer: a plan, each file with the view's downloads, bad input, a hostile file, infeasible, cut off
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", scratch)  # inherited by the forked workers
    with TestClient(create_app(max_seconds=300.0, max_workers=2), raise_server_exceptions=False) as fresh:
        bomb = ("bomb.gpx", BOMB.replace("{root}", "gpx").encode())
        answers = [post(fresh, circle, "6:00"), post(fresh, circle, "6:00", rider="[rider"), post(fresh, bomb),
                   post(fresh, circle, "0:03:00")]  # fmt: skip
        view = post(fresh, circle, "6:10", format="view", downloads="1")
        assert view.status_code == 200, view.text
        answers += [fresh.get(link) for link in view.json()["downloads"].values()]
        assert [answer.status_code for answer in answers] == [200, 400, 400, 422] + [200] * len(service.FORMATS)
        deadline = time.monotonic() + 30.0  # the course read again for the cache, in the background
        while not len(fresh.app.state.server.courses) and time.monotonic() < deadline:
            time.sleep(0.1)
    with TestClient(create_app(max_seconds=0.001)) as hurried:
        assert post(hurried, circle).status_code == 504
    assert sorted(path.name for path in scratch.iterdir()) == []


def test_the_fastest_ride_s_view_has_the_balance_of_w_prime_for_its_plot(client: TestClient, circle: Path) -> None:
    # the page draws a fourth plot, W' against distance, from profile.w_prime_balance_j
    rider = PAPER_RIDER.replace("max_power_w = 906", "max_power_w = 906\ncritical_power_w = 300\nw_prime_j = 15000")
    answer = post(client, circle, "fastest", rider=rider, format="view")
    assert answer.status_code == 200, answer.text
    view = answer.json()
    balance = view["profile"]["w_prime_balance_j"]
    assert len(balance) == len(view["profile"]["distance_m"]) == len(view["route"]["power_w"])
    assert balance[0] == pytest.approx(15000.0)
    assert min(balance) >= -1e-3 * 15000.0
    assert balance[-1] < 0.1 * 15000.0  # the fastest ride spends W'
    assert view["plan"]["phases"]


FORECAST = Path(__file__).resolve().parents[1] / "data" / "open-meteo-westerly.json"


@pytest.mark.slow  # plans in a forecast wind, iterated on the passage times
def test_a_plan_in_a_weather_file_is_the_cli_s(client: TestClient, circle: Path, tmp_path: Path) -> None:
    answer = client.post("/api/plan", files={"course": (circle.name, circle.read_bytes()),
                                             "weather": ("forecast.json", FORECAST.read_bytes())},
                         data={"rider": PAPER_RIDER, "target": "6:00", "start": "2026-06-01T09:00"})  # fmt: skip
    assert answer.status_code == 200, answer.text
    web = answer.json()
    cli = cli_plan(tmp_path, circle, "--time", "6:00", "--weather", str(FORECAST), "--start", "2026-06-01T09:00")
    still = cli_plan(tmp_path, circle, "--time", "6:00")
    assert web["solver"]["weather"] == {**cli["solver"]["weather"], "forecast": "forecast.json"}  # not the server path
    assert web["energy_j"] == pytest.approx(cli["energy_j"], rel=1e-9)
    assert web["profile"]["wind_tail_mps"] == pytest.approx(cli["profile"]["wind_tail_mps"], rel=1e-9)
    assert web["energy_j"] != pytest.approx(still["energy_j"], rel=1e-3)  # the forecast's wind was ridden in


@pytest.mark.parametrize(
    ("weather", "fields", "key", "words"),
    [(FORECAST.read_bytes(), {}, "start", "needs the start"),
     (FORECAST.read_bytes(), {"start": "2026-06-03T09:00"}, "start", "outside the hours"),
     (FORECAST.read_bytes(), {"start": "2026-06-01T09:00", "wind": "3@90"}, "wind", "gives the wind"),
     (b"{not json", {"start": "2026-06-01T09:00"}, "weather", "the weather file"),
     (b'{"hourly": {}}', {"start": "2026-06-01T09:00"}, "weather", "hourly"),
     (None, {"start": "2026-06-01T09:00"}, "start", "with a weather file only")],
)  # fmt: skip
def test_a_bad_weather_file_or_start_is_a_400_naming_it(
    client: TestClient, circle: Path, weather: bytes | None, fields: dict[str, str], key: str, words: str
) -> None:
    files = {"course": (circle.name, circle.read_bytes())}
    if weather is not None:
        files["weather"] = ("forecast.json", weather)
    answer = client.post("/api/plan", files=files, data={"rider": PAPER_RIDER, "target": "6:00", **fields})
    assert answer.status_code == 400, answer.text
    assert answer.json()["key"] == key
    assert words in answer.json()["error"]
    assert "/tmp" not in answer.json()["error"]
    assert "weather.json" not in answer.json()["error"]
