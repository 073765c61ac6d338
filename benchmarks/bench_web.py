"""How long the web page's target-time slider takes to re-plan a 40 km course, through ``POST /api/plan``.

    python benchmarks/bench_web.py                          # the first 40 km of the bundled FIT ride
    python benchmarks/bench_web.py --steps 50 100 200
    python benchmarks/bench_web.py --course fig2 --steps 10 --targets 1:00:00 1:01:00 1:02:00

``ride``: the first 40 km of the bundled road ride (``4078723797.fit``, barometric
elevation), written as a GPX file; the rider is 80 kg, CdA 0.30 m^2, Crr 0.004, 900 W,
with brakes. ``fig2``: the paper's 40 km valley course (Fig. 2) as a CSV file, with the
paper's rider (750 N, 906 W, d = 0.189 kg/m, F = 5 N), where the exact engine applies.
Each row is one request as the slider sends it
(``format=view``, no downloads), timed from the request to the answer, with the
parsed course already in the server's cache (the first request, which reads the
file, is timed apart). The engine is ``auto``: on a real course that is the
collocation engine. Not a test: timings depend on the machine and what else runs on it.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
import warnings
from pathlib import Path

from optivelo import maronski1994_fig2
from optivelo.io.bundled import bundled_course_path
from optivelo.io.courses import read_track
from optivelo.web.app import create_app

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from starlette.testclient import TestClient

RIDERS = {
    "ride": "[rider]\nmass_kg = 80\nmax_power_w = 900\n\n[resistance]\ncda_m2 = 0.3\ncrr = 0.004\n",
    "fig2": "[rider]\nweight_n = 750\nmax_power_w = 906\n\n[resistance]\n"
    "drag_coefficient_kg_per_m = 0.189\nrolling_force_n = 5\n",
}
LENGTH_M = 40_000.0


def forty_km_gpx(folder: Path) -> Path:
    """The first 40 km of the bundled FIT ride as a GPX file."""
    track = read_track(bundled_course_path("4078723797.fit"))
    keep = track.distance_m <= LENGTH_M
    points = "".join(
        f'<trkpt lat="{a:.7f}" lon="{o:.7f}"><ele>{e:.1f}</ele></trkpt>'
        for a, o, e in zip(track.latitude_deg[keep], track.longitude_deg[keep], track.elevation_m[keep], strict=True)
    )
    path = folder / "ride-40km.gpx"
    path.write_text(f'<?xml version="1.0"?><gpx version="1.1"><trk><trkseg>{points}</trkseg></trk></gpx>')
    return path


def fig2_csv(folder: Path) -> Path:
    """The paper's Fig. 2 course on a 10 m grid as a CSV file."""
    course = maronski1994_fig2()
    x = course.distance_m
    rows = "".join(f"{s:.3f},{h:.6f}\n" for s, h in zip(x, course.elevation_m(x), strict=True))
    path = folder / "fig2.csv"
    path.write_text("distance_m,elevation_m\n" + rows)
    return path


def timed(client: TestClient, course: Path, rider: str, target: str, step_m: float) -> tuple[float, str]:
    """Seconds for one slider request, and the engine with its own seconds (or the error)."""
    started = time.perf_counter()
    answer = client.post(
        "/api/plan",
        files={"course": (course.name, course.read_bytes())},
        data={"rider": rider, "target": target, "resolution": str(step_m), "format": "view"},
    )
    seconds = time.perf_counter() - started
    body = answer.json()
    if answer.status_code != 200:
        return seconds, f"{answer.status_code} {body}"
    solver = body["plan"]["solver"]
    return seconds, f"{solver['method']} {solver['seconds']:.2f} s of it"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--course", choices=RIDERS, default="ride", help="the 40 km course (default: %(default)s)")
    parser.add_argument("--steps", type=float, nargs="+", default=[50.0, 200.0], help="grid steps to try [m]")
    parser.add_argument("--targets", nargs="+", default=["1:20:00", "1:22:00", "1:24:00"], help="slider positions")
    args = parser.parse_args()
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}")
    with tempfile.TemporaryDirectory() as folder, TestClient(create_app(max_seconds=600.0)) as client:
        course = (forty_km_gpx if args.course == "ride" else fig2_csv)(Path(folder))
        rider = RIDERS[args.course]
        for step_m in args.steps:
            first, method = timed(client, course, rider, args.targets[0], step_m)
            print(f"step {step_m:5.0f} m: first request (reads the file) {first:6.2f} s ({method})")
            for target in args.targets[1:]:
                seconds, method = timed(client, course, rider, target, step_m)
                print(f"step {step_m:5.0f} m: slider to {target}: {seconds:6.2f} s ({method})")


if __name__ == "__main__":
    main()
