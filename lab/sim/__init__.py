"""The exploration simulator's pure core: motion, camera, mapping, coverage, planning, frontiers.

Everything works on arrays in the scene frame (``lab.scenes.scene``'s convention); the
Gymnasium shell is `lab.env.ExplorationEnv`.
"""

from lab.sim.camera import FOV_DEG, FRAME_SIZES, Camera, is_mesh_scene
from lab.sim.coverage import CELL_AREA, CURVE_EVERY, REWARD_SCALE, coverage_m2, coverage_ratio
from lab.sim.fmm import BIG, fmm_distance, short_term_goal
from lab.sim.framematch import FrameMatcher
from lab.sim.frontier import frontier_cells, frontier_regions
from lab.sim.mapframe import MapFrame
from lab.sim.mapping import DU_SCALE, VISION_RANGE_M, Mapper, integrate_depth
from lab.sim.motion import (
    FORWARD,
    FORWARD_STEP,
    TURN_ANGLE,
    TURN_LEFT,
    TURN_RIGHT,
    apply_motion,
    disk_clear,
    wrap_angle,
)
from lab.sim.noise import NoiseModel
from lab.sim.planner import Planner, PlanStep, footprint_offsets, nearest_in
from lab.sim.raycast import MAX_DEPTH, raycast_heightfield
from lab.sim.scanmatch import ScanMatcher
from lab.sim.simulator import NavResult, PoseEstimator, Simulator

__all__ = [
    "BIG",
    "CELL_AREA",
    "CURVE_EVERY",
    "DU_SCALE",
    "FORWARD",
    "FORWARD_STEP",
    "FOV_DEG",
    "FRAME_SIZES",
    "MAX_DEPTH",
    "REWARD_SCALE",
    "TURN_ANGLE",
    "TURN_LEFT",
    "TURN_RIGHT",
    "VISION_RANGE_M",
    "Camera",
    "FrameMatcher",
    "MapFrame",
    "Mapper",
    "NavResult",
    "NoiseModel",
    "PlanStep",
    "Planner",
    "PoseEstimator",
    "ScanMatcher",
    "Simulator",
    "apply_motion",
    "coverage_m2",
    "coverage_ratio",
    "disk_clear",
    "fmm_distance",
    "footprint_offsets",
    "frontier_cells",
    "frontier_regions",
    "integrate_depth",
    "is_mesh_scene",
    "nearest_in",
    "raycast_heightfield",
    "short_term_goal",
    "wrap_angle",
]
