"""Agents on the same episodes: summary rows, one table, and paired comparisons.

A paired comparison of A and B takes the per-episode differences d_i = A_i - B_i over the same
scenes and seeds; its standard error is std(d, ddof=1) / sqrt(n). A is *ahead* of B when the
mean difference exceeds two paired standard errors, *behind* when it is below minus two, and
*level* otherwise. ``headroom`` = 1 - B's mean coverage: no agent can lead B by more.
"""

from __future__ import annotations

from typing import Any

import numpy as np

# (key in an episode record, column title, digits)
METRICS = (
    ("coverage_ratio", "coverage @1000", 3),
    ("coverage_ratio_500", "coverage @500", 3),
    ("auc_ratio", "auc_ratio", 3),
)
EXTRA = (
    ("obstacle_iou", "obstacle IoU", 3),
    ("explored_iou", "explored IoU", 3),
    ("pose_error_m", "pose error (m)", 2),
    ("sensor_pose_error_m", "robot pose error (m)", 2),
    ("odometry_pose_error_m", "odometry error (m)", 2),
    ("tree_depth", "tree depth", 1),
)
AHEAD_SE = 2.0  # "ahead" means by more than this many paired standard errors


def _values(result: dict, key: str) -> np.ndarray | None:
    vals = [e[key] for e in result["episodes"] if key in e]
    if len(vals) != len(result["episodes"]):
        return None
    return np.asarray(vals, np.float64)


def row(name: str, result: dict) -> dict[str, Any]:
    """An agent's summary: per metric its mean and standard error over the episodes."""
    out: dict[str, Any] = {"agent": name, "episodes": len(result["episodes"])}
    for key, _, _ in METRICS + EXTRA:
        v = _values(result, key)
        if v is None:
            continue
        se = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None
        out[key] = {"mean": round(float(v.mean()), 5),
                    "se": None if se is None else round(se, 5)}
    return out


def paired(name_a: str, a: dict, name_b: str, b: dict) -> dict[str, Any]:
    """The paired comparison of A and B per metric; ValueError unless they ran the same
    episodes (scenes and seeds)."""
    ea, eb = a["episodes"], b["episodes"]
    if [(e["scene"], e["seed"]) for e in ea] != [(e["scene"], e["seed"]) for e in eb]:
        raise ValueError(f"{name_a} and {name_b} did not run the same episodes")
    out: dict[str, Any] = {"a": name_a, "b": name_b, "episodes": len(ea)}
    for key, _, _ in METRICS:
        va, vb = _values(a, key), _values(b, key)
        if va is None or vb is None:
            continue
        d = va - vb
        se = float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else float("nan")
        mean = float(d.mean())
        verdict = ("ahead" if mean > AHEAD_SE * se else "behind" if mean < -AHEAD_SE * se
                   else "level")
        out[key] = {"a": round(float(va.mean()), 5), "b": round(float(vb.mean()), 5),
                    "diff": round(mean, 5), "se": round(se, 5), "verdict": verdict,
                    "a_better": int((d > 0).sum()), "b_better": int((d < 0).sum())}
    out["headroom"] = round(1.0 - float(_values(b, "coverage_ratio").mean()), 5)
    return out


def _cell(stat: dict | None, digits: int) -> str:
    if stat is None:
        return "-"
    se = stat["se"]
    return f"{stat['mean']:.{digits}f}" + ("" if se is None else f" ± {se:.{digits}f}")


def table(rows: list[dict], end_step: int = 1000) -> str:
    """A markdown table of `row`s: the columns every agent has, then those some have; under
    noise (rows with a ``pose_estimator``) the estimator each agent used after its name."""
    cols = [(k, f"coverage @{end_step}" if k == "coverage_ratio" else t, d) for k, t, d in METRICS]
    cols += [c for c in EXTRA if any(c[0] in r for r in rows)]
    estimators = any(r.get("pose_estimator") for r in rows)
    head = ["agent", *(["pose estimator"] if estimators else []), "episodes"]
    lines = ["| " + " | ".join(head + [t for _, t, _ in cols]) + " |",
             "|---" * (len(cols) + len(head)) + "|"]
    for r in rows:
        lead = [r["agent"], *([r.get("pose_estimator") or "-"] if estimators else []),
                str(r["episodes"])]
        cells = [_cell(r.get(k), d) for k, _, d in cols]
        lines.append("| " + " | ".join(lead + cells) + " |")
    return "\n".join(lines)


def describe(c: dict) -> str:
    """One line per metric: "A - B: +0.012 ± 0.004 (ahead)"."""
    parts = []
    for key, title, digits in METRICS:
        if key in c:
            m = c[key]
            parts.append(f"{title} {m['diff']:+.{digits}f} ± {m['se']:.{digits}f} "
                         f"({m['verdict']})")
    return f"{c['a']} - {c['b']} over {c['episodes']} episodes: " + ", ".join(parts)
