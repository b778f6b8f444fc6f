"""Coverage-curve plot of an evaluation (matplotlib, written as PNG)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lab.sim.coverage import CURVE_EVERY


def plot_curves(results: dict[str, Any] | list[dict[str, Any]], path: str | Path) -> Path:
    """Coverage ratio against steps: each episode thin, the mean +- std band thick.

    Args:
      results: one `evaluate` result or several (one colour per agent).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = results if isinstance(results, list) else [results]
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    for k, res in enumerate(runs):
        color = f"C{k}"
        eps = res["episodes"]
        n = min(len(e["curve"]) for e in eps)
        if n == 0:
            continue
        steps = CURVE_EVERY * np.arange(1, n + 1)
        ratio = np.array([np.asarray(e["curve"][:n]) / e["explorable_m2"] for e in eps])
        for r in ratio:
            ax.plot(steps, r, color=color, alpha=0.25, lw=0.8)
        mean, std = ratio.mean(0), ratio.std(0)
        ax.fill_between(steps, mean - std, mean + std, color=color, alpha=0.15)
        ax.plot(
            steps,
            mean,
            color=color,
            lw=2.2,
            label=f"{res['agent']} (mean {res['mean_coverage_ratio']:.3f}, n={len(eps)})",
        )
    ax.set_xlabel("low-level steps")
    ax.set_ylabel("coverage ratio")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
