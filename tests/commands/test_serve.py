"""``optivelo serve``: the message without the web extra, and a command line that does not load the web stack."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from optivelo.cli import main
from optivelo.commands import serve


def test_serve_without_the_web_extra_says_how_to_install_it(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "uvicorn", None)  # as if not installed: importing it raises ImportError
    assert main(["serve", "--port", "1"]) == 2
    assert "pip install 'optivelo[web]'" in capsys.readouterr().err


def test_the_command_line_does_not_import_the_web_stack() -> None:
    web = ("starlette", "uvicorn", "multipart")
    code = f"import sys, optivelo.cli; print(sorted(m for m in {web!r} if m in sys.modules))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert loaded.strip() == "[]"


def test_the_budget_of_serve_is_per_plan_not_of_the_command() -> None:
    # the command line stops a command after its max_seconds; the server must run on, each plan under the budget
    parser = argparse.ArgumentParser(prog="optivelo")
    serve.add_parser(parser.add_subparsers())
    args = parser.parse_args(["serve", "--max-seconds", "30"])
    assert getattr(args, "max_seconds", None) is None
    assert args.solve_seconds == 30.0
