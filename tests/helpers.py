"""Shared builders for the tests: the paper's data (Maroński 1994, Fig. 2-3).

Imported as ``tests.helpers`` (``tests`` is a package, so pytest puts the repository root on
``sys.path``); fixtures built on these live in ``tests/conftest.py``.
"""

from __future__ import annotations

import os
import subprocess
import sys

import optivelo as ov

# Maroński (1994), the data of the first example (text before Fig. 3): v_A = 5 km/h,
# v_B = 55 km/h, G = 750 N, N = 906 W, d = 0.189 kg/m, F = 5 N.
PAPER_WEIGHT_N = 750.0
PAPER_MAX_POWER_W = 906.0
PAPER_DRAG_KG_PER_M = 0.189
PAPER_ROLLING_N = 5.0
PAPER_START_MPS = 5.0 / 3.6
PAPER_END_MPS = 55.0 / 3.6

PAPER_RIDER = f"""
[rider]
weight_n = {PAPER_WEIGHT_N:g}
max_power_w = {PAPER_MAX_POWER_W:g}

[resistance]
drag_coefficient_kg_per_m = {PAPER_DRAG_KG_PER_M:g}
rolling_force_n = {PAPER_ROLLING_N:g}
"""
"""The paper's rider (Fig. 3) as a rider file of ``optivelo plan``."""


def paper_problem(
    course: ov.Course | None = None,
    objective: ov.Objective | None = None,
    wind: ov.Wind | None = None,
    rider: ov.Rider | None = None,
    resistance: ov.Resistance | None = None,
    boundary: ov.Boundary | None = None,
) -> ov.Problem:
    """The Fig. 3 problem, with any part replaced."""
    return ov.Problem(
        course=course or ov.maronski1994_fig2(),
        rider=rider or ov.Rider.from_weight(PAPER_WEIGHT_N, PAPER_MAX_POWER_W),
        resistance=resistance or ov.Resistance.constant(PAPER_DRAG_KG_PER_M, PAPER_ROLLING_N),
        boundary=boundary or ov.Boundary(PAPER_START_MPS, PAPER_END_MPS),
        objective=objective or ov.Objective.min_energy(3600.0),
        wind=wind or ov.Wind.still(),
    )


def fork_tests_in_a_child(test_file: str, selection: str, forks_here: bool) -> str:
    """Run the fork tests of ``test_file`` (pytest's ``-k selection``) in a child pytest, none skipped; its output.

    In the whole suite other tests leave threads running, and the code under test does not fork
    then: its fork tests skip here and run in a fresh interpreter instead. Skips where this process
    forks (``forks_here``: the tests ran in it) or the platform does not.
    """
    import pytest

    if forks_here:
        pytest.skip("this process forks: the fork tests ran in it")
    if not hasattr(os, "fork") or sys.platform == "darwin":
        pytest.skip("no fork on this platform")
    command = [sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", test_file, "-k", selection]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "skipped" not in done.stdout, done.stdout
    return done.stdout
