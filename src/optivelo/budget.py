"""A time budget for a solve: a deadline after which the work stops with a clear answer, never a hang.

:func:`time_budget` arms a timer (``SIGALRM``, on POSIX in the main thread) that
raises :class:`~optivelo.errors.BudgetExceededError` in the code running when the
budget is spent (from inside a numba-compiled function it arrives as the cause of a
``SystemError``, which is unwrapped); back ends that run long in C without returning to Python (IPOPT)
are told the time left by :func:`remaining_s`. Elsewhere (another thread, Windows)
the budget is only passed on to those back ends.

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
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

from optivelo.errors import BudgetExceededError, InputError

__all__ = ["DEFAULT_MAX_SECONDS", "add_max_seconds", "remaining_s", "time_budget"]

DEFAULT_MAX_SECONDS = 300.0
"""The time budget of a command unless ``--max-seconds`` says [s]."""

_deadlines: list[float] = []
"""The deadlines of the budgets in force, innermost last [s, on the monotonic clock]."""


def remaining_s() -> float | None:
    """Seconds left of the innermost time budget in force (at least 0), ``None`` when there is none."""
    if not _deadlines:
        return None
    return max(0.0, min(_deadlines) - time.monotonic())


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
        When the body runs longer than the budget.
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
    deadline = time.monotonic() + max_seconds
    _deadlines.append(deadline)
    try:
        yield
    except SystemError as error:  # the timer's exception raised in a compiled (numba) function
        cause: BaseException | None = error
        while cause is not None and not isinstance(cause, BudgetExceededError):
            cause = cause.__cause__ or cause.__context__
        if cause is not None:
            raise cause from None
        if armed and time.monotonic() >= deadline:  # the budget's exception lost on the way out
            raise spent() from error
        raise
    finally:
        _deadlines.pop()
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
