"""How long the web page's target-time slider takes to re-plan a 40 km course, through ``POST /api/plan``.

    python benchmarks/bench_web.py                          # the 41 km Edge 810 recording, as the page does it
    python benchmarks/bench_web.py --steps 10 200
    python benchmarks/bench_web.py --course fig2 --targets 1:00:00 1:01:00 1:02:00 1:03:00
    python benchmarks/bench_web.py --cold                   # the same, every plan cold (no warm starts kept)
    python benchmarks/bench_web.py --preview-step 40        # the drag previews on a coarser grid than the plan's

The requests are the page's (``format=view``), in its order, through the framework's test client:

``first plan``
    the Plan button: the file read in the worker, the plan with every download rendered;
``slider drag``
    a preview at each new time while the slider is dragged (``preview=1``), on the plan's grid as the
    page asks (or on ``--preview-step``'s): the course kept by the server, no downloads, each re-planned
    from the previous plan on its grid to the preview's looser IPOPT tolerance
    (:mod:`optivelo.engines.collocation.warm`) where the collocation engine runs, unless ``--cold``
    (on a grid of its own, the first preview is planned cold);
``slider release``
    the time the slider is let go at, on the plan's grid, with its downloads (answered once the plan
    is made; the worker writes the files after), planned as ``optivelo plan`` plans it;
    ``files written`` adds the wait for the HTML report's link;
``slider back``
    a time already planned, answered from the server's kept answers.

Each row gives the median wall time from the request to the answer, and the median CPU
time of the worker process (for a request with downloads, its files included; ``os.times``
of the children), which depends less on what else runs on the machine; then each request's
engine, its seconds, and for the collocation engine its IPOPT iterations (``w`` marking a
warm solve, ``p`` a preview's).

Courses: ``edge810``, the 41 km recording
``tests/data/corpus/Edge810-Vector-2013-08-16-15-35-10.fit`` with a plain rider (80 kg,
CdA 0.30 m^2, Crr 0.004, 900 W, brakes at up to 3 m/s^2); ``ride``, the first 40 km of
the bundled road ride (``4078723797.fit``) as a GPX file, the same rider; ``fig2``, the
paper's 40 km valley course (Fig. 2) as a CSV file with the paper's rider, where the
exact engine applies. The engine is ``auto``. Not a test: timings depend on the machine
and what else runs on it.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
import warnings
from pathlib import Path

from optivelo import maronski1994_fig2
from optivelo.io.bundled import bundled_course_path
from optivelo.io.courses import read_track
from optivelo.web.app import BoundedCache, create_app

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from starlette.testclient import TestClient

PLAIN_RIDER = (
    "[rider]\nmass_kg = 80\nmax_power_w = 900\nbrake_deceleration_mps2 = 3\n\n[resistance]\ncda_m2 = 0.3\ncrr = 0.004\n"
)
RIDERS = {
    "edge810": PLAIN_RIDER,
    "ride": PLAIN_RIDER,
    "fig2": "[rider]\nweight_n = 750\nmax_power_w = 906\n\n[resistance]\n"
    "drag_coefficient_kg_per_m = 0.189\nrolling_force_n = 5\n",
}
EDGE810 = Path(__file__).resolve().parents[1] / "tests" / "data" / "corpus" / "Edge810-Vector-2013-08-16-15-35-10.fit"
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


def course_file(name: str, folder: Path) -> Path:
    """The course file of ``--course``."""
    if name == "edge810":
        return EDGE810
    return (forty_km_gpx if name == "ride" else fig2_csv)(folder)


def timed(
    client: TestClient, course: Path, rider: str, target: str, step_m: float, downloads: bool, files: bool = False
) -> tuple[float, float, str]:
    """Wall and worker CPU seconds of one request of the page, and the engine with its own seconds (or the error).

    A request without ``downloads`` is a preview (the slider dragged), as the page sends it.
    """
    fields = {"rider": rider, "target": target, "resolution": str(step_m), "format": "view"}
    fields["downloads" if downloads else "preview"] = "1"
    before = os.times()
    started = time.perf_counter()
    answer = client.post("/api/plan", files={"course": (course.name, course.read_bytes())}, data=fields)
    if files and answer.status_code == 200:
        client.get(answer.json()["downloads"]["html"])
    seconds = time.perf_counter() - started
    if downloads and answer.status_code == 200:  # the worker's CPU is counted once it has written the files
        client.get(answer.json()["downloads"]["html"])
    after = os.times()
    cpu = after.children_user + after.children_system - before.children_user - before.children_system
    body = answer.json()
    if answer.status_code != 200:
        return seconds, cpu, f"{answer.status_code} {body}"
    solver = body["plan"]["solver"]
    solves = solver.get("solves", [])
    iterations = "+".join(f"{solve['iterations']}{'p' if solve.get('preview') else 'w' if solve.get('warm') else ''}"
                          for solve in solves)  # fmt: skip
    engine = f"{solver['method']} {solver['seconds']:.2f} s"
    return seconds, cpu, engine + (f" ({iterations} it.)" if iterations else "")


def report(label: str, rows: list[tuple[float, float, str]]) -> None:
    """One line: the median wall and CPU seconds of ``rows``, and each request's engine."""
    wall = statistics.median(row[0] for row in rows)
    cpu = statistics.median(row[1] for row in rows)
    engines = "; ".join(f"{row[0]:.1f} s wall, {row[2]}" for row in rows)
    print(f"{label:15s} median {wall:6.2f} s wall, {cpu:6.2f} s worker CPU over {len(rows)} ({engines})", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--course", choices=RIDERS, default="edge810", help="the course (default: %(default)s)")
    parser.add_argument("--steps", type=float, nargs="+", default=[10.0], help="grid steps to try [m] (the page's: 10)")
    parser.add_argument(
        "--targets", nargs="+", default=["1:30:00", "1:31:00", "1:32:00", "1:33:00", "1:34:00"],
        help="the first plan's time, then the slider's times while dragged; let go at the last",
    )  # fmt: skip
    parser.add_argument("--cold", action="store_true", help="keep no warm starts: every plan made cold")
    parser.add_argument("--preview-step", type=float, help="grid step of the drag previews [m] (default: the plan's)")
    args = parser.parse_args()
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}, OMP_NUM_THREADS="
          f"{os.environ.get('OMP_NUM_THREADS', 'unset')}, {'cold' if args.cold else 'warm starts kept'}")  # fmt: skip
    rider = RIDERS[args.course]
    with tempfile.TemporaryDirectory() as folder, TestClient(create_app(max_seconds=900.0)) as client:
        if args.cold:
            client.app.state.server.warm_starts = BoundedCache(0)  # type: ignore[attr-defined]
        course = course_file(args.course, Path(folder))
        for step_m in args.steps:
            first, *dragged = args.targets
            print(f"{course.name}, {step_m:g} m grid:")
            report("first plan", [timed(client, course, rider, first, step_m, True)])
            preview_m = args.preview_step or step_m
            print(f"drag previews on a {preview_m:g} m grid:")
            report("slider drag", [timed(client, course, rider, target, preview_m, False) for target in dragged])
            report("slider release", [timed(client, course, rider, dragged[-2], step_m, True)])
            report("files written", [timed(client, course, rider, dragged[-1], step_m, True, files=True)])
            report("slider back", [timed(client, course, rider, target, preview_m, False) for target in dragged])
        print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
