"""The command line: ``optivelo solve``, ``optivelo example``, exit codes and outputs."""

from __future__ import annotations

import contextlib
import importlib.metadata
import io
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import optivelo
from optivelo import InfeasibleError, cli

# The paper's rider on a 4 km version of the Fig. 2 route (valley 40 m deep) at 40 km/h: a solve in well under 1 s.
SHORT_TOML = f"""
[course]
builtin = "maronski1994-fig2"
length_m = 4000
hill_height_m = 40

[rider]
weight_n = 750
max_power_w = 906

[resistance]
drag_coefficient_kg_per_m = 0.189
rolling_force_n = 5

[boundary]
start_speed_mps = {5 / 3.6!r}
end_speed_mps = {55 / 3.6!r}

[objective]
kind = "min-energy"
time_s = 360
"""

CONTRACT_PROFILE_KEYS = ("distance_m", "speed_mps", "time_s", "power_w", "power_setting", "elevation_m")


def write_scenario(path: Path, text: str = SHORT_TOML) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def solved(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, Path]:
    """Exit code, stdout and JSON path of one ``optivelo solve --json`` run."""
    directory = tmp_path_factory.mktemp("cli")
    scenario = write_scenario(directory / "short.toml")
    out = directory / "out" / "plan.json"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = cli.main(["solve", str(scenario), "--method", "exact", "--json", str(out)])
    return code, stdout.getvalue(), out


def test_solve_exits_zero_and_prints_the_summary(solved: tuple[int, str, Path]) -> None:
    code, stdout, out = solved
    assert code == 0
    assert "maronski1994-fig2: 4.000 km" in stdout
    assert "0:06:00.0" in stdout
    assert "40.0 km/h" in stdout
    assert "cruise" in stdout
    assert f"wrote {out}" in stdout


def test_solve_writes_the_contract_json(solved: tuple[int, str, Path]) -> None:
    _, _, out = solved
    plan = json.loads(out.read_text(encoding="utf-8"))
    for key in ("time_s", "energy_j", "lagrange_multiplier", "phases", "profile", "solver"):
        assert key in plan
    assert plan["time_s"] == pytest.approx(360.0, rel=1e-9)
    assert plan["solver"]["method"] == "exact"
    assert [p["kind"] for p in plan["phases"]] == ["max-power", "cruise", "max-power"]
    assert set(plan["phases"][0]) >= {"kind", "start_m", "end_m"}
    profile = plan["profile"]
    sizes = {len(profile[key]) for key in CONTRACT_PROFILE_KEYS}
    assert len(sizes) == 1
    assert profile["distance_m"][0] == 0.0
    assert profile["distance_m"][-1] == 4000.0


def test_failed_solve_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = write_scenario(tmp_path / "rushed.toml", SHORT_TOML.replace("time_s = 360", "time_s = 60"))
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    code = cli.main(["solve", str(scenario), "--json", str(out), "--plot", str(png)])
    assert code == 1
    captured = capsys.readouterr()
    assert captured.err.startswith("error: ")
    assert "objective.time_s" in captured.err
    assert captured.out == ""
    assert not out.exists()
    assert not png.exists()
    assert list(tmp_path.iterdir()) == [scenario]


@pytest.mark.parametrize(
    ("text", "named"),
    [
        (SHORT_TOML + "\n[pace]\nsteady = true\n", "pace"),
        (SHORT_TOML.replace("weight_n = 750", 'weight_n = "750"'), "rider.weight_n"),
        (SHORT_TOML.replace("[rider]", "[rider"), "not valid TOML"),
    ],
)
def test_bad_scenario_exits_two(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, named: str) -> None:
    scenario = write_scenario(tmp_path / "bad.toml", text)
    out = tmp_path / "plan.json"
    assert cli.main(["solve", str(scenario), "--json", str(out)]) == 2
    assert named in capsys.readouterr().err
    assert not out.exists()


def test_missing_scenario_exits_two(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["solve", str(tmp_path / "nowhere.toml")]) == 2
    assert "no such scenario file" in capsys.readouterr().err


def test_unknown_method_exits_two(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = write_scenario(tmp_path / "short.toml")
    assert cli.main(["solve", str(scenario), "--method", "guess"]) == 2
    assert "method" in capsys.readouterr().err


def test_solve_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("optivelo.outputs.plotting")
    scenario = write_scenario(tmp_path / "short.toml")
    png = tmp_path / "plan.png"
    assert cli.main(["solve", str(scenario), "--plot", str(png)]) == 0
    assert png.read_bytes().startswith(b"\x89PNG")
    assert f"wrote {png}" in capsys.readouterr().out


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"optivelo {optivelo.__version__}"


def test_no_command_exits_two(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([]) == 2
    assert "usage:" in capsys.readouterr().err


def test_python_m_optivelo() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "optivelo", "--version"], capture_output=True, text=True, check=False, timeout=60
    )
    assert result.returncode == 0
    assert optivelo.__version__ in result.stdout


def _ended(code: str) -> subprocess.CompletedProcess[str]:
    """Run ``code`` in a fresh interpreter that ends by :func:`optivelo.cli.end_process`, its output buffered."""
    environment = {key: value for key, value in os.environ.items() if key != "PYTHONUNBUFFERED"}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False, timeout=60,
                          env=environment)  # fmt: skip


