"""The worker processes of the web server: a staged task answers first, then hands its second answer on."""

from __future__ import annotations

import gc
import threading
import time

from optivelo.web.worker import Answer, SolveRunner, Staged


def slow_second() -> str:
    time.sleep(1.0)
    return "files"


def staged() -> Staged:
    return Staged("view", slow_second)


def failing_second() -> str:
    raise RuntimeError("no files")


def test_a_staged_task_answers_before_its_second_stage_and_keeps_its_slot() -> None:
    runner = SolveRunner(max_seconds=30.0, max_workers=1)
    arrived: list[Answer] = []
    done = threading.Event()

    def later(answer: Answer) -> None:
        arrived.append(answer)
        done.set()

    started = time.monotonic()
    assert runner.run(staged, later=later) == ("ok", "view")
    assert not arrived  # the second stage is still sleeping in the child
    assert runner.run(lambda: "next") == ("ok", "next")  # the only slot was the staged child's until it ended
    assert done.wait(30.0)
    assert arrived == [("ok", "files")]
    assert time.monotonic() - started >= 1.0


def test_a_failing_second_stage_is_handed_on_as_an_error() -> None:
    runner = SolveRunner(max_seconds=30.0, max_workers=1)
    arrived: list[Answer] = []
    done = threading.Event()

    def later(answer: Answer) -> None:
        arrived.append(answer)
        done.set()

    assert runner.run(lambda: Staged("view", failing_second), later=later) == ("ok", "view")
    assert done.wait(30.0)
    assert arrived[0][0] == "error"
    assert "no files" in arrived[0][1]


def test_without_later_the_first_stage_is_the_answer() -> None:
    assert SolveRunner(max_seconds=30.0).run(staged) == ("ok", "view")


def endless_second() -> str:
    time.sleep(600.0)
    return "never"


def test_closing_the_runner_kills_a_child_still_writing_its_second_stage() -> None:
    runner = SolveRunner(max_seconds=900.0, max_workers=1)
    done = threading.Event()
    arrived: list[Answer] = []

    def later(answer: Answer) -> None:
        arrived.append(answer)
        done.set()

    assert runner.run(lambda: Staged("view", endless_second), later=later) == ("ok", "view")
    runner.close()
    assert done.wait(30.0)  # the child killed: its second answer is that it died
    assert arrived[0][0] == "error"


def frozen_objects() -> int:
    return gc.get_freeze_count()


def test_a_child_leaves_what_it_inherited_to_the_collector_s_permanent_generation() -> None:
    # the server's objects, inherited by the fork, are frozen in the child: its collector never walks them
    assert gc.get_freeze_count() == 0  # none frozen in the server itself
    answer = SolveRunner(max_seconds=30.0, max_workers=1).run(frozen_objects)
    assert answer[0] == "ok"
    assert answer[1] > 1000
    assert gc.get_freeze_count() == 0
