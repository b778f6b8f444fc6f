"""`LabApp`: the page. Builds every GUI widget and scene node once, wires the callbacks to a
`Session`, and pushes the session's state to the (shared) handles after every change.

Cheap updates (poses, paths, text, buttons) go out at once; images and figures at most
`image_hz` times per second (software WebGL drops textures replaced faster than ~3 Hz),
with a timer that sends the latest state once the period has passed.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from lab.server import render
from lab.server.help import HELP_MARKDOWN
from lab.server.markup import text
from lab.server.race_panel import RacePanel
from lab.server.replay_panel import ReplayPanel
from lab.server.scene3d import OVERLAYS, SceneLayer, ray_floor_hit
from lab.server.train_panel import TrainPanel
from lab.server.tree_panel import TreePanel
from lab.session import MAX_SPEED, Session, SessionError
from lab.session.controls import button_states

log = logging.getLogger(__name__)




def _coverage_text(snap: dict) -> str:
    return f"Coverage: {snap['coverage_m2']:.1f} m² ({100 * snap['coverage_ratio']:.1f} %)"


class LabApp:
    """The lab page on one `viser.ViserServer`, driven by one `Session`.

    Args:
      session: the session to show and steer (the app subscribes to it).
      server: a running ViserServer; every handle is created on ``server`` (shared by all
        browsers), so every client sees the same state.
      image_hz: most image/figure updates per second.
      checkpoint_path: default path of the Save/Load checkpoint field.
      train_configs: names offered in the training config dropdown.
      record: record every episode (on by default in the page; the Replay tab switches it).
    """

    def __init__(
        self,
        session: Session,
        server: viser.ViserServer,
        *,
        image_hz: float = 2.5,
        checkpoint_path: str = "",
        train_configs: tuple[str, ...] = ("small",),
        record: bool = True,
    ):
        from lab.scenes import CAMERA_HEIGHT

        self.session = session
        self.server = server
        self._push_lock = threading.RLock()
        self._image_period = 1.0 / image_hz
        self._last_images = 0.0
        self._timer: threading.Timer | None = None
        self._syncing = False  # True while Python sets widget values (their callbacks ignore it)
        self._closed = False
        self._sticky: list[Any] = []  # notifications that stay until the next action
        self.layer = SceneLayer(server, CAMERA_HEIGHT)
        session.set_recording(record)
        self._build_gui(checkpoint_path, train_configs)
        server.scene.on_click()(self._guard("Click", self._on_click))
        self._unsubscribe = session.subscribe(self._on_session)
        self.refresh(images=True)
        self.train_panel.refresh(force=True)

    # -- building ----------------------------------------------------------------------------
    def _build_gui(self, checkpoint_path: str, train_configs: tuple[str, ...]) -> None:
        gui = self.server.gui
        snap = self.session.snapshot()
        gui.configure_theme(control_width="large", show_share_button=False)
        # Docked on both sides, the 3D view is the free space between the panels.
        gui.main_panel.dock_right()
        gui.main_panel.set_width(400)
        self._build_views(gui, snap)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Explore"):
            self._build_explore(gui, snap)
        with tabs.add_tab("Tree"):
            self.tree = TreePanel(self.server, self.session, self.layer, self._guard,
                                  self._push_lock)
        with tabs.add_tab("Race"):
            self.race_panel = RacePanel(self.server, self.session, self.layer, self._guard,
                                        self._push_lock)  # fmt: skip
        with tabs.add_tab("Replay"):
            self.replay_panel = ReplayPanel(self.server, self.session, self._guard,
                                            self._push_lock)  # fmt: skip
        with tabs.add_tab("Train"):
            self.train_panel = TrainPanel(self.server, self.session, self._guard,
                                          self._push_lock, self.notify, checkpoint_path,
                                          train_configs, self._image_period)
        with tabs.add_tab("Help"):
            gui.add_markdown(HELP_MARKDOWN)

    def _build_views(self, gui: Any, snap: dict) -> None:
        """What the robot sees and believes, docked left so it stays in view beside the 3D
        scene."""
        views = gui.add_panel()
        views.dock_left()
        views.set_width(380)
        with views.add_tab("Camera & maps"):
            self.camera_img = gui.add_image(
                render.camera_panel(snap["rgb"], snap["depth"]),
                label="first-person RGB | depth (near = bright)",
                format="jpeg",
            )
            self.maps_img = gui.add_image(self._maps_panel(snap), label="maps", format="png")
        self.views_panel = views

    def _build_explore(self, gui: Any, snap: dict) -> None:
        """The Explore tab: coverage, the episode's controls, teleop, the curve, display."""
        g = self._guard
        self.coverage_md = gui.add_markdown(_coverage_text(snap))
        self.status_md = gui.add_markdown("")
        with gui.add_folder("Episode"):
            names = [r["name"] for r in self.session.list_scenes()]
            if snap["scene"] not in names:
                names.append(snap["scene"])
            self.scene_dd = gui.add_dropdown(
                "Scene", names, initial_value=snap["scene"],
                hint="takes effect at once: a new episode starts in the chosen scene")
            self.scene_dd.on_update(g("Scene", self._on_scene))
            self.seed_num = gui.add_number("Seed", initial_value=int(snap["seed"]), min=0, step=1)
            self.reset_btn = gui.add_button("Reset",
                                            hint="new episode in the chosen scene and seed")
            self.reset_btn.on_click(g("Reset", lambda e: self.session.reset(
                scene=self.scene_dd.value, seed=int(self.seed_num.value))))
            self.step_btn = gui.add_button(
                "Step",
                hint=f"one decision: search, then drive up to {self.session.local_steps} steps",
            )
            self.step_btn.on_click(g("Step", lambda e: self.session.step()))
            self.run_btn = gui.add_button("Run")
            self.run_btn.on_click(g("Run", lambda e: self.session.run(speed=self.speed.value)))
            self.pause_btn = gui.add_button("Pause", disabled=True)
            self.pause_btn.on_click(g("Pause", lambda e: self.session.pause()))
            self.speed = gui.add_slider(
                "Speed (decisions/s)", min=0.5, max=MAX_SPEED, step=0.5, initial_value=2.0
            )
            self.speed.on_update(g("Speed", lambda e: self.session.set_speed(self.speed.value)))
            self.auto_next_cb = gui.add_checkbox(
                "Next episode automatically", initial_value=self.session.auto_next,
                hint="Run goes on into the next episode (next seed) when one ends")
            self.auto_next_cb.on_update(g("Next episode", lambda e: self.session.set_auto_next(
                self.auto_next_cb.value)))
            self.progress_bar = gui.add_progress_bar(0.0)
            self.upload = gui.add_upload_button(
                "Upload scene",
                hint="floor plan (PNG/JPG), ROS map (zip of YAML + image), mesh (OBJ/GLB/PLY/STL)",
            )
            self.upload.on_upload(g("Upload", self._on_upload))
            self.go_there_cb = gui.add_checkbox(
                "Go there", initial_value=False,
                hint="a clicked goal cell is followed over decisions until reached or given up")
            self.abandon_btn = gui.add_button("Abandon goal", disabled=True,
                                              hint="the agent chooses again")
            self.abandon_btn.on_click(g("Abandon goal", lambda e: self.session.go_to(None)))
            gui.add_markdown("*Click a goal cell on the floor to send the robot there: for one "
                             "decision, or with Go there until it arrives.*")
        with gui.add_folder("Teleop"):
            self.tele_fwd = gui.add_button("W Forward")
            self.tele_fwd.on_click(g("Teleop", lambda e: self.session.teleop("forward")))
            self.tele_left = gui.add_button("A Left")
            self.tele_left.on_click(g("Teleop", lambda e: self.session.teleop("left")))
            self.tele_right = gui.add_button("D Right")
            self.tele_right.on_click(g("Teleop", lambda e: self.session.teleop("right")))
        self._cov_fig = self._coverage_fig(snap)
        self.coverage_plot = gui.add_plotly(self._cov_fig, aspect=1.8)
        with gui.add_folder("Display"):
            self.overlay_dd = gui.add_dropdown(
                "Floor overlay", OVERLAYS, initial_value=self.layer.overlay
            )
            self.overlay_dd.on_update(
                g("Overlay", lambda e: self.layer.set_overlay(self.overlay_dd.value)))
            self.heat_cb = gui.add_checkbox("Goal heatmap", initial_value=True)
            self.heat_cb.on_update(g("Heatmap", lambda e: setattr(
                self.layer.heatmap, "visible", self.heat_cb.value)))
            self.mesh_cb = gui.add_checkbox("Scene mesh", initial_value=True)
            self.mesh_cb.on_update(g("Mesh", lambda e: setattr(
                self.layer.mesh, "visible", self.mesh_cb.value)))

    def _guard(self, title: str, fn: Callable[[Any], Any]) -> Callable[[Any], None]:
        """Run a callback; any failure becomes an error notification for the client that acted."""

        def wrapped(event: Any) -> None:
            self.clear_sticky()  # the next action retires the messages that waited for it
            try:
                fn(event)
            except SessionError as e:
                self.notify(getattr(event, "client", None), f"{title} refused", str(e), error=True)
            except Exception as e:  # the page must keep working whatever a callback hits
                log.exception("%s failed", title)
                self.notify(
                    getattr(event, "client", None),
                    f"{title} failed",
                    f"{type(e).__name__}: {e}",
                    error=True,
                )

        return wrapped

    def notify(self, client: Any, title: str, body: str, *, error: bool = False) -> None:
        """A notification for ``client`` (all clients when None). Errors stay until closed;
        the others (an upload imported, a checkpoint saved) stay until the next action on the
        page, so a message is never gone before it is read."""
        targets = [client] if client is not None else list(self.server.get_clients().values())
        for c in targets:
            try:
                handle = c.add_notification(
                    title,
                    body,
                    color="red" if error else "green",
                    auto_close_seconds=None,
                )
            except Exception:
                log.exception("notification failed")
                continue
            if not error:
                with self._push_lock:
                    self._sticky.append(handle)

    def clear_sticky(self) -> None:
        """Close the notifications that were waiting for the next action."""
        with self._push_lock:
            handles, self._sticky = self._sticky, []
        for h in handles:
            try:
                h.remove()
            except Exception:  # the client may have gone
                log.debug("sticky notification already gone", exc_info=True)

    # -- callbacks ---------------------------------------------------------------------------
    def _on_click(self, event: Any) -> None:
        self.handle_click(event.ray_origin, event.ray_direction)

    def handle_click(self, ray_origin, ray_direction) -> int | None:
        """A click ray: the goal cell under it (on the floor) becomes the next, hand-picked goal."""
        hit = ray_floor_hit(ray_origin, ray_direction)
        if hit is None:
            return None
        goal = self.session.goal_of_xy(*hit)
        if self.go_there_cb.value:
            self.session.go_to(goal)  # Step and Run follow it from now on
            if not self.session.running:
                self.session.step()
        else:
            self.session.step(goal=goal)
        return goal

    def _on_scene(self, event: Any) -> None:
        # a user's choice (not the page following the session): start the chosen scene now
        name = self.scene_dd.value
        if self._syncing or name == self.session.scene.name:
            return
        self.session.reset(scene=name, seed=int(self.seed_num.value))

    def _on_upload(self, event: Any) -> None:
        uploaded = self.upload.value
        self.handle_upload(uploaded.name, uploaded.content, getattr(event, "client", None))

    def handle_upload(self, name: str, content: bytes, client: Any = None) -> dict:
        """Import an uploaded scene, add it to the dropdown and start exploring it."""
        limit = self.session.max_upload_bytes
        if len(content) > limit:
            raise SessionError(
                f"{name!r} is {len(content) / 2**20:.1f} MB, over the {limit / 2**20:.0f} MB limit"
            )
        row = self.session.import_scene(name, content)
        if row["status"] == "waiting":  # a ROS map YAML: its image comes next
            self.notify(client, "ROS map YAML received", row["message"])
            return row
        self._sync_scene_options(select=row["name"])
        self.session.reset(scene=row["name"], seed=int(self.seed_num.value))
        self.notify(
            client,
            "Scene imported",
            f"{row['name']}: {row['explorable_m2']:.1f} m² explorable; now exploring it",
        )
        return row

    def _on_session(self, kind: str) -> None:
        if self._closed:
            return
        if kind == "train":
            self.train_panel.refresh()
        elif kind == "scenes":
            self._sync_scene_options()
        elif kind == "race":
            self.race_panel.refresh()
        elif kind == "recording":
            self.replay_panel.rescan()
        else:
            if kind == "replay":
                self.replay_panel.sync()
            self.refresh()

    # -- pushing state -----------------------------------------------------------------------
    def refresh(self, images: bool | None = None) -> dict | None:
        """Push the session's state to the page; returns the snapshot pushed.

        ``images``: True forces images and figures now, False skips them, None (default)
        sends them if the throttle period has passed and schedules them otherwise.
        """
        with self.session.priority():
            return self._refresh(images)

    def _refresh(self, images: bool | None) -> dict | None:
        snap = self.session.snapshot()
        with self._push_lock:
            if self._closed and images is None:
                return None
            with self.server.atomic():
                self._push_fast(snap)
            now = time.monotonic()
            if images or (images is None and now - self._last_images >= self._image_period):
                with self.server.atomic():
                    self._push_images(snap)
                self._last_images = time.monotonic()
            elif images is None:
                self._schedule_images(self._image_period - (now - self._last_images))
        return snap

    def _schedule_images(self, delay: float) -> None:
        if self._timer is not None and self._timer.is_alive():
            return
        self._timer = threading.Timer(max(0.0, delay), self._flush_images)
        self._timer.daemon = True
        self._timer.start()

    def _flush_images(self) -> None:
        if self._closed:
            return
        try:
            snap = self.session.snapshot()
            with self.session.priority(), self._push_lock, self.server.atomic():
                if self._closed:
                    return
                self._push_images(snap)
                self._last_images = time.monotonic()
        except Exception:
            log.exception("image update failed")

    def _push_fast(self, snap: dict) -> None:
        from lab.scenes import scene_mesh

        scene = self.session.shown_scene
        if (
            self.layer._scene_key is None
            or self.layer._scene_key[0] != scene.name
            or self.layer.frame != snap["map_frame"]
        ):
            self.layer.set_scene(scene.name, scene_mesh(scene), snap["map_frame"], snap["goals"])
            self.layer.heatmap.visible = self.heat_cb.value
            self.layer.mesh.visible = self.mesh_cb.value
            self.layer.set_overlay(self.overlay_dd.value)
        self.layer.update_agent(snap)
        self.coverage_md.content = _coverage_text(snap)
        goal = snap["goal_cell"]
        parts = [
            f"**{text(snap['scene'])}** seed {snap['seed']} · agent **{text(snap['agent'])}**"
            + (f" ({text(snap['agent_from'])})" if snap.get("agent_from") else ""),
            f"decision {snap['decisions']} · step {snap['steps']}/{snap['max_steps']}"
            + (f" · {snap['decision_rate']:.1f} decisions/s"
               if snap["running"] and snap.get("decision_rate") else "")
            + (" · **episode over**" if snap["done"] else ""),
        ]
        if snap.get("target_note"):
            parts.append(f"go there: {text(snap['target_note'])}")
        if goal is not None:
            who = "hand-picked" if snap["hand_picked"] else "agent's choice"
            line = f"goal cell {goal} ({who})"
            if snap["hand_picked"] and snap["agent_action"] is not None:
                line += f"; the agent would have chosen {snap['agent_action']}"
            parts.append(line)
        if snap["agent_note"]:
            parts.append(f"*{text(snap['agent_note'])}*")
        if snap["replay"] is not None:
            parts.insert(0, f"**replaying** {text(snap['replay']['name'])} "
                            "(Replay tab: back to live)")
        if snap["run_error"]:
            parts.append(f"run stopped: {text(snap['run_error'])}")
        self.status_md.content = "  \n".join(parts)
        self._apply_buttons(button_states(snap))
        self.progress_bar.value = float(np.clip(100 * snap["steps"] / max(snap["max_steps"], 1),
                                                0, 100))
        self.abandon_btn.disabled = snap.get("target") is None or snap["replay"] is not None
        self._syncing = True
        try:
            live = self.session.scene.name
            if self.scene_dd.value != live and live in self.scene_dd.options:
                self.scene_dd.value = live
            self.tree.sync(snap)
        finally:
            self._syncing = False

    def _apply_buttons(self, enabled: dict[str, bool]) -> None:
        """The episode buttons from `lab.session.controls.button_states`."""
        for name, buttons in (("reset", [self.reset_btn]), ("step", [self.step_btn]),
                              ("run", [self.run_btn]), ("pause", [self.pause_btn]),
                              ("teleop", [self.tele_fwd, self.tele_left, self.tele_right])):
            for b in buttons:
                b.disabled = not enabled[name]

    def _push_images(self, snap: dict) -> None:
        truth, sensor, pred = self._map_images(snap)
        self.camera_img.image = render.camera_panel(snap["rgb"], snap["depth"])
        self.maps_img.image = self._maps_panel(snap, (truth, sensor, pred))
        self.layer.update_images(snap, truth, sensor, pred)
        self.coverage_plot.figure = self._coverage_fig(snap)
        self.tree.push_figure(snap)

    def _map_images(self, snap: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Truth, sensor and predicted maps as display images of the map frame (top = high y)."""
        frame, m = snap["map_frame"], snap["obs_map"].shape[-1]

        def rs(grid: np.ndarray) -> np.ndarray:
            return render.resample_to_frame(grid, snap["scene_origin"], snap["resolution"],
                                            frame, m)

        truth = render.truth_map_rgb(
            rs(snap["gt_obstacle"]), rs(snap["gt_explorable"]), rs(snap["map_explored"])
        )
        obs = snap["obs_map"]
        sensor = render.sensor_map_rgb(obs[0], obs[1], obs[2])
        pred = (
            None
            if snap["predicted_map"] is None
            else render.predicted_map_rgb(snap["predicted_map"])
        )
        truth = render.draw_pose(render.to_display(truth), snap["pose"], frame)
        sensor = render.draw_pose(render.to_display(sensor), snap["sensor_pose"], frame)
        if pred is not None:
            pose = (
                snap["predicted_pose"]
                if snap["predicted_pose"] is not None
                else snap["sensor_pose"]
            )
            pred = render.draw_pose(render.to_display(pred), pose, frame, color=(31, 111, 235))
        return truth, sensor, pred

    def _maps_panel(self, snap: dict, images: tuple | None = None) -> np.ndarray:
        truth, sensor, pred = images if images is not None else self._map_images(snap)
        top = render.side_by_side(
            [render.caption(truth, "ground truth"), render.caption(sensor, "sensor map")]
        )
        if pred is None:
            pred = render.placeholder(sensor.shape[:2], self._no_prediction_note())
        goals = goal_weights_image(snap, sensor.shape[:2])
        bottom = render.side_by_side(
            [render.caption(pred, "predicted (SLAM head)"),
             render.caption(goals, "goal weights (the search's visits)")]
        )
        return np.concatenate([top, np.full((6, top.shape[1], 3), 255, np.uint8), bottom], axis=0)

    def _no_prediction_note(self) -> str:
        # an agent with a SLAM head predicts at every decision; before the first it has none yet
        if callable(getattr(self.session.agent, "decode", None)):
            return "waiting for the first decision"
        return "no SLAM head (baseline agent)"

    def _coverage_fig(self, snap: dict) -> Any:
        """The episode's coverage ratio every `curve_every` steps, on a 0-1 axis from the
        start (the title gives m² and %)."""
        curve = snap["curve"] / max(float(snap["explorable_m2"]), 1e-9)
        steps = snap["curve_every"] * np.arange(1, curve.shape[0] + 1)
        fig = getattr(self, "_cov_fig", None)
        new = fig is None
        fig = render.curve_figure(
            {"coverage ratio": (steps, curve)}, _coverage_text(snap), "ratio", fig=fig
        )
        if new:
            render.ratio_axis(fig)
            fig.update_layout(xaxis=dict(range=[0, snap["max_steps"]], title="step"))
        return fig

    def _sync_scene_options(self, select: str | None = None) -> None:
        names = [r["name"] for r in self.session.list_scenes()]
        current = self.session.scene.name
        if current not in names:
            names.append(current)
        with self._push_lock:
            self._syncing = True
            try:
                self.scene_dd.options = names
                self.scene_dd.value = select if select in names else current
            finally:
                self._syncing = False

    def close(self) -> None:
        """Stop pushing (the server itself stays up; the session is not closed)."""
        with self._push_lock:
            self._closed = True
        self._unsubscribe()
        self.replay_panel.stop_playing()
        self.train_panel.close()
        if self._timer is not None:
            self._timer.cancel()


def goal_weights_image(snap: dict, shape: tuple[int, int]) -> np.ndarray:
    """The root's visit share per goal cell as a ``shape`` RGB image of the map frame (top =
    high y; unreachable cells grey), or a note when the agent does not search."""
    if snap.get("weights") is None:
        return render.placeholder(shape, "no search (baseline agent)"
                                  if snap["decisions"] else "waiting for the first decision")
    import cv2

    rgba = render.heatmap_rgba(snap["weights"], int(snap["goals"]), snap.get("valid_goals"))
    rgba = cv2.resize(rgba, (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST)
    alpha = rgba[..., 3:4].astype(np.float32) / 255.0
    img = 255.0 * (1 - alpha) + rgba[..., :3].astype(np.float32) * alpha
    return img.astype(np.uint8)
