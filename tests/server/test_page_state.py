"""The Explore, Train and Replay tabs tell the session's real state: buttons, progress and
rate, go there, the next episode, scene choice, messages that wait for the next action, the
loaded agent in the header, recordings by their time, no empty map slot, and the agent the
Train tab trains."""

from __future__ import annotations

import numpy as np
import pytest

from lab.server.markup import text
from lab.server.replay_panel import recording_label, recording_labels
from lab.session import Session
from tests.browser.helpers import wait_for


@pytest.fixture(autouse=True)
def lab_home(tmp_path, monkeypatch):
    monkeypatch.setenv("LAB_HOME", str(tmp_path / "lab_home"))


class Saving:
    """A frontier agent with parameters to save and load (a file holding its name)."""

    def __init__(self):
        from lab.baselines import FrontierAgent

        self.inner = FrontierAgent(10)
        self.name = "frontier"

    def reset(self, obs, info, seed=None):
        self.inner.reset(obs, info, seed=seed)

    def act(self, obs, info):
        return self.inner.act(obs, info)

    def save(self, path):
        open(path, "w").write(self.name)
        return path

    def load(self, path):
        self.name = open(path).read()


@pytest.fixture
def lab():
    from lab.server import start

    session = Session("studio", agent=Saving(), goals=10, seed=1,
                      env_kwargs={"max_steps": 100})
    served = start(session, host="127.0.0.1", port=0, image_hz=50.0)
    served.notes = []
    yield served
    session.close()
    served.stop()


def enabled(app) -> dict[str, bool]:
    return {n: not getattr(app, f"{n}_btn").disabled for n in ("reset", "step", "run", "pause")}


def test_buttons_follow_pause_and_the_episodes_end(lab):
    app, session = lab.app, lab.session
    assert enabled(app) == {"reset": True, "step": True, "run": True, "pause": False}
    session.run(speed=1.0)
    session.pause()  # the loop's last notification comes after it stopped counting as running
    assert enabled(app) == {"reset": True, "step": True, "run": True, "pause": False}
    while not session.summary()["done"]:
        session.step()
    assert enabled(app) == {"reset": True, "step": False, "run": False, "pause": False}
    assert app.tele_fwd.disabled and app.progress_bar.value == pytest.approx(100.0)


def test_progress_rate_and_the_empty_plot(lab):
    app, session = lab.app, lab.session
    fig = app.coverage_plot.figure
    assert tuple(fig.layout.yaxis.range) == (0.0, 1.02)  # a ratio axis before any data
    session.step()
    snap = session.snapshot()
    assert app.progress_bar.value == pytest.approx(100 * snap["steps"] / snap["max_steps"])
    assert f"step {snap['steps']}/100" in app.status_md.content
    session.run(speed=20.0)
    wait_for(lambda: "decisions/s" in app.status_md.content or session.summary()["done"], 30,
             "the decision rate")
    session.pause()
    ys = np.asarray(app.refresh(images=True) and app.coverage_plot.figure.data[0].y)
    assert ys.size and np.all((0 <= ys) & (ys <= 1))


