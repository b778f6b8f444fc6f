"""Recording and replay: exact frames, plain files, refusals that change nothing."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from lab.session import Session, SessionError
from lab.session.recording import Recording, list_recordings

EXACT = (
    "pose", "sensor_pose", "trajectory", "coverage_m2", "coverage_ratio", "steps", "decisions",
    "curve", "goal_cell", "goal_xy", "planned_path", "last_path", "agent_action", "weights",
    "valid_goals", "obs_map", "gt_obstacle", "gt_explorable", "map_obstacle", "map_explored",
    "map_visited", "tree", "predicted_map", "predicted_pose", "done", "map_frame",
)  # fmt: skip


def same(x, y, where):
    if isinstance(x, dict):
        assert x.keys() == y.keys(), where
        for k in x:
            same(x[k], y[k], f"{where}.{k}")
    elif isinstance(x, np.ndarray):
        assert isinstance(y, np.ndarray) and x.dtype == y.dtype, where
        np.testing.assert_array_equal(x, y, err_msg=where)
    else:
        assert x == y, where


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A full 1000-step frontier episode with a teleop motion, recorded: (snapshots, path)."""
    import os

    from lab.baselines import FrontierAgent

    home = tmp_path_factory.mktemp("home")
    old = os.environ.get("LAB_HOME")
    os.environ["LAB_HOME"] = str(home)
    try:
        with Session("cosy-flat", agent=FrontierAgent(10), seed=4, record=True) as s:
            snaps = [s.snapshot()]
            s.step()
            snaps.append(s.snapshot())
            s.teleop("left")
            while not s.summary()["done"]:
                s.step()
                snaps.append(s.snapshot())
            path = s.last_recording
    finally:
        if old is None:
            os.environ.pop("LAB_HOME")
        else:
            os.environ["LAB_HOME"] = old
    return snaps, path


def test_episode_is_written_under_lab_home_as_plain_arrays(recorded):
    snaps, path = recorded
    assert path.parent.name == "recordings" and path.name.startswith("cosy-flat-4-frontier-")
    assert path.stat().st_size <= 10 * 2**20  # a 1000-step episode stays under 10 MB
    with zipfile.ZipFile(path) as zf:
        assert all(n.endswith(".npy") for n in zf.namelist())
    with np.load(path, allow_pickle=False) as z:  # no object arrays anywhere
        assert all(z[k].dtype != object for k in z.files)
    assert snaps[-1]["steps"] == 1000


def test_seek_reproduces_each_decisions_snapshot_exactly(recorded):
    snaps, path = recorded
    with Session("studio", agent=_frontier(), seed=0) as s:
        s.open_recording(path)
        assert s.replaying
        for k in (len(snaps) - 1, 0, 1, 2, len(snaps) // 2):
            got = s.seek(k)
            for key in EXACT:
                same(snaps[k][key], got[key], f"decision {k}: {key}")
            assert got["replay"]["decision"] == k and got["scene"] == "cosy-flat"
            assert np.abs(got["rgb"].astype(int) - snaps[k]["rgb"]).mean() < 6  # JPEG
            assert np.abs(got["depth"] - snaps[k]["depth"]).max() < 0.03  # 8-bit depth
        with pytest.raises(SessionError, match="replayed"):
            s.step()
        s.live()
        assert not s.replaying and s.snapshot()["scene"] == "studio"
        s.step()


def test_corrupt_or_foreign_files_are_refused_and_nothing_changes(recorded, tmp_path):
    _, path = recorded
    broken = tmp_path / "broken.npz"
    broken.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.arange(3))
    text = tmp_path / "notes.npz"
    text.write_text("hello")
    with Session("studio", agent=_frontier(), seed=0) as s:
        s.step()
        before = s.snapshot()
        for bad in (broken, foreign, text, tmp_path / "missing.npz"):
            with pytest.raises(SessionError) as e:
                s.open_recording(bad)
            assert "\n" not in str(e.value) and bad.name in str(e.value)
            assert not s.replaying
            after = s.snapshot()
            for key in ("pose", "decisions", "map_explored", "version"):
                same(before[key], after[key], key)
        s.open_recording(path)
        with pytest.raises(SessionError, match="not in this recording"):
            s.seek(10_000)
        assert s.snapshot()["replay"]["frame"] == Recording(path).frames - 1


def test_recording_is_off_in_the_api_and_listed(recorded, lab_home):
    with Session("studio", agent=_frontier(), seed=0, env_kwargs={"max_steps": 30}) as s:
        while not s.summary()["done"]:
            s.step()
        assert s.last_recording is None
        assert list_recordings() == []
        s.set_recording(True)
        s.reset()
        s.step()
        path = s.save_recording()
    rows = list_recordings()
    assert [r["path"] for r in rows] == [str(path)]


def _frontier():
    from lab.baselines import FrontierAgent

    return FrontierAgent(10)


def test_nts_episode_records_its_tree_and_predicted_map(lab_home):
    nts = pytest.importorskip("lab.nts")
    agent = nts.make_agent(goals=10)
    with Session("studio", agent=agent, seed=0, record=True, env_kwargs={"max_steps": 75}) as s:
        snaps = [s.snapshot()]
        while not s.summary()["done"]:
            s.step()
            snaps.append(s.snapshot())
        path = s.last_recording
        s.open_recording(path)
        for k in range(len(snaps)):
            got = s.seek(k)
            same(snaps[k]["tree"], got["tree"], f"tree {k}")
            same(snaps[k]["weights"], got["weights"], f"weights {k}")
            if k == 0:
                assert got["predicted_map"] is None
                continue
            err = np.abs(got["predicted_map"] - snaps[k]["predicted_map"]).max()
            assert err <= 0.5 / 255 + 1e-6
            same(snaps[k]["predicted_pose"], got["predicted_pose"], f"predicted pose {k}")
        with pytest.raises(SessionError, match="decoded"):
            s.decode(0)
