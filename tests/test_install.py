"""Installation: what optivelo imports is what a plain ``pip install`` brings.

The fast test reads every import of the package (module level and inside functions)
and checks that each third-party module belongs to a core dependency of
``pyproject.toml``, or to an extra for the few truly optional ones (Dask, Parquet, the web server).
The slow test installs the project into a fresh virtual environment with a plain
``pip install`` and plans a hilly course through ``method = "auto"`` there.
"""

from __future__ import annotations

import ast
import importlib.metadata
import os
import re
import subprocess
import sys
import tomllib
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "optivelo"

OPTIONAL_MODULES = {
    "dask": "dask",
    "distributed": "dask",
    "pyarrow": "parquet",
    "starlette": "web",
    "uvicorn": "web",
    "anyio": "web",
}
"""Third-party modules a plain install may lack, and the extra that brings each."""


def _requirement_name(requirement: str) -> str:
    """The normalised distribution name of a requirement such as ``dask[distributed]>=2024.1``."""
    name = re.match(r"[A-Za-z0-9._-]+", requirement)
    assert name is not None, requirement
    return re.sub(r"[-_.]+", "-", name.group(0)).lower()


def _third_party_imports() -> set[str]:
    """The top-level names of the modules the package imports that are neither its own nor the standard library's."""
    names = set()
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module is not None:
                names.add(node.module.split(".")[0])
    return {name for name in names if name != "optivelo" and name not in sys.stdlib_module_names}


def test_every_import_is_a_declared_dependency() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    core = {_requirement_name(requirement) for requirement in project["dependencies"]}
    extras = {name: {_requirement_name(r) for r in requirements}
              for name, requirements in project["optional-dependencies"].items()}  # fmt: skip
    distributions = importlib.metadata.packages_distributions()
    imported = _third_party_imports()
    assert {"casadi", "numpy", "scipy"} <= imported  # the scan sees the engines' imports
    for module in sorted(imported):
        names = {_requirement_name(name) for name in distributions.get(module, [module])}
        if module in OPTIONAL_MODULES:
            assert names & extras[OPTIONAL_MODULES[module]], f"{module} is not in the extra {OPTIONAL_MODULES[module]}"
        else:
            assert names & core, f"optivelo imports {module}, which is not a core dependency"


def test_casadi_is_a_core_dependency() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert "casadi" in {_requirement_name(requirement) for requirement in project["dependencies"]}


HILLY_SCENARIO = """
[course]
file = "korita-zbevnica.gpx"   # bundled: steep sections next to the start, which the exact engine refuses
part = 2
resolution_m = 200

[rider]
mass_kg = 80
max_power_w = 900
brake_deceleration_mps2 = 3.0

[resistance]
cda_m2 = 0.3
crr = 0.004

[boundary]
start_speed_mps = 1.389
end_speed_mps = 8.0

[objective]
kind = "min-time"
energy_j = 300000
"""


@pytest.mark.slow
def test_plain_install_plans_a_hilly_course_through_auto(tmp_path: Path) -> None:
    environment = tmp_path / "venv"
    venv.create(environment, with_pip=True)
    python = environment / "bin" / "python"
    clean = {key: value for key, value in os.environ.items() if key not in ("PYTHONPATH", "VIRTUAL_ENV")}
    subprocess.run(
        [python, "-m", "pip", "install", "--quiet", "--disable-pip-version-check", str(ROOT)],
        check=True, env=clean, cwd=tmp_path, timeout=1800, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    scenario = tmp_path / "hilly.toml"
    scenario.write_text(HILLY_SCENARIO, encoding="utf-8")
    result = subprocess.run(
        [environment / "bin" / "optivelo", "solve", scenario, "--method", "auto"],
        capture_output=True, text=True, env=clean, cwd=tmp_path, timeout=900, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "solver     collocation" in result.stdout
    location = subprocess.run(
        [python, "-c", "import optivelo; print(optivelo.__file__)"],
        capture_output=True, text=True, env=clean, cwd=tmp_path, check=True,
    ).stdout  # fmt: skip
    assert location.startswith(str(environment))  # the installed copy ran, not the sources
