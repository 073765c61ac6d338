"""The time budget (optivelo.budget): a deadline that ends the work with a clear error, never a hang."""

from __future__ import annotations

import threading
import time

import pytest

from optivelo.budget import remaining_s, time_budget
from optivelo.errors import BudgetExceededError, InputError, SolverError


def spin(seconds: float) -> None:
    """Busy Python work for ``seconds`` (the timer interrupts it between bytecodes)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


def test_the_budget_stops_the_work_and_says_how_to_change_it() -> None:
    start = time.monotonic()
    with pytest.raises(BudgetExceededError, match=r"the solve exceeded --max-seconds=0\.2") as caught, time_budget(0.2):
        spin(5.0)
    assert time.monotonic() - start < 2.0
    assert isinstance(caught.value, SolverError)
    assert caught.value.max_seconds == 0.2
    assert remaining_s() is None


def test_work_within_the_budget_is_left_alone() -> None:
    with time_budget(5.0, "the plan"):
        spin(0.05)
        left = remaining_s()
    assert left is not None
    assert 4.0 < left < 5.0
    spin(0.1)  # the timer is disarmed after the block


def test_an_inner_budget_ends_first_and_the_outer_resumes() -> None:
    def nested() -> None:
        with time_budget(0.6, "outer"):
            with pytest.raises(BudgetExceededError, match="inner"), time_budget(0.1, "inner"):
                spin(5.0)
            assert remaining_s() is not None
            spin(5.0)

    with pytest.raises(BudgetExceededError, match="outer"):
        nested()


@pytest.mark.parametrize("seconds", [0.0, -1.0, float("nan"), float("inf")])
def test_a_budget_must_be_a_positive_time(seconds: float) -> None:
    with pytest.raises(InputError, match="max_seconds"), time_budget(seconds):
        pass


def test_outside_the_main_thread_the_budget_is_only_passed_on() -> None:
    seen: list[float | None] = []

    def work() -> None:
        with time_budget(0.1):
            spin(0.3)  # no timer in this thread: no error
            seen.append(remaining_s())

    thread = threading.Thread(target=work)
    thread.start()
    thread.join()
    assert seen == [0.0]


def dispatcher_returning_with(error: Exception) -> None:
    """What numba's dispatcher raises when the timer's exception is set inside a compiled call: a SystemError."""
    try:
        raise error
    except Exception as cause:
        raise SystemError("CPUDispatcher(<function law_cells>) returned a result with an exception set") from cause


def test_a_budget_spent_inside_compiled_code_ends_with_the_budget_error() -> None:
    spent = BudgetExceededError("the command exceeded --max-seconds=2 (max_seconds)", 2.0)
    with pytest.raises(BudgetExceededError, match="exceeded --max-seconds=2"), time_budget(5.0):
        dispatcher_returning_with(spent)


def test_another_system_error_passes_unchanged() -> None:
    with pytest.raises(SystemError), time_budget(5.0):
        dispatcher_returning_with(ValueError("not the budget"))


def lost_in_compiled_code(seconds: float) -> None:
    """Work stopped by the budget whose exception is lost on the way out, as a compiled function may lose it."""
    try:
        spin(seconds)
    except BudgetExceededError:
        raise SystemError("CPUDispatcher(<function law_cells>) returned a result with an exception set") from None


def test_a_system_error_once_the_budget_is_spent_is_the_budget_error() -> None:
    with pytest.raises(BudgetExceededError, match=r"exceeded --max-seconds=0\.1"), time_budget(0.1):
        lost_in_compiled_code(5.0)
