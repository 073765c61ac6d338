"""The multiplier search's path ends against the pieces built in full, and the plans against main's figures.

:meth:`~optivelo.engines.exact.paths.PathBuilder.ends` computes each piece's end
(time, energy, work) from the boundary arcs' state at the two switching points and
a uniform cruise in closed form, without building the pieces; the reference is the
pieces themselves (:meth:`~optivelo.engines.exact.paths.PathBuilder.pieces`), summed
node by node as the plan is.
"""

from __future__ import annotations

import numpy as np
import pytest

import optivelo as ov
from optivelo.engines.exact.family import MieleFamily
from optivelo.engines.exact.paths import OutOfRangeError, PieceEnd
from tests.helpers import paper_problem


def _problems() -> dict[str, ov.Problem]:
    """Fig. 3 (uniform: the closed-form cruise) and Fig. 3 in a tail wind that varies (the cruise law's pieces)."""
    gusts = ov.Field.from_function(lambda x: 2.0 * np.sin(2.0 * np.pi * x / 9000.0))
    return {"fig3": paper_problem(), "varying wind": paper_problem(wind=ov.Wind.along(gusts))}


@pytest.mark.parametrize("name", list(_problems()))
@pytest.mark.parametrize("scale", [0.8, 1.0, 1.3])
def test_ends_equal_the_built_pieces(name: str, scale: float) -> None:
    family = MieleFamily(_problems()[name])
    multiplier = 518.0 * scale
    try:
        path = family.path(multiplier)
    except OutOfRangeError:
        pytest.skip("the cruise is not admissible at this multiplier")
    built = [PieceEnd.of(piece) for piece in path.pieces]
    assert [end.kind for end in path.ends] == [end.kind for end in built]
    for end, reference in zip(path.ends, built, strict=True):
        np.testing.assert_allclose(end.end, reference.end, rtol=1e-12, atol=1e-9)
        assert end.top_speed_mps == pytest.approx(reference.top_speed_mps, rel=1e-12)
    assert path.time_s == pytest.approx(sum(float(p.state[1, -1]) for p in path.pieces), rel=1e-12)
    assert path.energy_j == pytest.approx(sum(float(p.state[2, -1]) for p in path.pieces), rel=1e-12)


@pytest.mark.parametrize(("hill_height_m", "answers_seen"), [(100.0, {True, False}), (1_500.0, {False})])
def test_the_grade_extremes_tell_whether_the_cruise_holds_at_every_node_as_every_node_does(
    hill_height_m: float, answers_seen: set[bool]
) -> None:
    """``holds_on_grid`` (the setting at the steepest climb and descent) against the setting at every node.

    From 2 to 25 m/s over Fig. 2's valley 100 m deep the cruise holds at moderate speeds and
    not where the drag needs more than ``N``; 1,500 m deep (12 % grades) the descents need braking at every speed.
    """
    from dataclasses import replace

    from optivelo.engines.exact.paths import SETTING_SLACK
    from optivelo.model.course import maronski1994_fig2

    base = paper_problem()
    family = MieleFamily(replace(base, course=maronski1994_fig2(hill_height_m=hill_height_m)))
    grid = family.grid
    answers = set()
    for speed in np.linspace(2.0, 25.0, 47):
        _, setting = family.setting_on_cruise(grid, np.full(grid.shape, speed), 518.0)
        every_node = bool(np.all((setting <= 1.0 + SETTING_SLACK) & (setting >= -SETTING_SLACK)))
        assert family.holds_on_grid(float(speed)) == every_node
        answers.add(every_node)
    assert answers == answers_seen
