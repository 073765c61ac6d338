"""The excursions' arcs on the compiled kernel (engines.exact.bang) against scipy's DOP853 on the Python rates.

A rider whose ``N(v)`` is a Python function keeps the scipy path (the kernel cannot
call it); the same constant ``N`` given as a number takes the compiled one. Both
solve the same problem, so their plans must agree to the integrators' tolerance.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import optivelo as ov
from optivelo.arrays import FloatArray
from tests.engines.exact.test_steep import problem_for
from tests.helpers import PAPER_MAX_POWER_W


def _constant_power(speed_mps: FloatArray) -> FloatArray:
    return np.full(np.shape(speed_mps), PAPER_MAX_POWER_W)


@pytest.mark.slow  # the scipy path: about 1 s of CPU
@pytest.mark.parametrize("name", ["descent-only", "steep-climb-near-start"])
def test_compiled_excursions_match_the_scipy_path(name: str) -> None:
    compiled_problem = problem_for(name)
    rider = compiled_problem.rider
    python_problem = replace(compiled_problem, rider=ov.Rider(rider.mass_kg, _constant_power))
    compiled, python = ov.solve(compiled_problem, "exact"), ov.solve(python_problem, "exact")
    assert [p.kind for p in compiled.phases] == [p.kind for p in python.phases]
    assert any(p.kind == "coast" for p in compiled.phases[1:-1])  # an excursion in the middle
    assert compiled.time_s == pytest.approx(python.time_s, rel=1e-9)
    assert compiled.energy_j == pytest.approx(python.energy_j, rel=1e-9)
    for ours, theirs in zip(compiled.phases, python.phases, strict=True):
        assert ours.start_m == pytest.approx(theirs.start_m, abs=1e-3)
