"""The Race tab: choose two agents, start / run / pause / step a `lab.session.race.Race`.

While a race is on, the 3D view shows both robots (each with a ball above the walls, so
neither hides behind one), trajectories and goals (the single-episode robot is hidden), the
tab overlays both coverage curves and shows both agents' sensor maps side by side, and at the
end a verdict names the winner. Each lane has one colour everywhere, `render.LANE_RGB`: in
the dropdown labels, the chart, the 3D nodes and the maps.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lab.server import render
from lab.server.markup import plot_text, text
from lab.session import MAX_SPEED, Session
from lab.session.race import MODES, RACE_AGENTS

Z_PATH = 0.06
PIN_RADIUS = 0.22


class RaceLayer:
    """Scene nodes of the two racers under ``/race``; created once, updated by assignment."""

    def __init__(self, server: Any, camera_height: float):
        sc = server.scene
        empty = np.zeros((1, 2, 3), np.float32)
        self.camera_height = camera_height
        self.robots, self.trajectories, self.goals, self.pins = [], [], [], []
        for i, color in enumerate(render.LANE_RGB):
            self.robots.append(sc.add_icosphere(
                f"/race/{i}/robot", radius=0.17, color=color, position=(0, 0, 0.17), visible=False
            ))  # fmt: skip
            self.trajectories.append(sc.add_line_segments(
                f"/race/{i}/trajectory", empty, color, thickness=0.05, visible=False
            ))  # fmt: skip
            self.goals.append(sc.add_icosphere(
                f"/race/{i}/goal", radius=0.15, color=color, position=(0, 0, 0.2), visible=False,
                opacity=0.6,
            ))  # fmt: skip
            self.pins.append(sc.add_icosphere(
                f"/race/{i}/pin", radius=PIN_RADIUS, color=color, position=(0, 0, 3.0),
                visible=False,
            ))  # fmt: skip

    def show(self, lanes: list[dict] | None, pin_height: float = 3.0) -> None:
        """Draw the lanes' views (None: hide everything); the pins float at ``pin_height``
        (above the walls), B's a little higher, so two robots in one spot show both."""
        for i in range(2):
            view = None if lanes is None else lanes[i]
            self.robots[i].visible = view is not None
            self.trajectories[i].visible = view is not None
            self.pins[i].visible = view is not None
            if view is None:
                self.goals[i].visible = False
                continue
            x, y, _ = view["pose"]
            self.robots[i].position = (x, y, 0.17)
            self.pins[i].position = (x, y, pin_height + 2.2 * PIN_RADIUS * i)
            self.trajectories[i].points = render.polyline_segments(
                view["trajectory"], Z_PATH + 0.01 * i
            )
            if view["goal_xy"] is not None:
                self.goals[i].position = (float(view["goal_xy"][0]), float(view["goal_xy"][1]), 0.2)
            self.goals[i].visible = view["goal_xy"] is not None


