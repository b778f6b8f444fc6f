"""The Train tab: choose the agent (NTS or ANS) and NTS's preset, start / pause / resume / stop
a `lab.session.training.Training`, its progress, loss and coverage curves, and the checkpoint
Save / Load of the agent acting in the episode.

Status pushes are throttled like the page's images; while the first update compiles (no
record comes for minutes) a timer ticks the elapsed time every `TRAIN_TICK_S`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from lab.server import render
from lab.server.markup import text
from lab.session import Session, SessionError

TRAIN_TICK_S = 1.0  # the elapsed time's refresh while compiling
TRAIN_COVERAGE_TITLE = "training coverage (episode end)"
TRAIN_AGENTS = ("NTS", "ANS")  # the choice; `Training.start(agent=...)` takes them lower-case


class TrainPanel:
    """The Train tab's widgets, built into the current GUI container.

    Args:
      server: the ViserServer; session: the session whose ``train`` it steers.
      guard(title, fn): wraps a callback so that a failure is a notification.
      push_lock: the page's lock around pushes to shared handles.
      notify(client, title, body, error=False): the page's notification.
      checkpoint_path: the Save / Load path field's initial value.
      train_configs: the NTS presets offered.
      period_s: least time between two status pushes.
    """

    def __init__(self, server: Any, session: Session, guard: Callable, push_lock: Any,
                 notify: Callable, checkpoint_path: str, train_configs: tuple[str, ...],
                 period_s: float):
        self.server, self.session, self._push_lock = server, session, push_lock
        self._notify, self._period = notify, period_s
        self._last = 0.0
        self._timer: threading.Timer | None = None
        self._tick_timer: threading.Timer | None = None
        self._closed = False
        gui, g = server.gui, guard
        self.train_agent_dd = gui.add_dropdown("Agent", list(TRAIN_AGENTS),
                                               initial_value=TRAIN_AGENTS[0])
        self.config_dd = gui.add_dropdown(
            "Config", list(train_configs), initial_value=train_configs[0]
        )
        # the presets are NTS's; ANS trains its one recipe
        self.train_agent_dd.on_update(g("Agent", lambda e: setattr(
            self.config_dd, "disabled", self.train_agent_dd.value != "NTS")))
        self.train_start = gui.add_button("Start training")
        self.train_start.on_click(g("Training", lambda e: self._on_start()))
        self.train_pause = gui.add_button("Pause training", disabled=True)
        self.train_pause.on_click(g("Training", lambda e: self.session.train.pause()))
        self.train_resume = gui.add_button("Resume training", disabled=True)
        self.train_resume.on_click(g("Training", lambda e: self.session.train.resume()))
        self.train_stop = gui.add_button("Stop training", disabled=True)
        self.train_stop.on_click(g("Training", self._on_stop))
        self.train_bar = gui.add_progress_bar(0.0)
        self.train_md = gui.add_markdown("Training: idle")
        self._loss_fig = render.keep_legend_inside(render.curve_figure({}, "loss", "loss"))
        self._cov_fig = render.ratio_axis(render.keep_legend_inside(
            render.curve_figure({}, TRAIN_COVERAGE_TITLE, "ratio")))
        self.loss_plot = gui.add_plotly(self._loss_fig, aspect=1.8)
        self.train_cov_plot = gui.add_plotly(self._cov_fig, aspect=1.8)
        with gui.add_folder("Checkpoint"):
            self.ckpt_text = gui.add_text("Path", initial_value=checkpoint_path)
            self.save_btn = gui.add_button("Save checkpoint")
            self.save_btn.on_click(g("Save checkpoint", self._on_save))
            self.load_btn = gui.add_button("Load checkpoint")
            self.load_btn.on_click(g("Load checkpoint", self._on_load))

    # -- callbacks ---------------------------------------------------------------------------
    def _on_start(self) -> None:
        agent = self.train_agent_dd.value.lower()
        config = self.config_dd.value if agent == "nts" else None
        self.session.train.start(config, agent=agent)

    def _on_stop(self, event: Any) -> None:
        # Stopping may wait for the trainer's next pause point: do not block the click handler.
        if not self.session.train.active:
            raise SessionError("training is not running")
        threading.Thread(
            target=self._stop, args=(getattr(event, "client", None),), daemon=True
        ).start()

    def _stop(self, client: Any) -> None:
        try:
            self.session.train.stop()
        except SessionError as e:
            self._notify(client, "Stop training", str(e), error=True)

    def _on_save(self, event: Any) -> None:
        path = self.session.save(self.ckpt_text.value)
        self._notify(getattr(event, "client", None), "Checkpoint saved", str(path))

    def _on_load(self, event: Any) -> None:
        self.session.load(self.ckpt_text.value)
        self._notify(getattr(event, "client", None), "Checkpoint loaded",
                     f"acting with {self.ckpt_text.value}")

    # -- pushing -----------------------------------------------------------------------------
    def refresh(self, force: bool = False) -> None:
        """Push the training status (throttled: a timer sends the latest once the period has
        passed)."""
        now = time.monotonic()
        if not force and now - self._last < self._period:
            if self._timer is None or not self._timer.is_alive():
                self._timer = threading.Timer(self._period, self.refresh,
                                              kwargs={"force": True})
                self._timer.daemon = True
                self._timer.start()
            return
        if self._closed:
            return
        self._last = now
        st = self.session.train.status()
        state = st["state"]
        with self._push_lock, self.server.atomic():
            if self._closed:
                return
            active = state in ("running", "paused")
            self.train_start.disabled = active
            self.train_pause.disabled = state != "running"
            self.train_resume.disabled = state != "paused"
            self.train_stop.disabled = not active
            self.train_bar.value = float(np.clip(100 * st["progress"], 0, 100))
            self.train_bar.animated = state == "running"
            lines = training_lines(st)
            shown = {k: v for k, v in st["metrics"].items() if isinstance(v, float)}
            if shown:
                lines.append(" · ".join(f"{text(k)} {v:.4g}"
                                        for k, v in list(shown.items())[:6]))
            if st["error"]:
                lines.append(f"error: {text(st['error'])}")
            self.train_md.content = "  \n".join(lines)
            history = st["history"]
            if history:
                self.loss_plot.figure = render.curve_figure(
                    training_series(history, "loss"), "loss", "loss", fig=self._loss_fig
                )
                self.train_cov_plot.figure = render.curve_figure(
                    training_series(history, "coverage_ratio"), TRAIN_COVERAGE_TITLE, "ratio",
                    fig=self._cov_fig,
                )
        if st["phase"] == "compiling":  # no record comes for minutes: the elapsed time ticks
            self._tick()

    def _tick(self) -> None:
        t = self._tick_timer
        if self._closed or (t is not None and t.is_alive() and t is not threading.current_thread()):
            return  # one tick pending already (the tick itself schedules the next)
        self._tick_timer = threading.Timer(TRAIN_TICK_S, self.refresh, kwargs={"force": True})
        self._tick_timer.daemon = True
        self._tick_timer.start()

    def close(self) -> None:
        """Stop pushing; the pending timers are cancelled."""
        with self._push_lock:
            self._closed = True
        for t in (self._timer, self._tick_timer):
            if t is not None:
                t.cancel()


def training_series(history: list[dict], word: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Curves of every numeric metric whose name contains ``word`` (x = updates, else the
    record index); ``loss`` first, at most 5. Each plot asks for one word, so each axis holds
    one unit (``coverage_ratio`` and ``coverage_m2`` never share one)."""
    keys: list[str] = []
    for rec in history:
        keys += [k for k, v in rec.items() if word in k and isinstance(v, float) and k not in keys]
    if "loss" in keys:
        keys = ["loss"] + [k for k in keys if k != "loss"][:4]
    out = {}
    for k in keys[:5]:
        xs, ys = [], []
        for i, rec in enumerate(history):
            v = rec.get(k)
            if isinstance(v, (int, float)) and np.isfinite(v):
                xs.append(
                    rec.get("updates", i) if isinstance(rec.get("updates"), (int, float)) else i
                )
                ys.append(v)
        out[k] = (np.asarray(xs), np.asarray(ys))
    return out


def training_lines(st: dict) -> list[str]:
    """The status text from `Training.status()`: while the first update has not finished,
    "compiling (first time only)" with the time since the start."""
    # NTS runs name their preset, ANS runs the agent (it has one recipe)
    label = "ans" if st.get("agent") == "ans" else st["config"]
    config = f" ({text(label)})" if label else ""
    if st.get("phase") == "compiling":
        lines = [f"Training: **compiling (first time only)**{config} · {st['elapsed_s']:.0f} s"]
        lines.append(
            "*XLA compiles the training update once per machine (kept in the compilation "
            "cache, so later runs start at once)"
            + ("; first the warm start collects its frontier demonstrations*"
               if st.get("demonstrations") else "*")
        )
        return lines
    lines = [f"Training: **{text(st['state'])}**{config}"]
    if st["updates"] or st["env_steps"]:
        lines.append(f"{st['updates']} updates · {st['env_steps']} env steps · "
                     f"{st['elapsed_s']:.0f} s")
    return lines
