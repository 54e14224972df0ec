"""DeferredSaves: the report's PNGs, built and drawn in forked children beside the HTML report.
Every file is written whatever a child does (fails, hangs), no child is left behind, and the
figures made in the parent are closed."""

import os

import matplotlib.image as mpimg
import pytest

from bench.report.common import DeferredSaves, plt

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="the children are forked")


def _job(tmp_path, name, child=None):
    """A builder of one small figure that notes who built it; `child` runs first in a child."""
    parent = os.getpid()

    def build():
        if child is not None and os.getpid() != parent:
            child()
        (tmp_path / f"{name}.pid").write_text(str(os.getpid()))
        fig, ax = plt.subplots(figsize=(2, 1.5))
        ax.plot([0, 1], [0, 1])
        return [fig]
    return build, [tmp_path / f"{name}.png"]


def _until(cond, cap_s: float = 60.0) -> None:
    """Wait for a state (the cap only guards against a hang)."""
    import time

    end = time.monotonic() + cap_s
    while not cond():
        assert time.monotonic() < end, "the state never came"
        time.sleep(0.01)


def _exited(pid: int) -> bool:
    """The child has ended (still waitable: WNOWAIT leaves it to DeferredSaves to reap)."""
    return os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is not None


def _run(d, before_finish=None):
    """start + finish, with `before_finish(children)` between the two (the parent joins in the
    drawing only in finish); then none of its children is left (each was waited for)."""
    d.start()
    pids = list(d._pids)
    if before_finish is not None:
        before_finish(pids)
    d.finish()
    for pid in pids:
        with pytest.raises(ChildProcessError):
            os.waitpid(pid, os.WNOHANG)
    return pids


def test_every_figure_is_drawn_by_the_children_or_the_parent(tmp_path):
    d = DeferredSaves(procs=2)
    for i in range(6):
        d.later(*_job(tmp_path, f"f{i}"))
    # until finish() the children have every job to themselves: wait for them to end
    children = _run(d, lambda pids: _until(lambda: all(_exited(p) for p in pids)))
    for i in range(6):
        assert mpimg.imread(tmp_path / f"f{i}.png").shape[:2] == (165, 220)  # 2 x 1.5 in at 110 dpi
    drawn_by = {int((tmp_path / f"f{i}.pid").read_text()) for i in range(6)}
    assert drawn_by and drawn_by <= set(children)


def test_a_failing_child_has_its_figure_drawn_by_the_parent(tmp_path):
    def boom():
        raise RuntimeError("a child's failure")

    d = DeferredSaves(procs=1)
    d.later(*_job(tmp_path, "bad", child=boom))
    for i in range(3):
        d.later(*_job(tmp_path, f"f{i}"))
    # the one child takes the first job and dies of it before the parent joins in
    [child] = _run(d, lambda pids: _until(lambda: _exited(pids[0])))
    assert (tmp_path / "bad.png").exists()
    assert (tmp_path / "bad.pid").read_text() == str(os.getpid())
    assert all((tmp_path / f"f{i}.png").exists() for i in range(3))


def test_a_child_past_the_deadline_is_killed_and_its_figure_drawn_here(tmp_path):
    import time

    started = tmp_path / "slow.started"

    def hang():
        started.write_text("")
        time.sleep(120)

    d = DeferredSaves(procs=1, timeout_s=1.0)
    d.later(*_job(tmp_path, "slow", child=hang))
    d.later(*_job(tmp_path, "other"))
    _run(d, lambda pids: _until(started.exists))  # the child has the slow job, not the parent
    assert (tmp_path / "slow.pid").read_text() == str(os.getpid())
    assert (tmp_path / "slow.png").exists() and (tmp_path / "other.png").exists()


def test_figures_made_in_the_parent_are_written_and_closed(tmp_path):
    d = DeferredSaves(procs=2)
    figs = []
    for i in range(3):
        fig, ax = plt.subplots(figsize=(2, 1.5))
        ax.plot([0, 1], [1, 0])
        figs.append(fig)
        d.save(fig, tmp_path / f"p{i}.png")
    _run(d)
    assert all((tmp_path / f"p{i}.png").exists() for i in range(3))
    assert not set(plt.get_fignums()) & {f.number for f in figs}


def test_without_children_the_parent_draws_all(tmp_path):
    d = DeferredSaves(procs=0)
    for i in range(2):
        d.later(*_job(tmp_path, f"f{i}"))
    _run(d)
    assert {(tmp_path / f"f{i}.pid").read_text() for i in range(2)} == {str(os.getpid())}