class RacePanel:
    """The Race tab's widgets and callbacks; `refresh()` pushes the race's state."""

    def __init__(self, server: Any, session: Session, layer: Any, guard: Any, push_lock: Any):
        from lab.scenes import CAMERA_HEIGHT

        gui = server.gui
        self.server, self.session, self.layer, self._lock = server, session, layer, push_lock
        self.race_layer = RaceLayer(server, CAMERA_HEIGHT)
        options = list(RACE_AGENTS)
        self.agent_a = gui.add_dropdown(f"Agent A ({render.LANE_NAMES[0]})", options,
                                        initial_value="frontier")  # fmt: skip
        self.agent_b = gui.add_dropdown(f"Agent B ({render.LANE_NAMES[1]})", options,
                                        initial_value="random")  # fmt: skip
        self.checkpoint = gui.add_text(
            "or B from checkpoint", initial_value="",
            hint="a checkpoint file; empty: use the dropdown")  # fmt: skip
        self.mode = gui.add_dropdown(
            "Lockstep", MODES, initial_value="step",
            hint="by env step (fair in distance) or by decision")  # fmt: skip
        self.start_btn = gui.add_button("Start race", hint="both agents, this scene and seed")
        self.run_btn = gui.add_button("Run race", disabled=True)
        self.pause_btn = gui.add_button("Pause race", disabled=True)
        self.step_btn = gui.add_button("Step race", disabled=True)
        self.stop_btn = gui.add_button("End race", disabled=True, hint="back to the live episode")
        self.speed = gui.add_slider("Race speed (ticks/s)", min=0.5, max=MAX_SPEED, step=0.5,
                                    initial_value=2.0)  # fmt: skip
        self.status_md = gui.add_markdown("No race yet: choose two agents and start.")
        self._fig = render.curve_figure({}, "race coverage", "ratio")
        self.plot = server.gui.add_plotly(self._fig, aspect=1.6)
        self.maps_img = gui.add_image(np.full((8, 8, 3), 255, np.uint8), label="sensor maps A | B",
                                      format="png")  # fmt: skip
        g = guard
        self.start_btn.on_click(g("Race", lambda e: self.start()))
        self.run_btn.on_click(g("Race", lambda e: self._race().run(self.speed.value)))
        self.pause_btn.on_click(g("Race", lambda e: self._race().pause()))
        self.step_btn.on_click(g("Race", lambda e: self._race().step()))
        self.stop_btn.on_click(g("Race", lambda e: self.session.stop_race()))

    def start(self) -> Any:
        b = self.checkpoint.value.strip() or self.agent_b.value
        return self.session.start_race([self.agent_a.value, b], mode=self.mode.value)

    def _race(self) -> Any:
        from lab.session import SessionError

        race = self.session.race
        if race is None:
            raise SessionError("no race: start one first")
        return race

    def refresh(self) -> dict | None:
        """Push the race (or its absence); returns the race snapshot shown."""
        race = self.session.race
        snap = None if race is None else race.snapshot()
        with self._lock, self.server.atomic():
            self._show_single(snap is None)
            self.race_layer.show(None if snap is None else snap["lanes"], self.layer.pin_height)
            active = snap is not None
            over = active and snap["done"]
            self.start_btn.disabled = active and snap["running"]
            self.run_btn.disabled = not active or over or snap["running"]
            self.pause_btn.disabled = not active or not snap["running"]
            self.step_btn.disabled = not active or over or snap["running"]
            self.stop_btn.disabled = not active
            if snap is None:
                self.status_md.content = "No race yet: choose two agents and start."
                return None
            self.status_md.content = _status(snap)
            series, colors = {}, {}
            for lane, color in zip(snap["lanes"], render.LANE_RGB):
                curve = lane["curve"] / max(lane["explorable_m2"], 1e-9)
                x = lane["curve_every"] * np.arange(1, curve.shape[0] + 1)
                name = plot_text(f"{lane['label']} {lane['agent']}")
                series[name], colors[name] = (x, curve), color
            self.plot.figure = render.curve_figure(series, "race coverage", "ratio", fig=self._fig,
                                                   colors=colors)  # fmt: skip
            self.maps_img.image = _maps(snap["lanes"])
        return snap

    def _show_single(self, visible: bool) -> None:
        # The live episode's robot makes way for the two racers.
        lay = self.layer
        for h in (lay.robot, lay.pin, lay.frustum, lay.trajectory):
            h.visible = visible
        if not visible:
            lay.path.visible = lay.goal.visible = lay.choice.visible = False


def _status(snap: dict) -> str:
    lines = [f"**Race** on {text(snap['scene'])}, seed {snap['seed']}, lockstep by "
             f"{text(snap['mode'])}"]
    for lane in snap["lanes"]:
        lines.append(
            f"{text(lane['label'])} **{text(lane['agent'])}**: decision {lane['decisions']} · "
            f"step {lane['steps']}/{lane['max_steps']} · {100 * lane['coverage_ratio']:.1f} %"
        )
    if snap["error"]:
        lines.append(f"race stopped: {text(snap['error'])}")
    if snap["verdict"] is not None:
        lines.append(f"**Verdict**: {text(snap['verdict']['text'], 400)}")
    return "  \n".join(lines)


def _maps(lanes: list[dict]) -> np.ndarray:
    images = []
    for lane, color in zip(lanes, render.LANE_RGB):
        obs = lane["obs_map"]
        img = render.to_display(render.sensor_map_rgb(obs[0], obs[1], obs[2]))
        img = render.draw_pose(img, lane["sensor_pose"], lane["map_frame"], color=color)
        images.append(render.caption(img, f"{lane['label']} {lane['agent']}", swatch=color))
    return render.side_by_side(images)
