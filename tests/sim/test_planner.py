"""The planner reaches reachable goals, handles unreachable ones, and its cache is exact."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.scenes import generate
from lab.sim import Planner, Simulator, fmm_distance, footprint_offsets, short_term_goal
from lab.sim.planner import PlanStep


def test_footprint_is_the_exact_disk_dilation():
    offs = {tuple(o) for o in footprint_offsets(2.0)}
    assert (2, 0) in offs and (2, 1) in offs and (0, -2) in offs
    assert (2, 2) not in offs and (3, 0) not in offs


def _sample_goals(scene, rng, n):
    rows, cols = np.nonzero(scene.explorable)
    pick = rng.choice(len(rows), size=n, replace=False)
    return [scene.cell_to_world(rows[k], cols[k]) for k in pick]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [10_001, 10_004])
def test_reaches_every_sampled_reachable_goal_on_generated_scenes(seed):
    scene = generate(seed)
    rng = np.random.default_rng(seed)
    sim = Simulator(scene, frame_size=64)
    sim.reset(tuple(scene.start_poses[0]))
    for gx, gy in _sample_goals(scene, rng, 4):
        result = None
        for _ in range(8):  # a decision may give up a blocked plan; replanning continues
            result = sim.navigate((float(gx), float(gy)), None, 150, 10_000)
            if result.reason == "reached":
                break
        assert result is not None and result.reason == "reached", (seed, gx, gy, result.reason)
        x, y, _ = sim.sensor_pose
        assert math.hypot(x - result.goal_xy[0], y - result.goal_xy[1]) < 0.3
        # the snapped goal is the target itself: it is explorable, so reachable
        assert math.hypot(result.goal_xy[0] - gx, result.goal_xy[1] - gy) < 0.08


def test_unreachable_goal_goes_to_the_nearest_reachable_cell(closed_rooms):
    sim = Simulator(closed_rooms, frame_size=64)
    sim.reset((1.5, 1.5, 0.0))
    target = (4.8, 1.6)  # the other room, no door
    reasons = []
    for _ in range(12):
        res = sim.navigate(target, None, 25, 10_000)
        reasons.append(res.reason)
        if res.reason != "steps":
            break
    assert reasons[-1] in ("reached", "blocked", "unreachable", "stuck")
    x, _, _ = sim.true_pose
    assert 2.6 < x < 3.1  # at the separating wall (x = 3.1), as close as the robot fits


@pytest.mark.slow
@pytest.mark.parametrize("which", ["rooms", "generated"])
def test_cached_decisions_equal_fresh_replanning(rooms, monkeypatch, which):
    """Every step's decision equals a from-scratch full-grid FMM plan."""
    checked = []
    original = Planner.step

    def checking_step(self, x, y, heading):
        out: PlanStep = original(self, x, y, heading)
        fresh = fmm_distance(self.traversible, self.goal)
        r, c = self.cell_of(x, y)
        ri, ci = int(math.floor(r)), int(math.floor(c))
        assert (fresh[ri, ci] < 1e6) == math.isfinite(out.distance)
        if math.isfinite(out.distance) and not out.reached:
            sr, sc, replan = short_term_goal(fresh, self.traversible, r, c)
            assert replan == out.replan
            if not replan:
                assert out.stg == pytest.approx(
                    (self.origin[0] + sc * self.res, self.origin[1] + sr * self.res)
                )
        checked.append(out)
        return out

    monkeypatch.setattr(Planner, "step", checking_step)
    if which == "rooms":
        scene, targets = rooms, [(5.5, 2.5), (0.4, 2.8), (4.0, 0.5), (1.0, 1.4)]
    else:
        scene = generate(10_002)
        targets = [tuple(map(float, g)) for g in _sample_goals(scene, np.random.default_rng(1), 3)]
    sim = Simulator(scene, frame_size=64)
    sim.reset(tuple(scene.start_poses[0]))
    for target in targets:
        sim.navigate(target, None, 60, 10_000)
    assert len(checked) > 100
    assert sim.planner.recomputes < len(checked)  # the cache did skip work


def test_a_pose_outside_the_grid_does_not_crash(rooms):
    p = Planner(rooms.shape, rooms.origin, rooms.resolution)
    p.add_visited(np.array([[30, 30]]))
    p.set_goal((30, 100))
    for x, y in [(-1.0, -1.0), (100.0, 1.0), (1.5, 1.5)]:
        out = p.step(x, y, 0.0)
        assert out.action in (-1, 0, 1, 2)


def test_unforce_lets_a_collision_mark_beat_an_earlier_visit():
    p = Planner((20, 20), (0.0, 0.0), 0.05)
    p.add_visited(np.array([[10, 10], [10, 11], [5, 5]]))
    p.add_collisions(np.array([[10, 10], [10, 11]]))
    p.set_goal((10, 15))
    before = p.distance(0.4 * 0.05, 10.5 * 0.05)
    assert p.traversible[10, 10] and p.traversible[10, 11]  # the visit overrides the mark
    p.unforce(np.array([[10, 10], [10, 11], [5, 5], [-1, 3], [40, 40]]))  # off-grid: ignored
    assert not p.traversible[10, 10] and not p.traversible[10, 11]
    assert p.traversible[5, 5] and not p.forced[5, 5]  # unmarked: stays free
    fresh = Planner((20, 20), (0.0, 0.0), 0.05)
    fresh.add_collisions(np.array([[10, 10], [10, 11]]))
    fresh.set_goal((10, 15))
    after = p.distance(0.4 * 0.05, 10.5 * 0.05)
    assert after == pytest.approx(fresh.distance(0.4 * 0.05, 10.5 * 0.05)) and after > before


@pytest.mark.slow
def test_a_robot_pinned_beside_its_own_path_gets_free():
    """val-16, seed 16: the goals the shipped NTS-10 chose drive the robot against a wall
    beside cells its centre visited earlier; the visits kept those cells traversible, so
    every later decision planned the same forward step and the robot stayed pinned for the
    rest of the episode (103 "stuck" decisions at one pose)."""
    from lab.env.exploration import ExplorationEnv
    from lab.scenes import split_scene

    env = ExplorationEnv(max_steps=1000, frame_size=128)
    _, info = env.reset(seed=16, options={"scene": split_scene("val", 16)})
    for goal in (15, 35, 56, 34, 18, 57, 68, 74, 74, 63, 42, 62, 62, 74, 74, 74, 91, 74, 85,
                 11, 31, 8, 74, 94, 85, 84, 7, 8, 18):
        *_, info = env.step(goal)
    assert info["end_reason"] == "stuck"
    pinned = env.sim.true_pose
    poses = []
    for goal in (7, 15, 17, 8, 18):  # what the agent chose next, over and over
        *_, info = env.step(goal)
        poses.append(env.sim.true_pose)
    env.close()
    moved = max(math.hypot(p[0] - pinned[0], p[1] - pinned[1]) for p in poses)
    assert moved > 1.0, moved
