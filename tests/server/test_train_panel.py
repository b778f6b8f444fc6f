"""The Train tab's pure parts: the status text while the first update compiles, one unit per
plot, legends that stay in the plot, and a 0-1 axis for ratios from the start."""

from __future__ import annotations

from lab.server import render
from lab.server.render import keep_legend_inside, ratio_axis
from lab.server.train_panel import training_lines, training_series


def status(**kw) -> dict:
    base = {"state": "running", "phase": "running", "config": "small", "updates": 0,
            "env_steps": 0, "elapsed_s": 0.0, "demonstrations": False}
    return {**base, **kw}


def test_compiling_says_so_with_the_elapsed_time():
    lines = training_lines(status(phase="compiling", elapsed_s=37.4))
    assert lines[0] == "Training: **compiling (first time only)** (small) · 37 s"
    assert "compilation cache" in lines[1] and "demonstrations" not in lines[1]
    with_demos = training_lines(status(phase="compiling", elapsed_s=3, demonstrations=True))
    assert "frontier demonstrations" in with_demos[1]


def test_after_the_first_update_the_counts_show():
    lines = training_lines(status(updates=40, env_steps=200, elapsed_s=130.0))
    assert lines[0] == "Training: **running** (small)"
    assert lines[1] == "40 updates · 200 env steps · 130 s"
    assert "compiling" not in " ".join(training_lines(status(state="paused", phase="paused")))
    # an ANS run names the agent (it has no presets)
    assert training_lines(status(agent="ans", config=None))[0] == "Training: **running** (ans)"


def test_the_coverage_plot_holds_ratios_only():
    history = [{"kind": "episode", "updates": 10, "coverage_ratio": 0.5, "coverage_m2": 40.0},
               {"kind": "episode", "updates": 20, "coverage_ratio": 0.7, "coverage_m2": 60.0}]
    series = training_series(history, "coverage_ratio")
    assert list(series) == ["coverage_ratio"]
    assert list(series["coverage_ratio"][0]) == [10, 20]
    assert list(series["coverage_ratio"][1]) == [0.5, 0.7]
    loss = training_series([{"loss": 1.0, "value_loss": 0.5, "coverage_m2": 3.0}], "loss")
    assert list(loss) == ["loss", "value_loss"]


def test_legends_sit_inside_and_ratio_axes_span_zero_to_one():
    fig = keep_legend_inside(render.curve_figure({}, "loss", "loss"))
    assert 0 <= fig.layout.legend.x <= 1 and 0 <= fig.layout.legend.y <= 1
    empty = ratio_axis(render.curve_figure({}, "coverage", "ratio"))
    assert tuple(empty.layout.yaxis.range) == (0.0, 1.02)