def test_end_process_flushes_runs_exit_handlers_and_keeps_the_code() -> None:
    """Block-buffered output (a pipe) and the exit handlers survive the skipped teardown; the code is the one given."""
    result = _ended(
        "import atexit, sys\n"
        "from optivelo.cli import end_process\n"
        "atexit.register(lambda: print('handler ran'))\n"
        "sys.stdout.write('x' * 100000)\n"
        "sys.stderr.write('said')\n"
        "end_process(3)\n"
    )
    assert result.returncode == 3
    assert result.stdout == "x" * 100000 + "handler ran\n"
    assert result.stderr == "said"


def test_end_process_waits_for_a_running_thread() -> None:
    """Where another thread still runs, the process exits as Python does: after that thread's work."""
    result = _ended(
        "import threading, time\n"
        "from optivelo.cli import end_process\n"
        "threading.Thread(target=lambda: (time.sleep(0.3), print('thread done', flush=True))).start()\n"
        "end_process(0)\n"
    )
    assert (result.returncode, result.stdout) == (0, "thread done\n")


def test_end_process_with_its_output_gone_says_so_in_the_code() -> None:
    """Output that cannot be flushed at the end: exit code 120, as Python's own exit gives; a failure keeps its code."""
    for given, expected in ((0, cli.EXIT_OUTPUT_LOST), (2, 2)):
        result = _ended(
            "import os, sys\n"
            "from optivelo.cli import end_process\n"
            "sys.stdout.write('x' * 100)\n"
            "os.close(sys.stdout.fileno())\n"
            f"end_process({given})\n"
        )
        assert (result.returncode, result.stdout) == (expected, "")


def test_the_program_ends_through_end_process() -> None:
    """``python -m optivelo`` and the ``optivelo`` script both run :func:`optivelo.cli.run`."""
    import optivelo.__main__ as program

    assert program.run is cli.run
    entry = importlib.metadata.entry_points(group="console_scripts", name="optivelo")
    assert [point.value for point in entry] == ["optivelo.cli:run"]


def test_cap_threads_sets_only_what_the_user_left_unset() -> None:
    environment = {"OPENBLAS_NUM_THREADS": "4", "PATH": "/bin"}
    cli.cap_threads(environment)
    assert environment == {"OPENBLAS_NUM_THREADS": "4", "OMP_NUM_THREADS": "1", "PATH": "/bin"}


def test_the_command_line_runs_on_one_thread_unless_told() -> None:
    """In a fresh process, ``main`` sets the unset thread counts before numpy loads; a user's setting stays."""
    code = (
        "import contextlib, io, json, os, sys\n"
        "from optivelo.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    main(['--version'])\n"
        f"names = {cli.THREAD_VARIABLES!r}\n"
        "print(json.dumps({'numpy': 'numpy' in sys.modules, **{k: os.environ.get(k) for k in names}}))"
    )
    environment = {k: v for k, v in os.environ.items() if k not in cli.THREAD_VARIABLES}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60,
                            env={**environment, "OMP_NUM_THREADS": "2"})  # fmt: skip
    assert json.loads(result.stdout) == {"numpy": False, "OMP_NUM_THREADS": "2", "OPENBLAS_NUM_THREADS": "1"}


class StubResult:
    """Stands in for an example's result, recording what the CLI asks of it."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, Any]] = []

    def summary(self) -> str:
        return "stub summary"

    def to_json(self, path: str) -> None:
        self.calls.append(("json", path))

    def plot(self, path: str) -> None:
        self.calls.append(("plot", path))


class StubExample:
    description = "a stand-in"

    def __init__(self, error: Exception | None = None) -> None:
        self.result = StubResult()
        self.error = error

    def run(self) -> StubResult:
        if self.error is not None:
            raise self.error
        return self.result


def test_example_list(capsys: pytest.CaptureFixture[str]) -> None:
    examples = pytest.importorskip("optivelo.studies.examples")
    assert cli.main(["example", "--list"]) == 0
    out = capsys.readouterr().out
    for name in examples.EXAMPLES:
        assert name in out


@pytest.mark.parametrize("argv", [["example", "no-such-example"], ["example"]])
def test_example_unknown_or_missing_name(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    examples = pytest.importorskip("optivelo.studies.examples")
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ")
    for name in examples.EXAMPLES:
        assert name in err


def test_example_runs_then_writes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    examples = pytest.importorskip("optivelo.studies.examples")
    stub = StubExample()
    monkeypatch.setitem(examples.EXAMPLES, "stub", stub)
    out, png = str(tmp_path / "stub.json"), str(tmp_path / "stub.png")
    assert cli.main(["example", "stub", "--json", out, "--plot", png]) == 0
    assert "stub summary" in capsys.readouterr().out
    assert stub.result.calls == [("json", out), ("plot", png)]


def test_failed_example_writes_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    examples = pytest.importorskip("optivelo.studies.examples")
    stub = StubExample(InfeasibleError("too fast"))
    monkeypatch.setitem(examples.EXAMPLES, "stub", stub)
    assert cli.main(["example", "stub", "--json", str(tmp_path / "stub.json")]) == 1
    assert capsys.readouterr().err == "error: too fast\n"
    assert stub.result.calls == []
