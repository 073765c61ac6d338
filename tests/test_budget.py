"""The time budget (optivelo.budget): a deadline that ends the work with a clear error, never a hang."""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import optivelo as ov
from optivelo.budget import remaining_s, time_budget, timer_armed, timer_held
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


def ride_compiled_cells(seconds: float) -> int:
    """Ride 50,000 flat cells in the compiled kernel over and over for ``seconds`` (once at least): how many rides."""
    from optivelo.model.kernels import power_table
    from optivelo.ride.dopri_kernel import dopri_cells

    cells = 50_000
    row = np.array([0.189, 0.0, 0.0, 5.0, 0.0, 0.0, 1.0, 0.0])  # d, wind, F_0, F_1, m g h', eta, B
    inputs = np.broadcast_to(row, (cells, 6, 8)).copy()
    table = power_table(ov.Rider(76.5, 906.0))
    assert table is not None
    rides, end = 0, time.monotonic() + seconds
    while rides == 0 or time.monotonic() < end:
        dopri_cells(np.full(cells, 1.0), inputs, 76.5, np.array([10.0, 0.0, 0.0, 0.0, 0.0]), *table, 1.0, 40.0,
                    1e-9, np.full(5, 1e-9), np.zeros((cells, 7, 5)))  # fmt: skip
        rides += 1
    return rides


def test_a_budget_spent_in_compiled_calls_ends_with_the_budget_error() -> None:
    ride_compiled_cells(0.0)  # compiled (or loaded from numba's cache) before the budget
    start = time.monotonic()
    with pytest.raises(BudgetExceededError, match=r"exceeded --max-seconds=0\.3"), time_budget(0.3):
        ride_compiled_cells(10.0)
    assert time.monotonic() - start < 3.0


def test_a_compiled_call_is_held_from_the_timer_only_under_an_armed_budget() -> None:
    assert not timer_armed()
    with time_budget(5.0):
        assert timer_armed()
        with timer_held():
            assert signal.SIGALRM in signal.pthread_sigmask(signal.SIG_BLOCK, ())
        assert signal.SIGALRM not in signal.pthread_sigmask(signal.SIG_BLOCK, ())
    assert not timer_armed()


def test_a_budget_spent_while_another_thread_takes_the_timer_s_signal_ends_with_the_budget_error() -> None:
    """The signal is blocked in the calling thread only: another thread may take it, and Python then runs the
    handler in the main thread inside numba's own Python code during a call (a SystemError around the budget's
    error, seen in the full suite)."""
    ride_compiled_cells(0.0)
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)  # started before any hold: the signal is not blocked in it
    other.start()
    try:
        for _ in range(3):
            with pytest.raises(BudgetExceededError, match=r"exceeded --max-seconds=0\.2"), time_budget(0.2):
                ride_compiled_cells(10.0)
    finally:
        stop.set()
        other.join()


def test_raise_if_spent_raises_only_a_spent_budget_s_error() -> None:
    from optivelo.budget import raise_if_spent

    raise_if_spent()  # no budget in force
    with time_budget(5.0, "the plan"):
        raise_if_spent()

    def spent_under_a_held_timer() -> None:
        with time_budget(0.3, "outer"), timer_held():  # the timer's signal held back: only the check can tell
            spin(0.4)
            raise_if_spent()

    with pytest.raises(BudgetExceededError, match="outer exceeded"):
        spent_under_a_held_timer()


def test_a_budget_spent_while_reading_a_fit_file_ends_with_the_budget_error_not_a_corrupt_file() -> None:
    """The reader reports what fitdecode raises as a corruption; the budget's error is not one."""
    from optivelo.io.fit import read_fit_pieces

    path = Path(__file__).parent / "data" / "corpus" / "Edge810-Vector-2013-08-16-15-35-10.fit"  # 0.3 s to read
    with pytest.raises(BudgetExceededError, match=r"exceeded --max-seconds=0\.02"), time_budget(0.02):
        read_fit_pieces(path)


def test_a_budget_spent_inside_ipopt_ends_with_the_budget_error_not_an_ipopt_stop(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """CasADi turns the timer's error raised inside IPOPT into an interrupt (NonIpopt_Exception_Thrown).

    It writes a warning of the interrupt to the standard error, which is left out.
    """
    from optivelo.engines.collocation import CollocationOptions
    from optivelo.engines.collocation.transcription import Transcription
    from optivelo.studies.examples import maronski1994_fig3_problem

    problem = maronski1994_fig3_problem()
    mesh = np.linspace(problem.course.start_m, problem.course.end_m, 20_001)  # IPOPT needs several seconds
    transcription = Transcription(problem, CollocationOptions())
    start = time.monotonic()
    with pytest.raises(BudgetExceededError, match=r"exceeded --max-seconds=1\.5"), time_budget(1.5):
        transcription.solve(mesh, None)
    assert time.monotonic() - start < 10.0
    assert "KeyboardInterrupt" not in capsys.readouterr().err


def read_as_gpxpy_does() -> None:
    """A reader that makes an InputError of whatever its library raised while parsing: gpxpy wraps every error."""
    try:
        spin(5.0)
    except BudgetExceededError:
        raise InputError("course", "not a readable GPX file") from None


def test_an_error_made_of_the_timer_s_inside_the_body_is_the_budget_s() -> None:
    with pytest.raises(BudgetExceededError, match=r"max-seconds=0\.01"), time_budget(0.01, "the plan"):
        read_as_gpxpy_does()


def test_an_input_error_before_the_budget_is_spent_stays_an_input_error() -> None:
    with pytest.raises(InputError, match="not a readable GPX file"), time_budget(10.0, "the plan"):
        raise InputError("course", "not a readable GPX file")


def swallow_the_timer() -> None:
    """Work during which the timer's error is lost, as Python ignores an error raised in a ``__del__``."""
    with contextlib.suppress(BudgetExceededError):
        spin(5.0)


def test_work_that_ends_after_the_budget_having_swallowed_its_timer_is_cut_off() -> None:
    with pytest.raises(BudgetExceededError, match=r"max-seconds=0\.01"), time_budget(0.01, "the plan"):
        swallow_the_timer()


def test_work_that_ends_within_the_budget_is_not_cut_off() -> None:
    with time_budget(10.0, "the plan"):
        spin(0.01)
