"""A race lane has one colour everywhere: the dropdown label, the chart's line, the 3D robot,
its pin, trajectory and goal, and its sensor map; at the end both robots are still shown,
each with a pin above the walls."""

from __future__ import annotations

import numpy as np
import pytest

from lab.server import render
from lab.session import Session


@pytest.fixture
def lab(tmp_path, monkeypatch):
    from lab.baselines import FrontierAgent
    from lab.server import start

    monkeypatch.setenv("LAB_HOME", str(tmp_path / "lab_home"))
    session = Session("studio", agent=FrontierAgent(10), goals=10, seed=1,
                      env_kwargs={"max_steps": 60, "local_steps": 20})  # fmt: skip
    served = start(session, host="127.0.0.1", port=0, image_hz=50.0)
    served.app.notify = lambda client, title, body, error=False: None
    yield served
    session.close()
    served.stop()


def _map_parts(img: np.ndarray, lanes: int = 2) -> list[np.ndarray]:
    """The lanes' captioned maps of `race_panel._maps` (side by side, 6-px gaps)."""
    w = (img.shape[1] - 6 * (lanes - 1)) // lanes
    return [img[:, i * (w + 6): i * (w + 6) + w] for i in range(lanes)]


def test_each_lane_has_one_colour_everywhere(lab):
    panel = lab.app.race_panel
    assert len(render.LANE_RGB) == len(render.LANE_NAMES) == 2
    assert len(set(render.LANE_RGB)) == 2
    race = panel.start()
    race.step()
    snap = panel.refresh()
    layer = panel.race_layer
    labels = (panel.agent_a.label, panel.agent_b.label)
    traces = {t.name: t for t in panel.plot.figure.data}
    maps = _map_parts(panel.maps_img.image)
    for i, (rgb, word) in enumerate(zip(render.LANE_RGB, render.LANE_NAMES)):
        lane = snap["lanes"][i]
        assert f"({word})" in labels[i]
        trace = traces[f"{lane['label']} {lane['agent']}"]
        assert trace.line.color == render.hex_color(rgb)
        for node in (layer.robots[i], layer.pins[i], layer.goals[i]):
            assert tuple(node.color) == rgb
        assert np.all(np.asarray(layer.trajectories[i].colors).reshape(-1, 3) == rgb)
        swatch = maps[i][10, 10]  # the caption's colour square
        assert tuple(swatch) == rgb
        body = maps[i][22:]
        assert np.all(body == rgb, axis=-1).sum() > 5  # the lane's robot marker on its map


def test_both_robots_stay_visible_above_the_walls_at_the_end(lab):
    app, panel = lab.app, lab.app.race_panel
    race = panel.start()
    race.run_to_end()
    snap = panel.refresh()
    assert snap["done"]
    layer = panel.race_layer
    heights = []
    for i, lane in enumerate(snap["lanes"]):
        assert layer.robots[i].visible and layer.pins[i].visible
        np.testing.assert_allclose(layer.pins[i].position[:2], lane["pose"][:2], atol=1e-5)
        heights.append(float(layer.pins[i].position[2]))
    assert min(heights) >= app.layer.pin_height  # above the walls, like the live robot's
    assert heights[1] - heights[0] > 2 * 0.9 * layer.pins[0].radius  # apart when side by side
    lab.session.stop_race()
    assert not any(p.visible for p in layer.pins)
