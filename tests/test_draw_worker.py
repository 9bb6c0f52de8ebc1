"""plan.png drawn by a forked child while the parent plans (issue 14): the same file as
drawn in-process, the child reaped, and the parent drawing whenever the child cannot."""

from __future__ import annotations

import os

import pytest
from matplotlib.image import imread

import groundstation.draw_worker as draw_worker
from groundstation.draw_worker import DrawWorker
from groundstation.plot import write_plan_png
from planner.pipeline import plan_scenario

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="POSIX fork only")


@pytest.fixture(scope="module")
def tiny_plan(tiny_scenario):
    return tiny_scenario, plan_scenario(tiny_scenario)


@pytest.fixture
def free_core(monkeypatch):
    monkeypatch.delenv("MAVPLAN_DRAW_INLINE", raising=False)
    monkeypatch.setattr(draw_worker, "_core_free", lambda: True)


def _reaped(pid: int) -> bool:
    try:
        os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        return True
    return False


def test_the_child_draws_the_same_map(tmp_path, tiny_plan, free_core) -> None:
    scenario, result = tiny_plan
    worker = DrawWorker.start()
    pid = worker.pid
    assert pid is not None
    worker.draw(tmp_path / "child.png", scenario, result)
    assert worker.drew_in_child and _reaped(pid)
    write_plan_png(tmp_path / "here.png", scenario, result)
    assert (imread(tmp_path / "child.png") == imread(tmp_path / "here.png")).all()


def test_an_unused_child_is_let_go(free_core) -> None:
    worker = DrawWorker.start()
    pid = worker.pid
    worker.close()  # e.g. the plan failed: nothing to draw
    assert worker.pid is None and _reaped(pid)


def test_the_parent_draws_when_the_child_fails(tmp_path, tiny_plan, free_core) -> None:
    scenario, result = tiny_plan
    worker = DrawWorker.start()
    os.kill(worker.pid, 9)  # the child dies before drawing
    worker.draw(tmp_path / "plan.png", scenario, result)
    assert not worker.drew_in_child
    assert imread(tmp_path / "plan.png").shape[1] >= 1000


def test_no_child_on_a_busy_machine_or_when_asked(monkeypatch, tmp_path, tiny_plan) -> None:
    monkeypatch.setattr(draw_worker, "_core_free", lambda: False)
    assert DrawWorker.start().pid is None
    monkeypatch.setattr(draw_worker, "_core_free", lambda: True)
    monkeypatch.setenv("MAVPLAN_DRAW_INLINE", "1")
    worker = DrawWorker.start()
    assert worker.pid is None
    worker.draw(tmp_path / "plan.png", *tiny_plan)
    assert not worker.drew_in_child and (tmp_path / "plan.png").is_file()
