"""A goal as riders write it (optivelo.scenario.planning.parse_target): a time, an energy or 'fastest'."""

from __future__ import annotations

import pytest

from optivelo.errors import InputError
from optivelo.scenario.planning import parse_target


@pytest.mark.parametrize("text", ["soon", "90 minutes", "1h05"])
def test_a_goal_that_is_neither_time_nor_energy_names_all_three_forms(text: str) -> None:
    with pytest.raises(InputError, match=r"H:MM:SS .*kJ.*'fastest'") as caught:
        parse_target(text)
    assert caught.value.field == "target"


def test_a_mistyped_time_and_a_non_positive_energy_keep_their_own_messages() -> None:
    with pytest.raises(InputError, match="H:MM:SS, MM:SS or seconds"):
        parse_target("1:xx:00")
    with pytest.raises(InputError, match="target") as caught:
        parse_target("0kJ")
    assert "'fastest'" not in str(caught.value)


def test_the_three_forms_parse() -> None:
    assert parse_target("1:05:00").target == 3900.0
    assert parse_target("900kJ").target == 900e3
    assert parse_target(" Fastest ") is None


def test_a_target_time_too_long_for_a_short_course_names_that_time_and_its_limit() -> None:
    """A 5.7 m recording at 1 h: the refusal names the time given and the slowest ride, not the floor's key.

    It named ``boundary.min_speed_mps`` (never set by the user), at 0.0016 m/s: the free finish's
    placeholder speed, the target's average, had lowered the floor, and with it the limit.
    """
    from pathlib import Path

    from optivelo.errors import InfeasibleError
    from optivelo.model.problem import DEFAULT_MIN_SPEED_MPS, Objective
    from optivelo.scenario.planning import plan_course

    course = Path(__file__).parents[1] / "data" / "broken" / "activity-unexpected-eof.fit"
    rider = {"rider": {"mass_kg": 80.0, "max_power_w": 900.0}, "resistance": {"cda_m2": 0.3, "crr": 0.004}}
    with pytest.raises(InfeasibleError, match=r"the target time 1:00:00\.0 .* longer than the slowest") as caught:
        plan_course(course, rider, Objective.min_energy(3600.0))
    limit = caught.value.limit
    assert limit is not None
    assert 5.0 / DEFAULT_MIN_SPEED_MPS < limit < 6.0 / DEFAULT_MIN_SPEED_MPS  # 5.7 m at 5 km/h, the launch first
    assert f"at most 0:00:0{limit:.1f}" in str(caught.value)
