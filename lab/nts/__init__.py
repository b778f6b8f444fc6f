"""lab.nts: Neural Tree Search, MuZero whose hidden state also decodes into a map and a pose.

Built on `lab.agent` (model, search, MuZero loss terms, replay, learner, checkpoints) and
`lab.env` (the exploration task). Public API:

  make_agent(checkpoint=None, goals=10, seed=0, config=None, search=None) -> NTSAgent
      (None: lab/assets/checkpoints/nts{G}.ckpt; search: {"max_considered": 4, "stale_window":
       0, "planner_map": "predicted", ...} replaces the checkpoint's search and acting ones)
  NTSAgent.act(obs, info) -> Decision(action, weights [G*G], value, tree: TreeView,
      extras={"predicted_map": [2, M, M], "predicted_pose": [3], "stale_goals": [k] int,
              "obstacle_iou", "explored_iou", "pose_error_m", "heading_error_deg",
              "sensor_pose_error_m" (vs the truth, for reports: `lab.nts.slam_metrics`),
              "planner_obstacle": [H, W] bool (planner_map="predicted" only),
              "corrected_pose": [3] (under pose noise: the env's `step_goal(sensor_pose=)`)})
  NTSAgent.slam_summary() -> mean/std over episodes of those metrics
  NTSAgent.decode(node) -> {"map": [2, M, M], "pose": [3]};  set_params(params);
      save(path); load(path)  (CheckpointError, agent unchanged on failure)
  train(config="small"|"paper"|dict, out_dir, control=None, on_metrics=None, on_params=None,
        resume=False, goals=None, episodes=None) -> dict   # blocking
  make_config(name | dict | NTSConfig, **overrides) -> NTSConfig; PRESETS
  build_model(cfg) -> lab.agent.MuZeroModel (heads={"slam": SlamHead});
  nts_loss / make_nts_loss; preprocess(obs, info, cfg) -> [S, S, C] uint8
  pose_net (lab.nts.pose_net): the learned frame-to-frame pose estimator; collect(scenes,
      agent_factory) -> PoseData, train(data) -> params, learned_estimator(path=None) -> a
      factory for ExplorationEnv(pose_estimator=...) (None: lab/assets/checkpoints/pose_net.ckpt)
"""

from lab.nts.agent import NTSAgent, make_agent
from lab.nts.checkpoints import load_nts, save_nts, shipped_checkpoint
from lab.nts.config import PRESETS, ConfigError, NTSConfig, make_config
from lab.nts.loss import make_nts_loss, nts_loss
from lab.nts.model import SLAM, build_model
from lab.nts.preprocess import preprocess
from lab.nts.trainer import train

__all__ = [
    "PRESETS", "SLAM", "ConfigError", "NTSAgent", "NTSConfig", "build_model", "load_nts",
    "make_agent", "make_config", "make_nts_loss", "nts_loss", "preprocess", "save_nts",
    "shipped_checkpoint", "train",
]
