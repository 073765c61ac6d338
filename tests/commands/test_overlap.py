"""Work in a forked child: its result handed back, or the work done here (with its own error) when the child fails."""

from __future__ import annotations

import argparse
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from optivelo.commands import plan as plan_command
from optivelo.commands.overlap import ForkedCall
from optivelo.errors import InputError
from optivelo.forking import can_fork
from optivelo.io.courses import DEFAULT_CLEANING, import_course
from tests.helpers import fork_tests_in_a_child

DATA = Path(__file__).parent.parent / "data"
RIDE = DATA / "garmin-fenix-5-bike.fit"


@pytest.fixture
def forks() -> None:
    """Skip where this process does not fork: the platform, or threads another test left running."""
    if not can_fork():
        pytest.skip(f"no fork here: the platform, or {threading.active_count() - 1} other threads running")


@pytest.mark.usefixtures("forks")
def test_the_result_is_the_childs() -> None:
    here = os.getpid()
    assert ForkedCall(os.getpid).result() != here


@pytest.mark.usefixtures("forks")
def test_a_child_that_fails_leaves_the_work_to_the_parent_which_raises_its_own_error() -> None:
    parent = os.getpid()

    def only_here() -> int:
        if os.getpid() != parent:
            raise RuntimeError("the child fails")
        return 7

    assert ForkedCall(only_here).result() == 7

    def everywhere() -> int:
        raise InputError("course", "bad everywhere")

    with pytest.raises(InputError, match="bad everywhere"):
        ForkedCall(everywhere).result()


@pytest.mark.usefixtures("forks")
def test_a_result_that_does_not_pickle_is_made_here() -> None:
    parent = os.getpid()
    made = ForkedCall(lambda: (os.getpid(), lambda: None)).result()
    assert made[0] == parent


@pytest.mark.usefixtures("forks")
def test_a_child_not_waited_for_is_ended(tmp_path: Path) -> None:
    mark = tmp_path / "pid"

    def wait_long() -> None:
        mark.write_text(str(os.getpid()))
        time.sleep(60)

    call = ForkedCall(wait_long)
    for _ in range(1000):
        if mark.exists() and mark.read_text():
            break
        time.sleep(0.01)
    pid = int(mark.read_text())
    call.close()
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)  # ended and reaped


def test_no_fork_while_another_thread_runs() -> None:
    release = threading.Event()
    other = threading.Thread(target=release.wait)
    other.start()
    try:
        assert ForkedCall(os.getpid).result() == os.getpid()
    finally:
        release.set()
        other.join()


def plan_arguments(course: Path, **given: object) -> argparse.Namespace:
    """The reading options of ``optivelo plan`` at their defaults, ``given`` in place of some."""
    options: dict[str, object] = {
        "course": str(course), "part": None, "max_gap": 500.0, "ignore_crc": False, "resolution": None,
        "laps": 1, "flat": False, "altitude": None, "no_clean": False,
    }  # fmt: skip
    return argparse.Namespace(**{**options, **given})


@pytest.mark.usefixtures("forks")
@pytest.mark.parametrize("laps", [1, 2])
def test_the_plan_commands_course_read_in_a_child_is_import_courses(laps: int) -> None:
    args = plan_arguments(RIDE, laps=laps, max_gap=1e6)
    reading = plan_command._course_reading(args)
    assert reading is not None
    ours = plan_command._imported_course(args, reading)
    theirs = import_course(RIDE, laps=laps, max_gap_m=1e6, cleaning=DEFAULT_CLEANING)
    assert ours.summary() == theirs.summary()
    x = theirs.course.distance_m
    assert np.array_equal(ours.course.distance_m, x)
    assert np.array_equal(ours.course.elevation_m(x), theirs.course.elevation_m(x))
    assert ours.course.heading_deg is not None
    assert theirs.course.heading_deg is not None
    assert np.array_equal(ours.course.heading_deg(x), theirs.course.heading_deg(x))
    for name, column in theirs.course.columns.items():
        assert np.array_equal(ours.course.columns[name], column)


@pytest.mark.usefixtures("forks")
def test_a_broken_file_read_in_a_child_is_refused_as_import_course_refuses_it(tmp_path: Path) -> None:
    broken = tmp_path / "cut.fit"
    broken.write_bytes(RIDE.read_bytes()[:20])
    with pytest.raises(InputError) as theirs:
        import_course(broken, cleaning=DEFAULT_CLEANING)
    args = plan_arguments(broken)
    with pytest.raises(InputError) as ours:
        plan_command._imported_course(args, plan_command._course_reading(args))
    assert str(ours.value) == str(theirs.value)


def test_the_fork_tests_run_in_a_fresh_process_where_threads_run_here() -> None:
    """In the whole suite other tests leave threads running and the tests above skip: they run in a child pytest."""
    fork_tests_in_a_child(__file__, "not fresh_process", can_fork())
