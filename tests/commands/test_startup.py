"""Start-up: ``import optivelo``, ``optivelo --version`` and ``--help`` import no heavy module.

A test of structure, not of time (the time is measured by ``benchmarks/bench_startup.py``):
each check runs in a fresh interpreter and reads its ``sys.modules``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import optivelo

HEAVY_MODULES = (
    "numpy",
    "scipy",
    "casadi",
    "matplotlib",
    "pandas",
    "rich",
    "pyproj",
    "fitdecode",
    "garmin_fit_sdk",
    "gpxpy",
    "joblib",
    "dask",
    "starlette",
    "uvicorn",
    "multiprocessing",
    "optivelo.engines",
    "optivelo.model",
    "optivelo.web",
)
"""Modules that must wait until a command runs: NumPy alone takes 0.1-0.4 s to import."""

COMMANDS = ("solve", "example", "plan", "calibrate", "fitness", "sweep", "serve")


def heavy_modules_after(code: str) -> list[str]:
    """Run ``code`` in a fresh interpreter; give the heavy modules it imported."""
    probe = (
        "import contextlib, io, json, sys\n"
        f"{code}\n"
        f"heavy = {HEAVY_MODULES!r}\n"
        "print(json.dumps(sorted(n for n in sys.modules if n in heavy or n.startswith(tuple(h + '.' for h in heavy)))))"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=120)
    return sorted({name.split(".")[0] if not name.startswith("optivelo.") else ".".join(name.split(".")[:2])
                   for name in json.loads(result.stdout.splitlines()[-1])})  # fmt: skip


def test_import_optivelo_is_light() -> None:
    assert heavy_modules_after("import optivelo") == []


def test_import_cli_is_light() -> None:
    assert heavy_modules_after("import optivelo.cli") == []


@pytest.mark.parametrize("arguments", [["--version"], ["--help"], *([command, "--help"] for command in COMMANDS)])
def test_version_and_help_are_light(arguments: list[str]) -> None:
    code = (
        "from optivelo.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        f"    assert main({arguments!r}) == 0\n"
    )
    assert heavy_modules_after(code) == []


def test_public_names_resolve_on_first_use() -> None:
    from optivelo.model.problem import Problem

    assert optivelo.Problem is Problem
    for name in optivelo.__all__:
        assert getattr(optivelo, name).__name__ == name
        assert name in dir(optivelo)


def test_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'Problme'"):
        _ = optivelo.Problme  # type: ignore[attr-defined]


def test_reading_a_course_imports_only_what_it_needs() -> None:
    """A FIT file is read by fitdecode alone; the heading is smoothed without scipy.signal (nor scipy.stats);
    nothing of the outputs (pandas, matplotlib, Garmin's SDK) is loaded before the solve."""
    path = Path(__file__).parent.parent / "data" / "corpus" / "Edge810-Vector-2013-08-16-15-35-10.fit"
    unwanted = ["scipy.signal", "scipy.stats", "pandas", "matplotlib", "garmin_fit_sdk"]
    code = (
        "import json, sys\n"
        "from optivelo.io.courses import DEFAULT_CLEANING, import_course\n"
        f"assert import_course({str(path)!r}, cleaning=DEFAULT_CLEANING).course.length_m > 30000.0\n"
        f"print(json.dumps([name for name in {unwanted!r} if name in sys.modules]))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert json.loads(result.stdout.splitlines()[-1]) == []


def test_the_exports_load_garmins_sdk_only_to_write_a_fit_file() -> None:
    assert "garmin_fit_sdk" not in heavy_modules_after("import optivelo.outputs.exports")


@pytest.mark.parametrize(
    ("rider", "told"),
    [("[rider]\nmass_kg = -80\nmax_power_w = 900\n[resistance]\ncda_m2 = 0.3\ncrr = 0.004\n", "rider.mass_kg"),
     ("[rider]\nmass_kg = 80\nmax_power_w = 900\n[resistance]\ncda_m2 = 0.3\ncr = 0.004\n", "resistance.cr")],
)  # fmt: skip
def test_a_bad_rider_file_is_told_before_the_engines_or_the_readers_load(
    tmp_path: Path, rider: str, told: str
) -> None:
    """``optivelo plan`` checks the rider file's names and values first: no engine, reader nor scipy is loaded."""
    path = tmp_path / "rider.toml"
    path.write_text(rider, encoding="utf-8")
    course = Path(__file__).parent.parent / "data" / "corpus" / "Edge810-Vector-2013-08-16-15-35-10.fit"
    arguments = ["plan", str(course), "--rider", str(path), "--time", "1:30:00"]
    code = (
        "from optivelo.cli import main\n"
        "with contextlib.redirect_stderr(io.StringIO()) as err, contextlib.redirect_stdout(io.StringIO()):\n"
        f"    assert main({arguments!r}) != 0\n"
        f"assert {told!r} in err.getvalue(), err.getvalue()\n"
    )
    assert [name for name in heavy_modules_after(code) if name not in ("numpy", "optivelo.model")] == []


@pytest.mark.slow
@pytest.mark.parametrize("target", [["--time", "1:30:00"], ["--energy", "611.608kJ"]])
def test_a_plan_of_a_recorded_course_loads_no_scipy_optimize_integrate_or_interpolate(
    tmp_path: Path, target: list[str]
) -> None:
    """Problems 1 and 2 of a 41 km recording from standing plan without scipy.optimize, .integrate or .interpolate.

    Those took some 0.2 s to load (scipy.optimize above all, which scipy.integrate and scipy.interpolate
    bring): the fields' PCHIP is :mod:`optivelo.model.pchip`, the launch from standing compiled, and the
    roots of the first guess and the constant-power baseline :mod:`optivelo.brent`'s.
    """
    rider = tmp_path / "rider.toml"
    rider.write_text("[rider]\nmass_kg = 80\nmax_power_w = 900\n[resistance]\ncda_m2 = 0.3\ncrr = 0.004\n")
    course = Path(__file__).parent.parent / "data" / "corpus" / "Edge810-Vector-2013-08-16-15-35-10.fit"
    arguments = ["plan", str(course), "--rider", str(rider), *target, "--json", str(tmp_path / "plan.json")]
    code = (
        "import contextlib, io, json, sys\n"
        "from optivelo.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        f"    assert main({arguments!r}) == 0\n"
        "names = ('scipy.optimize', 'scipy.integrate', 'scipy.interpolate')\n"
        "print(json.dumps([name for name in names if name in sys.modules]))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    assert json.loads(result.stdout.splitlines()[-1]) == []
    assert json.loads((tmp_path / "plan.json").read_text())["time_s"] > 0.0
