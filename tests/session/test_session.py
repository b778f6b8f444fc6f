"""Session: decisions, hand-picked goals, teleop, run/pause, uploads, and refusals that change
nothing."""

from __future__ import annotations

import threading
import time

import cv2
import numpy as np
import pytest

from lab.session import Session, SessionError, sanitize_filename


def floor_plan_png(width_m: float = 6.0, height_m: float = 4.0) -> bytes:
    """A two-room floor plan at 5 cm per pixel: dark walls, white floor, a doorway."""
    h, w = int(height_m / 0.05), int(width_m / 0.05)
    img = np.full((h, w), 255, np.uint8)
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), 0, 4)
    cv2.line(img, (w // 2, 0), (w // 2, h - 1), 0, 4)
    cv2.line(img, (w // 2, h // 2 - 10), (w // 2, h // 2 + 10), 255, 6)  # 1 m door
    ok, buf = cv2.imencode(".png", img)
    assert ok
    return buf.tobytes()


def plain(value) -> bool:
    """Only plain data: numbers, strings, None, numpy arrays, and containers of them."""
    if value is None or isinstance(value, (bool, int, float, str, np.ndarray, np.generic)):
        return True
    if isinstance(value, (tuple, list)):
        return all(plain(v) for v in value)
    if isinstance(value, dict):
        return all(isinstance(k, str) and plain(v) for k, v in value.items())
    return False


def test_lab_session_is_the_session():
    import lab

    assert lab.Session is Session


def test_snapshot_is_plain_data_with_documented_shapes(frontier_session):
    snap = frontier_session.snapshot()
    assert plain(snap)
    m = snap["obs_map"].shape[-1]
    assert snap["obs_map"].shape == (3, m, m)
    assert snap["pose"].shape == snap["sensor_pose"].shape == (3,)
    assert snap["trajectory"].shape == (1, 3)
    assert (
        snap["gt_obstacle"].shape == snap["map_explored"].shape == frontier_session.scene.grid.shape
    )
    assert snap["rgb"].dtype == np.uint8 and snap["rgb"].ndim == 3
    assert snap["depth"].ndim == 2
    assert snap["decisions"] == 0 and snap["goal_cell"] is None and snap["tree"] is None
    assert 0.0 <= snap["coverage_ratio"] <= 1.0


def test_step_takes_one_decision(frontier_session):
    s = frontier_session
    before = s.snapshot()
    out = s.step()
    snap = s.snapshot()
    assert snap["decisions"] == 1
    assert 0 < snap["steps"] <= 25
    assert out["action"] == out["agent_action"] and not out["hand_picked"]
    assert snap["goal_cell"] is not None and snap["hand_picked"] is False
    assert snap["trajectory"].shape[0] == snap["steps"] + 1
    assert snap["coverage_m2"] >= before["coverage_m2"]
    assert out["env_ms"] > 0 and out["act_ms"] >= 0
    # snapshots are copies: a later step does not change an earlier one
    traj = snap["trajectory"].copy()
    s.step()
    np.testing.assert_array_equal(snap["trajectory"], traj)


def _far_valid_goal(snap: dict, avoid: int) -> int:
    valid = snap["valid_goals"]
    g = int(np.sqrt(valid.size))
    x0, y0, side = snap["map_frame"]
    cell = side / g
    best, best_d = None, -1.0
    for k in np.flatnonzero(valid):
        if k == avoid:
            continue
        r, c = divmod(int(k), g)
        d = np.hypot(
            x0 + (c + 0.5) * cell - snap["pose"][0], y0 + (r + 0.5) * cell - snap["pose"][1]
        )
        if 1.0 < d < 4.0 and d > best_d:
            best, best_d = int(k), d
    assert best is not None
    return best


def test_hand_picked_goal_keeps_the_agents_choice(frontier_session):
    s = frontier_session
    s.step()
    snap0 = s.snapshot()
    goal = _far_valid_goal(snap0, avoid=snap0["goal_cell"])
    cx, cy = s.cell_center(goal)
    d0 = np.hypot(cx - snap0["pose"][0], cy - snap0["pose"][1])
    out = s.step(goal=goal)
    snap = s.snapshot()
    assert out["hand_picked"] and out["action"] == goal
    assert snap["hand_picked"] and snap["goal_cell"] == goal
    assert snap["agent_action"] == out["agent_action"]  # the agent's own pick is kept
    assert np.hypot(cx - snap["pose"][0], cy - snap["pose"][1]) < d0  # it drove towards it
    assert s.goal_of_xy(cx, cy) == goal


def test_teleop_moves_one_motion(frontier_session):
    s = frontier_session
    snap0 = s.snapshot()
    s.teleop("left")
    snap1 = s.snapshot()
    turn = (snap1["pose"][2] - snap0["pose"][2] + np.pi) % (2 * np.pi) - np.pi
    assert turn == pytest.approx(np.radians(10), abs=1e-3)
    assert snap1["steps"] == snap0["steps"] + 1
    s.teleop(2)
    snap2 = s.snapshot()
    moved = np.hypot(*(snap2["pose"][:2] - snap1["pose"][:2]))
    assert moved <= 0.25 + 1e-6
    assert snap2["trajectory"].shape[0] == snap0["trajectory"].shape[0] + 2


def test_reset_changes_episode_and_notifies(frontier_session):
    s = frontier_session
    kinds = []
    s.subscribe(kinds.append)
    s.step()
    s.reset(seed=11)
    snap = s.snapshot()
    assert snap["seed"] == 11 and snap["decisions"] == 0 and snap["steps"] == 0
    assert kinds == ["step", "reset"]


def test_run_and_pause(frontier_session):
    s = frontier_session
    s.run(speed=20)
    deadline = time.monotonic() + 30
    while s.summary()["decisions"] < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    s.pause()
    assert not s.running
    n = s.summary()["decisions"]
    assert n >= 2
    time.sleep(0.1)  # a window in which a paused session must not step
    assert s.summary()["decisions"] == n


def test_concurrent_callers_are_serialised(frontier_session):
    s = frontier_session
    errors = []

    def work(fn):
        try:
            fn()
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(s.step,)) for _ in range(3)]
    threads += [threading.Thread(target=work, args=(lambda: s.teleop("right"),)) for _ in range(3)]
    threads += [threading.Thread(target=work, args=(s.snapshot,)) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    snap = s.snapshot()
    assert snap["decisions"] == 3
    # every low-level step (3 teleops + the decisions' steps) added exactly one pose
    assert snap["trajectory"].shape[0] == snap["steps"] + 1


def test_import_floor_plan_then_select_it(frontier_session, lab_home):
    s = frontier_session
    row = s.import_scene("../../My Room!.png", floor_plan_png())
    assert row["status"] == "imported" and row["name"] == "my_room"
    assert 2.0 < row["explorable_m2"] < 24.0
    assert row["name"] in [r["name"] for r in s.list_scenes()]
    s.reset(scene=row["name"], seed=0)
    assert s.scene.name == "my_room"
    s.step()
    # the same file again gets a fresh name instead of an error
    assert s.import_scene("My Room!.png", floor_plan_png())["name"] == "my_room-2"
    assert sorted(p.name for p in (lab_home / "scenes").iterdir()) == [
        "my_room-2.npz",
        "my_room.npz",
    ]


def test_ros_map_as_yaml_then_image(frontier_session):
    from pathlib import Path

    data = Path(__file__).parent.parent / "data"
    s = frontier_session
    before = s.list_scenes()
    waiting = s.import_scene("lse_arena.yaml", (data / "lse_arena.yaml").read_bytes())
    assert waiting["status"] == "waiting" and waiting["needs"] == "lse_arena.pgm"
    assert s.list_scenes() == before  # nothing imported yet
    row = s.import_scene("lse_arena.pgm", (data / "lse_arena.pgm").read_bytes())
    assert row["status"] == "imported" and row["name"] == "lse_arena"
    assert row["source"].startswith("rosmap") and row["explorable_m2"] > 2
    s.reset(scene="lse_arena")
    s.step()


BAD_CALLS = [
    ("goal -1", lambda s: s.step(goal=-1)),
    ("goal too big", lambda s: s.step(goal=100)),
    ("goal float", lambda s: s.step(goal=2.5)),
    ("goal text", lambda s: s.step(goal="north")),
    ("teleop 3", lambda s: s.teleop(3)),
    ("teleop jump", lambda s: s.teleop("jump")),
    ("unknown scene", lambda s: s.reset(scene="no-such-scene-here")),
    ("negative seed", lambda s: s.reset(seed=-1)),
    ("bad speed", lambda s: s.run(speed=0)),
    ("broken upload", lambda s: s.import_scene("plan.png", b"\x89PNG not really")),
    ("unsupported upload", lambda s: s.import_scene("evil.pkl", b"cos\nsystem\n(S'echo hi'\ntR.")),
    ("yaml that is no ROS map", lambda s: s.import_scene("map.yaml", b"just: [a, list]")),
    ("yaml image outside", lambda s: s.import_scene("map.yaml", b"image: ../../etc/passwd")),
    ("empty upload", lambda s: s.import_scene("plan.png", b"")),
    ("nameless upload", lambda s: s.import_scene("", floor_plan_png())),
    ("missing checkpoint", lambda s: s.load("/nonexistent/ckpt.npz")),
    ("decode without tree", lambda s: s.decode(0)),
    ("save without params", lambda s: s.save("/tmp/never-written.npz")),
]


@pytest.mark.parametrize("name,call", BAD_CALLS, ids=[b[0] for b in BAD_CALLS])
def test_bad_input_is_refused_and_changes_nothing(
    frontier_session, name, call, lab_home, same_snapshot
):
    s = frontier_session
    s.step()
    before = s.snapshot()
    scenes_before = s.list_scenes()
    with pytest.raises(SessionError) as info:
        call(s)
    assert str(info.value)
    same_snapshot(before, s.snapshot())
    assert s.list_scenes() == scenes_before
    assert not (lab_home / "scenes").exists() or not any((lab_home / "scenes").iterdir())


def test_oversized_upload_is_refused(lab_home, same_snapshot):
    from lab.baselines import FrontierAgent

    s = Session(agent=FrontierAgent(4), goals=4, max_upload_bytes=100)
    try:
        before = s.snapshot()
        with pytest.raises(SessionError, match="limit"):
            s.import_scene("plan.png", floor_plan_png())
        same_snapshot(before, s.snapshot())
    finally:
        s.close()


def test_corrupt_checkpoint_is_refused(frontier_session, tmp_path, same_snapshot):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 truncated zip")
    before = frontier_session.snapshot()
    with pytest.raises(SessionError, match="checkpoint"):
        frontier_session.load(bad)
    same_snapshot(before, frontier_session.snapshot())


def test_episode_end_refuses_more_steps(lab_home, same_snapshot):
    from lab.baselines import FrontierAgent

    s = Session(agent=FrontierAgent(4), goals=4, env_kwargs={"max_steps": 50})
    try:
        while not s.summary()["done"]:
            s.step()
        before = s.snapshot()
        with pytest.raises(SessionError, match="over"):
            s.step()
        with pytest.raises(SessionError, match="over"):
            s.teleop("w")
        same_snapshot(before, s.snapshot())
    finally:
        s.close()


def test_sanitize_filename():
    assert sanitize_filename("../../etc/passwd") == "passwd"
    assert sanitize_filename("C:\\Users\\me\\plan 1.PNG") == "plan_1.png"
    assert sanitize_filename("....png") == "upload.png"
    with pytest.raises(SessionError):
        sanitize_filename("   ")
