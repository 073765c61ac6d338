"""``optivelo serve``: the message without the web extra, and a command line that does not load the web stack."""

from __future__ import annotations

import subprocess
import sys

import pytest

from optivelo.cli import main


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
