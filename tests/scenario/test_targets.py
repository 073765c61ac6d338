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