def test_no_blank_map_slot(lab):
    app, session = lab.app, lab.session
    session.step()
    app.refresh(images=True)
    img = app.maps_img.image
    h, w = img.shape[:2]
    corner = img[h // 2 + 20:, w // 2 + 10:]
    assert (corner < 250).any()  # the goal-weights panel (or its note) fills the fourth slot


def test_go_there_keeps_the_clicked_goal(lab):
    app, session = lab.app, lab.session
    snap = session.snapshot()
    valid = np.flatnonzero(snap["valid_goals"])
    far = max(valid, key=lambda k: np.hypot(*(np.array(session.cell_center(int(k)))
                                              - snap["pose"][:2])))
    x, y = session.cell_center(int(far))
    app.go_there_cb.value = True
    goal = app.handle_click(np.array([x, y, 5.0]), np.array([0.0, 0.0, -1.0]))
    assert goal == far and session.snapshot()["goal_cell"] == far
    if session.summary()["target"] is not None:  # not there yet: the next Step goes on
        assert not app.abandon_btn.disabled and "go there" in app.status_md.content
        app.step_btn.value = True
        assert session.snapshot()["goal_cell"] == far and session.snapshot()["hand_picked"]
    if session.summary()["target"] is not None:
        app.abandon_btn.value = True
        assert session.summary()["target"] is None and app.abandon_btn.disabled


def test_choosing_a_scene_starts_it_at_once(lab):
    app, session = lab.app, lab.session
    other = next(n for n in app.scene_dd.options if n != session.scene.name)
    app.scene_dd.value = other
    assert session.scene.name == other and session.summary()["decisions"] == 0
    assert "at once" in app.scene_dd.hint


def test_the_next_episode_option_reaches_the_session(lab):
    lab.app.auto_next_cb.value = True
    assert lab.session.auto_next
    lab.app.auto_next_cb.value = False
    assert not lab.session.auto_next


class Client:
    def __init__(self):
        self.shown: list[list] = []

    def add_notification(self, title, body, **kw):
        note = [title, kw]
        self.shown.append(note)

        class Handle:
            def remove(self_inner):
                self.shown.remove(note)

        return Handle()


def test_messages_stay_until_the_next_action(lab):
    app = lab.app
    client = Client()
    app.notify(client, "Scene imported", "room: 4.0 m² explorable")
    assert [n[0] for n in client.shown] == ["Scene imported"]
    assert client.shown[0][1]["auto_close_seconds"] is None  # it does not vanish by itself
    app.notify(client, "Upload refused", "bad file", error=True)
    app.step_btn.value = True  # the next action
    assert [n[0] for n in client.shown] == ["Upload refused"]  # errors stay until closed


def test_the_header_names_the_loaded_checkpoint(lab, tmp_path):
    app, session = lab.app, lab.session
    assert "(" not in app.status_md.content.split("·")[1]
    path = tmp_path / "run7.ckpt"
    path.write_text("frontier")
    app.train_panel.ckpt_text.value = str(path)
    app.train_panel.load_btn.value = True
    assert session.summary()["agent_from"] == "run7.ckpt"
    assert f"agent **frontier** ({text('run7.ckpt')})" in app.status_md.content


def test_recordings_are_listed_by_their_time():
    name = "cosy-flat-2-frontier-20261224-134501.npz"
    assert recording_label(name) == "2026-12-24 13:45:01 · cosy-flat-2-frontier"
    assert recording_label("mine.npz") == "mine.npz"
    labels = recording_labels([f"/a/very/long/folder/{name}", f"/b/{name}", "/c/mine.npz"])
    assert list(labels) == ["2026-12-24 13:45:01 · cosy-flat-2-frontier",
                            "2026-12-24 13:45:01 · cosy-flat-2-frontier (2)", "mine.npz"]
    assert labels["mine.npz"] == "/c/mine.npz"


def test_the_replay_list_shows_labels_and_opens_by_them(lab):
    app, session = lab.app, lab.session
    while not session.summary()["done"]:
        session.step()
    panel = app.replay_panel
    paths = panel.rescan()
    assert paths[0] == str(session.last_recording)
    first = panel.files_dd.options[0]
    assert first == recording_label(session.last_recording.name) and "/" not in first
    panel.open_btn.value = True
    assert session.replaying and session.snapshot()["replay"]["path"] == paths[0]
    assert enabled(app) == {"reset": False, "step": False, "run": False, "pause": False}
    panel.back_to_live()


def test_the_train_tab_ticks_while_the_first_update_compiles(lab, monkeypatch):
    import re
    import threading

    import lab.nts as nts

    release = threading.Event()

    def compiling(config, out_dir, **kwargs):  # no record, no event: XLA at work
        release.wait(60)
        return {}

    monkeypatch.setattr(nts, "train", compiling)
    served = lab.app
    try:
        served.train_panel.train_start.value = True
        wait_for(lambda: "compiling (first time only)" in served.train_panel.train_md.content, 30,
                 "the compiling line")  # the panel's pushes are throttled

        def seconds() -> int:
            m = re.search(r"· (\d+) s", served.train_panel.train_md.content)
            return -1 if m is None else int(m.group(1))

        wait_for(lambda: seconds() >= 2, 30, "the elapsed time to tick")
        assert "compiling (first time only)" in served.train_panel.train_md.content
    finally:
        release.set()


def test_the_train_tab_trains_the_chosen_agent(lab, monkeypatch):
    import threading

    from lab.baselines.ans import trainer

    release, seen = threading.Event(), {}

    def fake_train(cfg, out, resume=False, progress=False, **hooks):
        seen["cfg"] = cfg
        release.wait(60)
        return {}

    monkeypatch.setattr(trainer, "train", fake_train)
    served = lab.app
    try:
        served.train_panel.train_agent_dd.value = "ANS"
        assert served.train_panel.config_dd.disabled  # the presets are NTS's
        served.train_panel.train_start.value = True
        wait_for(lambda: "cfg" in seen, 30, "the ANS trainer to start")
        assert seen["cfg"].goals == lab.session.goals
        assert lab.session.train.status()["agent"] == "ans"
        wait_for(lambda: "(ans)" in served.train_panel.train_md.content, 30,
                 "the panel to name ANS")
    finally:
        release.set()
    served.train_panel.train_agent_dd.value = "NTS"
    assert not served.train_panel.config_dd.disabled
