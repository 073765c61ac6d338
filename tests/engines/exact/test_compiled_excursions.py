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


def test_compiled_braked_finish_is_closer_than_the_scipy_path_was(monkeypatch: pytest.MonkeyPatch) -> None:
    """One shot of coasting and braking into B at the plan's multiplier and exit point.

    Where the brakes go on (``p = 0``) is sensitive to the adjoint's error: at the
    engines' tolerance scipy's DOP853 (an RMS error norm) put it 0.5 mm off, and
    ``v(B)`` 2.7e-4 m/s. The compiled cells (the largest component's error) at the same
    tolerance agree with DOP853 at a hundred times tighter tolerances to 1e-5 m and m/s, t and E at B to 1e-8.
    """
    from optivelo.engines.exact import steep
    from optivelo.engines.exact.brakes import shoot_finish
    from optivelo.engines.exact.cruise import cruise_speed_at
    from tests.engines.exact.test_brakes import descent_problem

    compiled_problem = descent_problem(-0.03, brakes=True)
    python_problem = replace(
        compiled_problem, rider=replace(compiled_problem.rider, max_power_w=lambda v: np.full(np.shape(v), 900.0))
    )
    plan = ov.solve(compiled_problem, "exact")
    multiplier = plan.solver["lagrange_multiplier_w"]
    speed = cruise_speed_at(compiled_problem, 0.0, multiplier)
    exit_m = plan.phase("coast")[0].start_m
    compiled = shoot_finish(compiled_problem, multiplier, lambda x: speed, exit_m)
    monkeypatch.setattr(steep, "ADJOINT_RTOL", steep.ADJOINT_RTOL / 100.0)
    monkeypatch.setattr(steep, "ADJOINT_ATOL", steep.ADJOINT_ATOL / 100.0)
    reference = shoot_finish(python_problem, multiplier, lambda x: speed, exit_m)
    assert [a.brake_force_n for a in compiled.arcs] == [a.brake_force_n for a in reference.arcs] == [0.0, 240.0]
    assert compiled.arcs[1].start_m == pytest.approx(reference.arcs[1].start_m, abs=1e-5)
    assert compiled.residual_mps == pytest.approx(reference.residual_mps, abs=1e-5)
    end = compiled_problem.course.end_m
    assert compiled.state(end)[1:3, 0] == pytest.approx(reference.state(end)[1:3, 0], rel=1e-8)  # t and E at B
