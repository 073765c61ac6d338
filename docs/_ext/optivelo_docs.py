"""Sphinx helpers of the optivelo documentation.

* :func:`figure_scraper`: sphinx-gallery's image scraper for the figures optivelo
  draws. optivelo's plotting functions return :class:`matplotlib.figure.Figure`
  objects that pyplot does not know, so the default scraper would miss them: this
  one saves every figure an example's code block leaves in its namespace.
* At ``builder-inited`` the reference pages' tables are generated from the code
  itself (the scenario keys, the rider file's sections, the ``--help`` of every
  command) into ``reference/_generated/``, so the reference cannot drift from
  what the program accepts.
"""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

__all__ = ["figure_scraper", "setup"]

_SCRAPED: set[int] = set()
COMMANDS = ("example", "solve", "plan", "calibrate", "sweep", "fitness", "serve")
"""The commands whose ``--help`` is put into the reference (those the program has)."""
HELP_COLUMNS = "88"


def figure_scraper(block: Any, block_vars: dict[str, Any], gallery_conf: dict[str, Any]) -> str:
    """Save the figures a gallery code block left in the example's namespace; give their rST."""
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst

    figures = [value for value in block_vars["example_globals"].values() if isinstance(value, Figure)]
    paths = []
    for figure in figures:
        if id(figure) in _SCRAPED:
            continue
        _SCRAPED.add(id(figure))
        path = next(block_vars["image_path_iterator"])
        figure.savefig(path, dpi=100)
        paths.append(path)
    return figure_rst(paths, gallery_conf["src_dir"])


def _write_if_changed(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` unless it holds it already (so Sphinx does not rebuild for nothing)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.is_file() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def _key_table(title: str, rows: Iterable[tuple[str, str]]) -> str:
    """An rST list-table of keys and their meanings."""
    lines = [f".. list-table:: {title}", "   :header-rows: 1", "   :widths: 30 70", "", "   * - key", "     - meaning"]
    for key, meaning in rows:
        lines += [f"   * - ``{key}``", f"     - {_escape(meaning)}"]
    return "\n".join(lines) + "\n\n"


def _escape(text: str) -> str:
    """Escape the characters rST would read as markup."""
    return text.replace("\\", "\\\\").replace("*", "\\*").replace("`", "\\`").replace("|", "\\|")


def scenario_keys_rst() -> str:
    """Per section of a scenario, its keys and their meanings, as :data:`SCHEMA` of the loader says."""
    from optivelo.scenario import loader

    schema: Mapping[str, Mapping[str, str]] = loader.SCHEMA
    required = loader.REQUIRED_SECTIONS
    parts = []
    for section, keys in schema.items():
        need = "required" if section in required else "optional"
        parts.append(_key_table(f"``[{section}]`` ({need})", keys.items()))
    return "".join(parts)


def bounds_rst() -> str:
    """The physical bounds of :mod:`optivelo.bounds`: per quantity, the valid range and what it is."""
    from optivelo import bounds

    lines = [".. list-table:: Physical bounds", "   :header-rows: 1", "   :widths: 30 35 35", "",
             "   * - quantity", "     - valid", "     - what"]  # fmt: skip
    for key, bound in bounds.BOUNDS.items():
        lines += [f"   * - ``{key}``", f"     - {_escape(bound.describe())}", f"     - {_escape(bound.what)}"]
    rules = (
        f"A course has at most {bounds.MAX_GRID_POINTS:,} grid points, checked before they are allocated; the "
        "message says how far to coarsen ``course.resolution_m``. A step of more than "
        f"{bounds.TELEPORT_STEP_M / 1000.0:g} km between consecutive points of a GPS file splits its track into "
        "parts, as a gap between its pieces does."
    )
    return "\n".join(lines) + "\n\n" + rules + "\n"


def rider_sections_rst() -> str:
    """The sections of a rider file and the keys of its own two sections."""
    from optivelo.scenario import planning

    sections = ", ".join(f"``[{name}]``" for name in planning.RIDER_SECTIONS)
    text = f"A rider file may hold the sections {sections}.\n\n"
    text += _key_table("``[atmosphere]``", planning.ATMOSPHERE_KEYS.items())
    surface = {
        "start_m": "where the stretch starts, the distance along the course in m",
        "end_m": "where the stretch ends in m",
        "crr": "the rolling resistance coefficient on the stretch",
    }
    text += _key_table("``[[surface]]`` (each)", ((key, surface.get(key, "")) for key in planning.SURFACE_KEYS))
    return text


def command_help(command: str | None) -> str | None:
    """The ``--help`` text of a command (of the program for ``None``); ``None`` if there is no such command."""
    from optivelo.cli import main

    arguments = ["--help"] if command is None else [command, "--help"]
    stream = io.StringIO()
    previous = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = HELP_COLUMNS
    try:
        with contextlib.redirect_stdout(stream), contextlib.redirect_stderr(io.StringIO()):
            code = main(arguments)
    finally:
        if previous is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = previous
    return stream.getvalue() if code == 0 else None


def cli_rst() -> str:
    """The reference of the command line: every command's ``--help``."""
    parts = [_help_section("``optivelo``", command_help(None) or "")]
    for command in COMMANDS:
        text = command_help(command)
        if text is not None:
            parts.append(f".. _cli-{command}:\n\n" + _help_section(f"``optivelo {command}``", text))
    return "\n".join(parts)


def _help_section(title: str, text: str) -> str:
    """A section of the command-line reference: a title and a ``--help`` text."""
    return f"{title}\n{'-' * len(title)}\n\n.. code-block:: text\n\n{_indent(text)}\n"


def _indent(text: str) -> str:
    return "".join(f"   {line}".rstrip() + "\n" for line in text.splitlines())


def _generate(app: Any) -> None:
    """Write the generated reference tables under ``reference/_generated/``."""
    folder = Path(app.srcdir) / "reference" / "_generated"
    _write_if_changed(folder / "scenario-keys.rst", scenario_keys_rst())
    _write_if_changed(folder / "rider-sections.rst", rider_sections_rst())
    _write_if_changed(folder / "bounds.rst", bounds_rst())
    _write_if_changed(folder / "cli.rst", cli_rst())


def _check_plan_json_page(app: Any) -> None:
    """Warn (an error under ``-W``) for an array of the plan profile that ``plan-json.rst`` leaves out."""
    from sphinx.util import logging

    from optivelo.ride.plan import OPTIONAL_PROFILE_KEYS, PROFILE_KEYS

    page = (Path(app.srcdir) / "reference" / "plan-json.rst").read_text(encoding="utf-8")
    for key in (*PROFILE_KEYS, *OPTIONAL_PROFILE_KEYS):
        if f"``{key}``" not in page:
            logging.getLogger(__name__).warning(
                "the plan's profile has %s, which reference/plan-json.rst leaves out", key
            )


def _check_api_page(app: Any) -> None:
    """Warn (an error under ``-W``) for a public name of ``optivelo.__all__`` that ``api.rst`` leaves out."""
    from sphinx.util import logging

    import optivelo

    listed = {line.strip() for line in (Path(app.srcdir) / "api.rst").read_text(encoding="utf-8").splitlines()}
    for name in sorted(set(optivelo.__all__) - listed):
        logging.getLogger(__name__).warning("optivelo.%s is public (in __all__) but not in api.rst", name)


def setup(app: Any) -> dict[str, Any]:
    """Register the generation of the reference tables."""
    app.connect("builder-inited", _generate)
    app.connect("builder-inited", _check_api_page)
    app.connect("builder-inited", _check_plan_json_page)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
