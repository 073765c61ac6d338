"""Run each solve in a process of its own, cut off after a time limit.

A solve cannot be interrupted from inside (IPOPT, the exact engine's shooting
run in native code), so each runs in a forked child process: it inherits the
parsed course (no pickling), sends back what it made through a pipe, and is
killed when it runs past the budget. At most ``max_workers`` children run at
once; further requests wait for a free slot before their clock starts.

The child sends one of:

``("ok", value)``
    what the task returned;
``("input", key, message)``
    an :class:`~optivelo.errors.InputError`;
``("infeasible", message, limit)``
    an :class:`~optivelo.errors.InfeasibleError`, with its limit in SI units;
``("failed", kind, message)``
    another :class:`~optivelo.errors.OptiveloError` (not admissible, not verified, the solver stopped);
``("error", traceback)``
    anything else, for the server's log only.

``("timeout", max_seconds)``
    the time budget spent (:class:`~optivelo.errors.BudgetExceededError`);

A task that returns a :class:`Staged` has its ``first`` sent as ``("ok", first)`` at
once, then its ``then()`` run in the same child, under the same budget, and its
result (or error) sent as a second message, which :meth:`SolveRunner.run` hands to
its ``later`` callback from a thread of its own (the plan's files, written after the
page has its plan).

and :meth:`SolveRunner.run` adds ``("timeout", max_seconds)`` for a child that
did not answer in time, ``("cancelled",)`` for one whose answer is no longer wanted,
and ``("error", ...)`` for one that died.
"""

from __future__ import annotations

import gc
import multiprocessing
import os
import signal
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from optivelo.budget import time_budget
from optivelo.defaults import DEFAULT_SERVE_MAX_SECONDS
from optivelo.errors import BudgetExceededError, InfeasibleError, InputError, OptiveloError

__all__ = ["DEFAULT_MAX_SECONDS", "FORK_LOCK", "Answer", "SolveRunner", "Staged"]

DEFAULT_MAX_SECONDS = DEFAULT_SERVE_MAX_SECONDS
"""Longest a solve may run before it is cut off [s] (its home is :mod:`optivelo.defaults`)."""

_GRACE_S = 2.0
"""How long past the budget a child that did not stop itself is waited for before it is killed [s]."""
_POLL_S = 0.05
"""How often a waiting request looks whether it was cancelled [s] (a stale preview's worker killed sooner)."""

FORK_LOCK = threading.Lock()
"""Held while a child is forked, and by any thread of the server that may import a module: a fork while
another thread holds an import lock leaves that lock held for ever in the child, which then hangs on
its first import of the module (a course being read again for the cache imported gpxpy so)."""

Answer = tuple[Any, ...]
"""What a child sent, tagged by its first item (see the module)."""


@dataclass(frozen=True)
class Staged:
    """What a task returns to be answered in two stages: ``first`` at once, then what ``then()`` makes."""

    first: Any
    then: Callable[[], Any]


