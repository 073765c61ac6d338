"""A time budget for a solve: a deadline after which the work stops with a clear answer, never a hang.

:func:`time_budget` arms a timer (``SIGALRM``, on POSIX in the main thread) that
raises :class:`~optivelo.errors.BudgetExceededError` in the code running when the
budget is spent; back ends that run long in C without returning to Python (IPOPT)
are told the time left by :func:`remaining_s`. Elsewhere (another thread, Windows)
the budget is only passed on to those back ends. A compiled (numba) call is held
from the timer (:func:`timer_held`, by :func:`~optivelo.model.kernels.compile_kernel`):
numba runs Python helpers of its own as a call returns, and an exception raised in
them would be lost to a ``SystemError``; the budget's error is raised as the call ends.

Examples
--------
>>> with time_budget(60.0):
...     0 < remaining_s() <= 60.0
True
>>> remaining_s() is None
True
"""

from __future__ import annotations

import argparse
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType

from optivelo.errors import BudgetExceededError, InputError

__all__ = [
    "DEFAULT_MAX_SECONDS",
    "add_max_seconds",
    "raise_if_spent",
    "remaining_s",
    "time_budget",
    "timer_armed",
    "timer_held",
]

DEFAULT_MAX_SECONDS = 300.0
"""The time budget of a command unless ``--max-seconds`` says [s]."""

_deadlines: list[float] = []
"""The deadlines of the budgets in force, innermost last [s, on the monotonic clock]."""
_armed: list[bool] = []
"""Whether each budget in force armed the timer (in the main thread), innermost last."""
_errors: list[Callable[[], BudgetExceededError]] = []
"""The error of each budget in force, raised when it is spent, innermost last."""


def remaining_s() -> float | None:
    """Seconds left of the innermost time budget in force (at least 0), ``None`` when there is none."""
    if not _deadlines:
        return None
    return max(0.0, min(_deadlines) - time.monotonic())


def raise_if_spent() -> None:
    """Raise the error of a budget in force that is spent; do nothing when none is.

    For a back end that stops on its own when told the time left (IPOPT's wall-time
    limit), or that swallows the timer's error raised inside it (CasADi reports it
    as an interrupt): its failure is then the budget's.

    Raises
    ------
    BudgetExceededError
        When the earliest deadline in force has passed.
    """
    if _deadlines and time.monotonic() >= min(_deadlines):
        raise _errors[_deadlines.index(min(_deadlines))]()


def timer_armed() -> bool:
    """Whether a budget's timer can fire in this thread (the main thread, under an armed budget)."""
    return any(_armed) and threading.current_thread() is threading.main_thread()


@contextmanager
def timer_held() -> Iterator[None]:
    """Hold the budget's timer off the body (a compiled call): should it fire meanwhile, it raises as the body ends.

    The timer's signal is blocked over the body and delivered when it is unblocked,
    so the budget's error is raised in the caller, after the body; a timer that
    cannot fire here (:func:`timer_armed`) is left alone.
    """
    if not timer_armed():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, (signal.SIGALRM,))
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextmanager
def time_budget(max_seconds: float | None, what: str = "the solve") -> Iterator[None]:
    """Run the body under a time budget, raising :class:`~optivelo.errors.BudgetExceededError` when it is spent.

    Parameters
    ----------
    max_seconds : float or None
        The budget [s], positive; ``None`` for none.
    what : str
        What runs, for the message.

    Raises
    ------
    InputError
        For a budget that is not a positive number of seconds.
    BudgetExceededError
        When the body runs longer than the budget. Where the timer is armed (the main
        thread), also when the body ends after its deadline having swallowed the timer's
        error (raised in a ``__del__``, which Python ignores), and in place of any other
        error the body raises once the budget is spent, which a library (gpxpy wraps every
        error while it parses) or a reader made of the timer's error.
    """
    if max_seconds is None:
        yield
        return
    if isinstance(max_seconds, bool) or not math.isfinite(max_seconds) or max_seconds <= 0.0:
        raise InputError("max_seconds", f"must be a positive number of seconds, got {max_seconds!r}")
    armed = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
    previous = None

    def spent() -> BudgetExceededError:
        return BudgetExceededError(
            f"{what} exceeded --max-seconds={max_seconds:g} (max_seconds); coarsen resolution_m "
            "(optivelo plan --resolution) or raise the budget",
            max_seconds,
        )

    def expire(signum: int, frame: FrameType | None) -> None:
        raise spent()

    if armed:
        previous = signal.signal(signal.SIGALRM, expire)
        outer = signal.setitimer(signal.ITIMER_REAL, 0.0)[0]  # an outer budget's time left, resumed after
        signal.setitimer(signal.ITIMER_REAL, min(max_seconds, outer) if outer > 0.0 else max_seconds)
    _deadlines.append(time.monotonic() + max_seconds)
    _armed.append(armed)
    _errors.append(spent)

    def overdue() -> bool:  # where the timer has fired: its error may have been lost inside the body
        return armed and time.monotonic() >= _deadlines[-1]

    try:
        yield
        if overdue():  # the timer's error swallowed (a __del__ ignores it)
            raise spent()
    except BudgetExceededError:
        raise
    except Exception as error:  # the timer's error caught and converted inside the body (gpxpy wraps it)
        if overdue():
            raise spent() from error
        raise
    finally:
        _deadlines.pop()
        _armed.pop()
        _errors.pop()
        if armed:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, previous)
            left = remaining_s()
            if left is not None:
                signal.setitimer(signal.ITIMER_REAL, max(left, 1e-3))


def add_max_seconds(parser: argparse.ArgumentParser) -> None:
    """Add ``--max-seconds`` to a command's parser: the time budget of the command."""
    parser.add_argument(
        "--max-seconds",
        type=float,
        default=DEFAULT_MAX_SECONDS,
        metavar="S",
        help="stop with an error after this many seconds, reading included (default: %(default)g)",
    )
