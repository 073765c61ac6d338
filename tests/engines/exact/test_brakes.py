"""Braking into the finish in the exact engine: a descent to B with a low finishing speed.

Coasting backwards from B falls to the floor on the descent, so without brakes
no ride reaches B at ``v_B``; with brakes the exact ride leaves the cruise
coasting, brakes at full force from where the adjoint turns positive, and
agrees with the collocation engine, which knows nothing of that structure.
"""

from __future__ import annotations

import numpy as np
import pytest

import optivelo as ov
from tests.engines.agreement import Agreement, assert_agree

LENGTH_M = 3000.0
DESCENT_START_M = 2000.0
BRAKING_MPS2 = 3.0


def descent_course(grade: float) -> ov.Course:
    """Flat, then a smooth descent of ``grade`` over the last kilometre."""
    x = np.linspace(0.0, LENGTH_M, 61)
    slope = grade * 0.5 * (1.0 + np.tanh((x - DESCENT_START_M) / 150.0))
    h = np.concatenate([[0.0], np.cumsum(0.5 * (slope[1:] + slope[:-1]) * np.diff(x))])
    return ov.Course.from_samples(x, h)


def descent_problem(grade: float, brakes: bool) -> ov.Problem:
    return ov.Problem(
        descent_course(grade),
        ov.Rider(80.0, 900.0, brake_deceleration_mps2=BRAKING_MPS2 if brakes else None),
        ov.Resistance.constant(0.18, 3.2),
        ov.Boundary(5.0 / 3.6, 18.0 / 3.6),
        ov.Objective.min_energy(LENGTH_M / (32.0 / 3.6)),
    )


@pytest.fixture(scope="module")
def braked() -> ov.Plan:
    return ov.solve(descent_problem(-0.03, brakes=True), "exact")


def test_without_brakes_the_finish_cannot_be_reached_slowly_enough() -> None:
    with pytest.raises((ov.NotAdmissibleError, ov.InfeasibleError)):
        ov.solve(descent_problem(-0.03, brakes=False), "exact")


@pytest.mark.slow  # the braked finish: about 25 s of CPU
def test_braked_finish_coasts_then_brakes_at_full_force(braked: ov.Plan) -> None:
    kinds = [phase.kind for phase in braked.phases]
    assert kinds[-3:] == ["cruise", "coast", "brake"]
    brake = braked.phase("brake")[0]
    assert brake.end_m == LENGTH_M
    x = braked.profile["distance_m"]
    force = braked.profile["brake_force_n"]
    on = (x > brake.start_m) & (x <= brake.end_m)
    assert np.all(force[on] == pytest.approx(80.0 * BRAKING_MPS2))
    assert np.all(force[x < brake.start_m] == 0.0)  # only where the finish forces it
    assert braked.profile["speed_mps"][-1] == pytest.approx(18.0 / 3.6, abs=1e-3)
    assert braked.time_s == pytest.approx(LENGTH_M / (32.0 / 3.6), abs=1e-3)


@pytest.mark.slow  # the braked finish: about 25 s of CPU
def test_brake_work_is_the_kinetic_and_potential_energy_given_up(braked: ov.Plan) -> None:
    """Over the brake phase the kinetic and potential energy given up, less drag and rolling, is the brakes' work.

    That work is the full brake force over the phase's length; the rider's energy
    does not change there. (``brake_work_j`` is eq. 12's remainder, so it is
    checked against the brake force, not against the split it comes from.)
    """
    p = braked.profile
    brake = braked.phase("brake")[0]
    x = p["distance_m"]
    i, j = int(np.searchsorted(x, brake.start_m)), x.size - 1
    m = 80.0
    given_up = (
        0.5 * m * (p["speed_mps"][i] ** 2 - p["speed_mps"][j] ** 2)
        + m * 9.81 * (p["elevation_m"][i] - p["elevation_m"][j])
        - (p["drag_work_j"][j] - p["drag_work_j"][i])
        - (p["rolling_work_j"][j] - p["rolling_work_j"][i])
    )
    full_force_work = 80.0 * BRAKING_MPS2 * (brake.end_m - brake.start_m)
    assert given_up == pytest.approx(full_force_work, rel=1e-6)
    assert p["energy_j"][j] == p["energy_j"][i]
    assert p["brake_work_j"][j] == pytest.approx(full_force_work, rel=1e-6)


MEASURED = Agreement(energy_rtol=4.6e-6, time_rtol=6e-12, multiplier_rtol=9.0e-6, switch_m=1.70, onset_m=0.20)
"""Collocation against exact on the braked finish, measured on 2026-12-18 (``tests.engines.agreement.measure``):
the brake onset within 0.20 m since the refined mesh grades its switching points from 0.2 m by 1.5 (it was
5 mm, and the switches 0.33 m, on the grading from 2 cm by 1.1; the energy agreed to 5.8e-6 then)."""


@pytest.mark.slow  # the braked finish: about 25 s of CPU
def test_braked_finish_agrees_with_collocation(braked: ov.Plan) -> None:
    pytest.importorskip("casadi")
    collocated = ov.solve(descent_problem(-0.03, brakes=True), "collocation")
    assert braked.energy_j <= collocated.energy_j * (1.0 + 1e-6)
    assert collocated.phase("brake"), "collocation brakes too"
    assert_agree(braked, collocated, MEASURED.times(), onset_kind="brake")
