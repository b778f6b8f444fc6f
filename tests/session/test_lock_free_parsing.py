"""The session lock is never held while a file is parsed: while one thread's upload or
checkpoint is being read (held open by an Event-instrumented importer or loader), another
thread's cheap reads return.

Deterministic, not timed tightly: the slow parse is only released after the other thread's
reads have been checked, so with a lock held across the parse those reads cannot finish and
`join` runs out (generous timeouts, for a loaded machine).
"""

from __future__ import annotations

import threading

import pytest

from lab.baselines import FrontierAgent
from lab.session import SessionError
from tests.session.test_session import floor_plan_png

WAIT_S = 60.0  # far above any cheap read on a loaded machine, far below a test timeout


class Gate:
    """An instrumented slow parse: ``entered`` once it runs, then waits for ``release``."""

    def __init__(self):
        self.entered = threading.Event()
        self.release = threading.Event()

    def hold(self) -> None:
        self.entered.set()
        assert self.release.wait(5 * WAIT_S), "the gate was never released"


def in_thread(fn):
    """Run ``fn`` in a thread; -> (thread, box) with box["value"] or box["error"]."""
    box: dict = {}

    def target():
        try:
            box["value"] = fn()
        except BaseException as e:  # handed to the test thread
            box["error"] = e

    t = threading.Thread(target=target, daemon=True)
    t.start()
    return t, box


def returns_promptly(fn):
    """``fn()``'s value; fails if it does not return within WAIT_S (blocked on a lock)."""
    t, box = in_thread(fn)
    t.join(WAIT_S)
    assert not t.is_alive(), f"{fn} blocked while another thread parsed a file"
    if "error" in box:
        raise box["error"]
    return box["value"]


def finish(t, box):
    t.join(WAIT_S)
    assert not t.is_alive()
    return box


def test_reads_and_other_uploads_proceed_while_an_upload_is_parsed(frontier_session, monkeypatch):
    import lab.scenes

    s, gate = frontier_session, Gate()
    real, slow_data = lab.scenes.import_scene_bytes, floor_plan_png()

    def slow_import(filename, data, **kw):
        if data == slow_data:
            gate.hold()
        return real(filename, data, **kw)

    monkeypatch.setattr(lab.scenes, "import_scene_bytes", slow_import)
    upload, box = in_thread(lambda: s.import_scene("slow.png", slow_data))
    assert gate.entered.wait(WAIT_S)
    try:
        snap = returns_promptly(s.snapshot)
        assert snap["scene"] == s.scene.name
        returns_promptly(s.summary)
        names = {r["name"] for r in returns_promptly(s.list_scenes)}  # takes the uploads lock
        assert "slow" not in names
        # another browser's upload is not queued behind the slow one, and never takes its name
        quick = returns_promptly(lambda: s.import_scene("slow.png", floor_plan_png(2.0, 3.0)))
        assert quick["name"] == "slow-2"
        assert returns_promptly(lambda: s.reset(scene="slow-2"))["scene"] == "slow-2"
    finally:
        gate.release.set()
    assert finish(upload, box)["value"]["name"] == "slow"
    assert {"slow", "slow-2"} <= {r["name"] for r in s.list_scenes()}


def test_a_refused_upload_releases_its_name(frontier_session):
    import lab.scenes
    from lab.scenes import SceneError

    s = frontier_session

    def refuse(filename, data, **kw):
        raise SceneError("hostile")

    before = s.list_scenes()
    with pytest.MonkeyPatch.context() as mp:  # not the test's own: that one holds LAB_HOME
        mp.setattr(lab.scenes, "import_scene_bytes", refuse)
        with pytest.raises(SessionError, match="rejected: hostile"):
            s.import_scene("room.png", floor_plan_png())
    assert s.list_scenes() == before
    assert s.import_scene("room.png", floor_plan_png())["name"] == "room"  # not "room-2"


class GatedLoader(FrontierAgent):
    """A frontier agent with a parameter file whose `load` waits at a gate."""

    def __init__(self, gate: Gate, fail: bool = False):
        super().__init__(10)
        self.gate, self.fail, self.loaded = gate, fail, None

    def save(self, path):
        raise NotImplementedError

    def load(self, path):
        self.gate.hold()
        if self.fail:
            raise ValueError("corrupt file")
        self.loaded = path


@pytest.fixture
def gated_session():
    from lab.session import Session

    gate = Gate()
    s = Session(agent=GatedLoader(gate), goals=10, seed=3)
    yield s, gate
    gate.release.set()
    s.close()


def test_snapshot_and_step_proceed_while_a_checkpoint_is_read(gated_session, tmp_path):
    s, gate = gated_session
    ckpt = tmp_path / "agent.ckpt"
    ckpt.write_bytes(b"parsed by the gated loader")
    acting = s.agent
    load, box = in_thread(lambda: s.load(ckpt))
    assert gate.entered.wait(WAIT_S)
    try:
        assert returns_promptly(s.snapshot)["agent"] == acting.name
        returns_promptly(s.step)  # the acting agent still acts while the file is read
        assert s.agent is acting and acting.loaded is None  # the read goes to a copy
    finally:
        gate.release.set()
    assert "value" in finish(load, box)
    assert s.agent is not acting and s.agent.loaded == str(ckpt)
    assert acting.loaded is None


def test_a_refused_checkpoint_changes_nothing(gated_session, tmp_path, same_snapshot):
    s, gate = gated_session
    s.agent.fail = True
    gate.release.set()
    ckpt = tmp_path / "bad.ckpt"
    ckpt.write_bytes(b"x")
    s.step()
    acting, before = s.agent, s.snapshot()
    with pytest.raises(SessionError, match="cannot load checkpoint .*corrupt file"):
        s.load(ckpt)
    assert s.agent is acting
    same_snapshot(before, s.snapshot())


def test_a_new_agent_is_built_outside_the_lock(frontier_session, monkeypatch, tmp_path):
    import lab.session.checkpoints as checkpoints

    s, gate = frontier_session, Gate()
    built = FrontierAgent(10)
    built.name = "built-from-file"

    def slow_build(path, goals):
        gate.hold()
        return built

    monkeypatch.setattr(checkpoints, "nts_agent_from_checkpoint", slow_build)
    ckpt = tmp_path / "nts.ckpt"
    ckpt.write_bytes(b"x")
    load, box = in_thread(lambda: s.load(ckpt))
    assert gate.entered.wait(WAIT_S)
    try:
        assert returns_promptly(s.summary)["agent"] == "frontier"
    finally:
        gate.release.set()
    assert finish(load, box)["value"]["agent"] == "built-from-file"
    assert s.agent is built
