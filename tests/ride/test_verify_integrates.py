"""The verification integrates the program itself: a program or a profile off by 1 % fails its check.

Each test changes one thing the plan claims by 1 % and leaves the rest as the
engine returned it: the program (the verification must ride it, not take the
plan's speeds as given), or the speeds of the profile (they must be compared
with a ride of the program, not with themselves).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import optivelo as ov
from optivelo.ride.simulate import ControlLaw, PowerProgram, ProgramSegment
from optivelo.ride.verify import verify_plan

SCALE = 0.99
"""The power setting, and the profile's speeds, scaled by this [-]: 1 % off."""


def scaled(segment: ProgramSegment, scale: float) -> ProgramSegment:
    """A segment whose power setting is ``scale`` times its own, its law's too where it has one."""
    law = segment.setting_function
    if isinstance(law, ControlLaw):
        own, weight = law, law.of_weight
        law = ControlLaw(
            lambda x: scale * own.point(x),
            lambda x: scale * own.array(x),
            None if weight is None else (lambda w: scale * weight(w)),
        )
    elif law is not None:
        given = law
        law = lambda x: scale * given(x)  # noqa: E731
    return replace(segment, power_setting=scale * np.asarray(segment.power_setting), setting_function=law)


def test_the_plan_as_returned_passes(fig3_plan: ov.Plan) -> None:
    report = verify_plan(fig3_plan)
    assert report["time_error_s"] <= 1e-6 * fig3_plan.time_s
    assert report["speed_error_mps"] <= 1e-3


def test_a_program_one_percent_weaker_fails_its_check(fig3_plan: ov.Plan) -> None:
    weaker = PowerProgram(tuple(scaled(s, SCALE) for s in fig3_plan.program.segments))
    with pytest.raises(ov.VerificationError, match="disagrees with its re-simulation"):
        verify_plan(replace(fig3_plan, program=weaker))


def test_a_cruise_one_percent_weaker_fails_its_check(fig3_plan: ov.Plan) -> None:
    """The cruise alone (its law read from the verification's own ``m g h'(x)``) changed: still caught."""
    segments = fig3_plan.program.segments
    assert any(isinstance(s.setting_function, ControlLaw) for s in segments)
    weaker = PowerProgram(
        tuple(scaled(s, SCALE) if isinstance(s.setting_function, ControlLaw) else s for s in segments)
    )
    with pytest.raises(ov.VerificationError, match="disagrees with its re-simulation"):
        verify_plan(replace(fig3_plan, program=weaker))


def test_a_profile_one_percent_slower_fails_its_speed_check(fig3_plan: ov.Plan) -> None:
    profile = dict(fig3_plan.profile, speed_mps=SCALE * fig3_plan.profile["speed_mps"])
    with pytest.raises(ov.VerificationError, match="speed disagrees"):
        verify_plan(replace(fig3_plan, profile=profile))
