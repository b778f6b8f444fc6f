"""A real ViserServer on port 0, driven through the session: the page's handles follow the
session."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest
import viser.transforms as vtf

from lab.session import Session, SessionError


@pytest.fixture(autouse=True)
def lab_home(tmp_path, monkeypatch):
    monkeypatch.setenv("LAB_HOME", str(tmp_path / "lab_home"))


@pytest.fixture
def lab():
    from lab.baselines import FrontierAgent
    from lab.server import start

    session = Session(agent=FrontierAgent(10), goals=10, seed=1)
    served = start(session, host="127.0.0.1", port=0, image_hz=20.0)
    served.notes = []
    served.app.notify = lambda client, title, body, error=False: served.notes.append(
        (title, body, error)
    )
    yield served
    session.close()
    served.stop()


def wait_for(cond, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


def test_server_listens_on_a_free_loopback_port(lab):
    assert lab.port > 0 and lab.url == f"http://127.0.0.1:{lab.port}"
    assert lab.app.coverage_md.content.startswith("Coverage: ")


def test_step_updates_shared_handles(lab):
    app, session = lab.app, lab.session
    text0 = app.coverage_md.content
    traj0 = app.layer.trajectory.points.shape[0]
    session.step()
    snap = session.snapshot()
    np.testing.assert_allclose(app.layer.robot.position[:2], snap["pose"][:2], atol=1e-5)
    np.testing.assert_allclose(app.layer.frustum.position[:2], snap["pose"][:2], atol=1e-5)
    assert app.layer.trajectory.points.shape[0] == snap["trajectory"].shape[0] - 1 > traj0 - 1
    assert (
        app.coverage_md.content
        == f"Coverage: {snap['coverage_m2']:.1f} m² ({100 * snap['coverage_ratio']:.1f} %)"
    )
    assert app.layer.goal.visible
    np.testing.assert_allclose(app.layer.goal.position[:2], snap["goal_xy"], atol=1e-5)
    assert "decision 1" in app.status_md.content
    if snap["coverage_m2"] != float(text0.split()[1]):
        assert app.coverage_md.content != text0
    # images follow at most image_hz later (throttled, then flushed by a timer)
    from lab.server.render import camera_panel

    expected = camera_panel(snap["rgb"], snap["depth"])
    assert wait_for(lambda: np.array_equal(app.camera_img.image, expected))


def test_click_on_the_floor_sends_the_robot_there(lab):
    app, session = lab.app, lab.session
    snap = session.snapshot()
    valid = np.flatnonzero(snap["valid_goals"])
    goal = int(valid[len(valid) // 2])
    cx, cy = session.cell_center(goal)
    # a ray from above, slanted, that meets z = 0 at the cell centre
    origin = np.array([cx - 2.0, cy - 3.0, 6.0])
    direction = np.array([cx, cy, 0.0]) - origin
    direction /= np.linalg.norm(direction)
    assert app.handle_click(origin, direction) == goal
    snap = session.snapshot()
    assert snap["goal_cell"] == goal and snap["hand_picked"]
    assert app.handle_click(origin, -direction) is None  # pointing at the sky: nothing happens
    assert session.snapshot()["decisions"] == 1


def test_buttons_drive_the_session_and_errors_notify(lab):
    app, session = lab.app, lab.session
    app.step_btn.value = True  # a click from Python runs the same callback
    assert session.summary()["decisions"] == 1
    steps = session.summary()["steps"]
    heading = session.snapshot()["pose"][2]
    wxyz_before = np.array(app.layer.frustum.wxyz)
    app.tele_left.value = True
    snap = session.snapshot()
    assert snap["steps"] == steps + 1
    assert (snap["pose"][2] - heading) % (2 * np.pi) == pytest.approx(np.radians(10), abs=1e-3)
    # the frustum turned with the robot: it looks level along the new heading, image down = -z
    rot = vtf.SO3(np.array(app.layer.frustum.wxyz))
    h = snap["pose"][2]
    forward, down = rot.apply(np.array([0.0, 0.0, 1.0])), rot.apply(np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(forward, [np.cos(h), np.sin(h), 0.0], atol=1e-5)
    np.testing.assert_allclose(down, [0.0, 0.0, -1.0], atol=1e-5)
    assert not np.allclose(app.layer.frustum.wxyz, wxyz_before, atol=1e-3)
    # a refused request becomes an error notification and the page keeps working
    app.train_panel.ckpt_text.value = "/nonexistent/x.npz"
    app.train_panel.load_btn.value = True
    assert lab.notes and lab.notes[-1][2] and "does not exist" in lab.notes[-1][1]
    app.step_btn.value = True
    assert session.summary()["decisions"] == 2


def test_uploads_refused_and_accepted(lab):
    app, session = lab.app, lab.session
    with pytest.raises(SessionError):
        app.handle_upload("broken.png", b"not an image at all")
    assert session.scene.name != "broken"
    img = np.full((80, 120), 255, np.uint8)
    cv2.rectangle(img, (0, 0), (119, 79), 0, 3)
    ok, buf = cv2.imencode(".png", img)
    assert ok
    row = app.handle_upload("room.png", buf.tobytes())
    assert session.scene.name == row["name"] == "room"
    assert "room" in app.scene_dd.options and app.scene_dd.value == "room"
    assert lab.notes[-1][0] == "Scene imported"
    # the 3D scene was rebuilt for the new map frame
    snap = session.snapshot()
    assert app.layer.frame == snap["map_frame"]


def test_upload_over_the_limit_is_refused(lab):
    lab.session.max_upload_bytes = 100
    with pytest.raises(SessionError, match="limit"):
        lab.app.handle_upload("big.png", b"x" * 101)


def test_overlay_switch(lab):
    app = lab.app
    app.overlay_dd.value = "sensor map"
    assert app.layer.overlays["sensor map"].visible
    assert not app.layer.overlays["ground truth"].visible
    app.overlay_dd.value = "none"
    assert not any(h.visible for h in app.layer.overlays.values())


def test_images_are_throttled_then_flushed(lab):
    from lab.server.render import camera_panel

    app, session = lab.app, lab.session
    app._image_period = 0.8  # the page's throttle, slowed down so the test can see it
    app.refresh(images=True)
    session.step()  # its images are not due yet: fast parts now, images by a timer
    snap = session.snapshot()
    expected = camera_panel(snap["rgb"], snap["depth"])
    np.testing.assert_allclose(app.layer.robot.position[:2], snap["pose"][:2], atol=1e-5)
    assert not np.array_equal(app.camera_img.image, expected)
    assert wait_for(lambda: np.array_equal(app.camera_img.image, expected), 5.0)


def test_training_panel_shows_state(lab):
    app = lab.app
    panel = app.train_panel
    panel.refresh(force=True)
    assert panel.train_md.content.startswith("Training: **idle**")
    assert not panel.train_start.disabled
    assert panel.train_pause.disabled and panel.train_stop.disabled
    panel.train_pause.value = True  # refused: nothing is running
    assert lab.notes[-1][0] == "Training refused" and "not running" in lab.notes[-1][1]
