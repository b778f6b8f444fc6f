"""`Session.save`: replaces only lab checkpoints (unless forced), keeps file modes, and clears
the temporary files interrupted saves left behind. The agent writes with the real writer."""

from __future__ import annotations

import os
import stat
import time

import numpy as np
import pytest

from lab.session import SessionError
from lab.session.saving import STALE_TMP_S, is_lab_checkpoint


class SavingFrontier:
    """A frontier agent with a parameter file: `lab.agent.checkpoint`'s atomic writer."""

    def __init__(self):
        from lab.baselines import FrontierAgent

        self._inner = FrontierAgent(10)

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def save(self, path):
        from lab.agent.checkpoint import save_checkpoint

        return save_checkpoint(path, {"m": {"w": np.arange(3.0)}}, (), {"kind": "test"}, {})

    def load(self, path):
        raise NotImplementedError


@pytest.fixture
def session():
    from lab.session import Session

    s = Session(agent=SavingFrontier(), goals=10, seed=3)
    yield s
    s.close()


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_a_new_checkpoint_gets_the_umask_mode_not_the_writers_0600(session, tmp_path):
    umask = os.umask(0o022)
    os.umask(umask)
    path = session.save(tmp_path / "agent.ckpt")
    assert is_lab_checkpoint(path) and mode(path) == 0o666 & ~umask


def test_overwriting_a_checkpoint_keeps_its_mode(session, tmp_path):
    path = session.save(tmp_path / "agent.ckpt")
    os.chmod(path, 0o640)
    before = path.stat().st_ino
    session.save(path)
    assert path.stat().st_ino != before  # rewritten (atomically: a new file renamed over it)
    assert mode(path) == 0o640 and is_lab_checkpoint(path)


def test_a_file_that_is_no_checkpoint_is_not_overwritten(session, tmp_path, same_snapshot):
    notes = tmp_path / "notes.npz"
    notes.write_bytes(b"my thesis, not a checkpoint")
    os.chmod(notes, 0o600)
    before = session.snapshot()
    with pytest.raises(SessionError, match="not a lab checkpoint: not overwritten"):
        session.save(notes)
    assert notes.read_bytes() == b"my thesis, not a checkpoint" and mode(notes) == 0o600
    same_snapshot(before, session.snapshot())
    # nor through a link to it
    link = tmp_path / "link.ckpt"
    link.symlink_to(notes)
    with pytest.raises(SessionError, match="not a lab checkpoint"):
        session.save(link)
    assert notes.read_bytes() == b"my thesis, not a checkpoint"
    # force=True replaces it, and it keeps its mode
    session.save(notes, force=True)
    assert is_lab_checkpoint(notes) and mode(notes) == 0o600


def test_folders_and_odd_paths_are_refused(session, tmp_path):
    with pytest.raises(SessionError, match="is a folder"):
        session.save(tmp_path)
    with pytest.raises(SessionError, match="does not exist"):
        session.save(tmp_path / "no" / "x.ckpt")
    with pytest.raises(SessionError, match="file path"):
        session.save(None)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_stale_temporary_files_of_interrupted_saves_are_removed(session, tmp_path):
    path = tmp_path / "agent.ckpt"
    old = time.time() - 10 * STALE_TMP_S
    stale = tmp_path / "agent.ckpt.k2j4h5g6.tmp"  # the writer's mkstemp name pattern
    fresh = tmp_path / "agent.ckpt.a1b2c3d4.tmp"  # perhaps a save still running elsewhere
    other = tmp_path / "other.ckpt.k2j4h5g6.tmp"
    mine = tmp_path / "agent.ckpt.notes.txt"
    for p in (stale, fresh, other, mine):
        p.write_bytes(b"partial")
    for p in (stale, other, mine):
        os.utime(p, (old, old))
    target = tmp_path / "keep.bin"
    target.write_bytes(b"keep")
    link = tmp_path / "agent.ckpt.zz9y8x7w.tmp"
    link.symlink_to(target)
    os.utime(link, (old, old), follow_symlinks=False)
    session.save(path)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted(["agent.ckpt", fresh.name, other.name, mine.name, "keep.bin", link.name])
    assert target.read_bytes() == b"keep"