class SolveRunner:
    """Runs tasks in forked processes, at most ``max_workers`` at once, each for at most ``max_seconds``.

    Parameters
    ----------
    max_seconds : float
        The time budget of one task [s].
    max_workers : int, optional
        How many tasks run at once; the number of CPUs by default.
    """

    def __init__(self, max_seconds: float = DEFAULT_MAX_SECONDS, max_workers: int | None = None) -> None:
        if not max_seconds > 0.0:
            raise InputError("max_seconds", f"must be a positive number of seconds, got {max_seconds!r}")
        self.max_seconds = float(max_seconds)
        self._slots = threading.BoundedSemaphore(max_workers or os.cpu_count() or 1)
        self._context = multiprocessing.get_context("fork")
        self._staged: set[multiprocessing.process.BaseProcess] = set()
        self._staged_lock = threading.Lock()

    def close(self) -> None:
        """Kill the children still at the second stage of a staged task (the server stops: nobody waits for them)."""
        with self._staged_lock:
            for child in self._staged:
                if child.is_alive():
                    child.kill()

    def run(
        self,
        task: Callable[[], Any],
        cancelled: threading.Event | None = None,
        later: Callable[[Answer], None] | None = None,
    ) -> Answer:
        """Run ``task`` in a child process and give its answer (see the module); never raises for the task's errors.

        Parameters
        ----------
        task : callable
            What the child runs; it returns something picklable, or a :class:`Staged`.
        cancelled : threading.Event, optional
            Set by another thread when the answer is no longer wanted (the client went away):
            the child is then killed, and the answer is ``("cancelled",)``.
        later : callable, optional
            For a task that returns a :class:`Staged`: called from another thread with the second
            answer (``("ok", value)``, an error, ``("timeout", ...)``); the child keeps its slot till then.
        """
        self._slots.acquire()
        if cancelled is not None and cancelled.is_set():
            self._slots.release()
            return ("cancelled",)
        receiver, sender = self._context.Pipe(duplex=False)
        child = self._context.Process(target=_child, args=(sender, task, self.max_seconds), daemon=True)
        with FORK_LOCK:
            child.start()
        sender.close()
        deadline = time.monotonic() + self.max_seconds + _GRACE_S
        answer: Answer = ("error", "the worker process could not be waited for")
        try:
            answer = self._answer(receiver, child, cancelled or threading.Event(), deadline)
            return answer
        finally:
            if later is not None and answer[0] == "ok":
                with self._staged_lock:
                    self._staged.add(child)
                threading.Thread(target=self._later, args=(receiver, child, deadline, later), daemon=True).start()
            else:
                self._end(receiver, child)

    def _later(
        self, receiver: Connection, child: multiprocessing.process.BaseProcess, deadline: float,
        later: Callable[[Answer], None],
    ) -> None:  # fmt: skip
        """Wait for the second answer of a staged task, end the child, and hand the answer to ``later``."""
        answer: Answer = ("error", "the worker process could not be waited for")
        try:
            answer = self._answer(receiver, child, threading.Event(), deadline)
        finally:
            self._end(receiver, child)
            with self._staged_lock:
                self._staged.discard(child)
            later(answer)

    def _end(self, receiver: Connection, child: multiprocessing.process.BaseProcess) -> None:
        """Close the pipe, kill the child if it still runs, and free its slot."""
        receiver.close()
        if child.is_alive():
            child.kill()
        child.join()
        self._slots.release()

    def _answer(
        self, receiver: Connection, child: multiprocessing.process.BaseProcess, cancelled: threading.Event,
        deadline: float,
    ) -> Answer:  # fmt: skip
        """What the child sends before ``deadline`` (monotonic) [s], or why there is nothing."""
        while not receiver.poll(min(_POLL_S, max(0.0, deadline - time.monotonic()))):
            if cancelled.is_set():
                return ("cancelled",)
            if time.monotonic() >= deadline:
                return ("timeout", self.max_seconds)
        try:
            answer: Answer = receiver.recv()
        except EOFError:
            child.join()
            return ("error", f"the worker process ended with exit code {child.exitcode} before answering")
        return answer


def _child(sender: Connection, task: Callable[[], Any], max_seconds: float) -> None:
    """Run the task in the child under the time budget and send its result or its error (see the module).

    The server's handlers of SIGINT and SIGTERM are reset, so that Ctrl+C or a stop ends the child at once.
    The budget (:func:`~optivelo.budget.time_budget`) stops the work and tells IPOPT the time left; the
    parent kills a child that has not answered :data:`_GRACE_S` after it.

    What the child inherits from the server is frozen first (:func:`gc.freeze`): the cyclic garbage
    collector then leaves those objects alone, instead of walking the server's whole heap (numpy,
    scipy, CasADi, pandas, matplotlib) and writing to each object it walks, which copies every
    shared page it touches. The child's own objects are collected as before; it lives for one task.
    Measured 2026-12-18 (``bench_web.py``'s slider drag on the 41 km Edge 810 recording, 4 previews,
    two alternate pairs, load 11-12): the worker's CPU 0.860 and 0.865 s median against 0.935 and
    0.960 s, its minor page faults 22,500 against 29,900 a preview.
    """
    gc.freeze()
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, signal.SIG_DFL)
    try:
        with time_budget(max_seconds, "the plan"):
            value = task()
            if isinstance(value, Staged):
                sender.send(("ok", value.first))
                value = value.then()
            answer: Answer = ("ok", value)
    except BudgetExceededError:
        answer = ("timeout", max_seconds)
    except InputError as error:
        answer = ("input", error.field, str(error))
    except InfeasibleError as error:
        answer = ("infeasible", str(error), error.limit)
    except OptiveloError as error:
        answer = ("failed", type(error).__name__, str(error))
    except Exception:
        answer = ("error", traceback.format_exc())
    sender.send(answer)
    sender.close()
