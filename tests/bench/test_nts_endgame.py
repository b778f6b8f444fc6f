"""benchmarks/nts_endgame.py: what is left unseen, and where the last decision looked."""

import json
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCH))


def test_endgame_reports_the_unseen_regions_and_the_goals_they_span(tmp_path):
    import nts_endgame

    out = tmp_path / "e.json"
    assert nts_endgame.main(["--scene", "val-3", "--seed", "3", "--agent", "random",
                             "--max-steps", "120", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["scene"] == "val-3" and 0 < r["coverage_ratio"] < 1
    # 120 steps leave most of a room unseen: its regions, largest first, add up to the total
    assert r["regions_m2"] == sorted(r["regions_m2"], reverse=True)
    assert 0 < r["regions_m2"][0] <= r["missing_m2"]
    assert r["largest_region_goals"] and all(0 <= g < 100 for g in r["largest_region_goals"])
    assert len(r["reachable"]) == len(r["largest_region_goals"]) == len(r["last_weights"])
    assert len(r["last_goals"]) == min(15, r["decisions"])
    cut = r["largest_region_cut_off"]
    assert set(cut) == {"robot_map", "true_obstacles_only"} and all(0 <= v <= 1 for v in cut.values())


def test_endgame_reads_the_nts_search_at_the_last_decision(tmp_path):
    import nts_endgame

    r = nts_endgame.endgame("val-3", 3, "nts", max_steps=60)
    kids = r["last_root_children"]
    assert r["last_choice"] in kids  # the chosen goal was searched
    assert all(set(v) == {"prior", "q", "visits"} and v["visits"] > 0 for v in kids.values())
    assert set(kids) <= {*r["largest_region_goals"], r["last_choice"]}


def test_cut_off_tells_misplaced_wall_points_from_true_walls():
    from types import SimpleNamespace

    import numpy as np
    import nts_endgame

    from lab.sim import Planner

    H, W = 30, 60
    solid = np.zeros((H, W), bool)
    solid[:, 30] = True
    solid[10:20, 30] = False  # a 0.5 m door
    obstacle = solid.copy()
    obstacle[10:20, 31] = True  # wall points mapped beside the wall, across the door
    planner = Planner((H, W), (0.0, 0.0), 0.05)
    planner.add_obstacles(np.argwhere(obstacle))
    visited = np.zeros((H, W), bool)
    visited[15, 5:15] = True
    planner.add_visited(np.argwhere(visited))
    region = np.zeros((H, W), bool)
    region[5:25, 45:55] = True  # unseen, beyond the door
    sim = SimpleNamespace(scene=SimpleNamespace(shape=(H, W), origin=(0.0, 0.0)), res=0.05,
                          mapper=SimpleNamespace(obstacle=obstacle), solid=solid,
                          planner=planner, visited=visited)
    assert nts_endgame.cut_off(sim, region) == {"robot_map": 1.0, "true_obstacles_only": 0.0}
