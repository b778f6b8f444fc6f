"""The Race and Replay tabs on a real ViserServer, and the literals that now come from the env."""

from __future__ import annotations

import numpy as np
import pytest

from lab.session import MAX_SPEED, Session, SessionError


@pytest.fixture(autouse=True)
def lab_home(tmp_path, monkeypatch):
    monkeypatch.setenv("LAB_HOME", str(tmp_path / "lab_home"))
    return tmp_path / "lab_home"


@pytest.fixture
def lab():
    from lab.baselines import FrontierAgent
    from lab.server import start

    session = Session("studio", agent=FrontierAgent(10), goals=10, seed=1,
                      env_kwargs={"max_steps": 120, "local_steps": 20})  # fmt: skip
    served = start(session, host="127.0.0.1", port=0, image_hz=50.0)
    served.app.notify = lambda client, title, body, error=False: None
    yield served
    session.close()
    served.stop()


def test_page_literals_come_from_env_and_session(lab):
    app, session = lab.app, lab.session
    assert app.speed.max == MAX_SPEED
    session.step()
    assert "/120" in app.status_md.content and "/1000" not in app.status_md.content
    while not session.summary()["done"]:
        session.step()
    snap = app.refresh(images=True)
    xs = app.coverage_plot.figure.data[0].x
    assert list(xs) == list(snap["curve_every"] * np.arange(1, len(xs) + 1))
    assert "20 steps" in app.step_btn.hint


def test_race_tab_shows_two_robots_and_two_curves(lab):
    app, session = lab.app, lab.session
    panel = app.race_panel
    race = panel.start()
    for _ in range(3):
        race.step()
    snap = panel.refresh()
    for i, lane in enumerate(snap["lanes"]):
        assert panel.race_layer.robots[i].visible
        np.testing.assert_allclose(
            panel.race_layer.robots[i].position[:2], lane["pose"][:2], atol=1e-5
        )
    assert not app.layer.robot.visible  # the single robot makes way
    names = [t.name for t in panel.plot.figure.data]
    assert names == ["A frontier", "B random"]
    race.run_to_end()
    snap = panel.refresh()
    assert snap["verdict"] is not None and "Verdict" in panel.status_md.content
    assert snap["verdict"]["winner"] in panel.status_md.content
    session.stop_race()
    assert not panel.race_layer.robots[0].visible and app.layer.robot.visible


def test_replay_tab_seeks_and_returns_to_live(lab):
    app, session = lab.app, lab.session
    assert session.recording  # on by default in the page
    start_pose = session.snapshot()["pose"]
    while not session.summary()["done"]:
        session.step()
    end_pose = session.snapshot()["pose"]
    panel = app.replay_panel
    paths = panel.rescan()
    assert paths[0] == str(session.last_recording)
    info = panel.open(paths[0])
    assert panel.slider.max == info["decisions"] and not panel.live_btn.disabled
    np.testing.assert_allclose(app.layer.robot.position[:2], end_pose[:2], atol=1e-5)
    panel.slider.value = 0  # as a browser would move it
    assert session.snapshot()["replay"]["decision"] == 0
    np.testing.assert_allclose(app.layer.robot.position[:2], start_pose[:2], atol=1e-5)
    assert app.step_btn.disabled
    with pytest.raises(SessionError):
        session.step()
    panel.back_to_live()
    assert not session.replaying and panel.live_btn.disabled
    np.testing.assert_allclose(app.layer.robot.position[:2], end_pose[:2], atol=1e-5)
