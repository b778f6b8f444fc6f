"""`NTSAgent`: the ExplorationAgent that picks goal cells by mctx search in the NTS model.

Each `act` preprocesses the observation (`lab.nts.preprocess`), masks the goal cells the
robot cannot reach (``info["valid_goals"]``) at the root, searches, and returns a `Decision`
whose extras carry the tree's depth (``tree_depth``, `lab.agent.tree_depth`) and
``simulations``, and the SLAM head's decoding of the root: the predicted map ``[2, M, M]``
(obstacle, explored probabilities over the env's square map frame, the frame of
``obs["map"]``) and pose ``[3]`` (x, y, heading in the scene frame). `decode(node)` does the
same for any node of the last search tree. With ``planner_map="predicted"`` the extras also
carry ``planner_obstacle``: the predicted obstacles on the scene grid, for the env's planner.

The utility prior (``utility_prior``, 1 by default): before the search, the root's prior
logits get ``w * log(1 + utility)`` of every goal cell, the utility frontier's score of the
cell on the robot's own map (`lab.sim.goal_utility`); the tree below keeps the model's priors.

Pose correction (ANS's pose estimator's role): when the env's pose sensor is noisy
(``info["pose_noise"]``) and the env runs no pose estimator of its own, the extras carry
``corrected_pose``: the sensor pose moved towards the SLAM head's root pose
by at most `MAX_CORRECTION_M` / `MAX_CORRECTION_RAD` per decision (a residual on the
odometry, so one bad decoding cannot throw the map away), and the env (``step_goal(...,
sensor_pose=...)``, as `lab.evaluation.evaluate` does) continues its odometry, hence the
robot's own map, from it. Without noise the sensor pose is exact and is left alone. (`lab eval
--noise` gives NTS agents the learned frame-to-frame estimator in the env, so no correction
arises there; its `--pose-estimator none` keeps the raw odometry and passes none on.)
When the info has the ground truth, the extras also carry the root decoding's metrics
(`lab.nts.slam_metrics.frame_metrics`) beside the sensor pose's error.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import jax
import numpy as np

from lab.agent import CheckpointError, tree_depth, tree_view
from lab.env.agent import Decision
from lab.nts.checkpoints import check_params, load_nts, save_nts, shipped_checkpoint
from lab.nts.config import SEARCH_FIELDS, ConfigError, NTSConfig, make_config, with_search
from lab.nts.model import SLAM, build_model, init_params
from lab.nts.preprocess import preprocess
from lab.nts.slam_metrics import frame_metrics
from lab.nts.targets import SlamTargets, decode_pose
from lab.sim.goal_utility import LAMBDA, goal_log_utility

# Acting settings a checkpoint can be evaluated with (`make_agent(search=...)`, `lab eval
# --set search.X=...`), beside the config's own search fields.
ACTING_FIELDS = ("temperature", "planner_map", "stale_window", "utility_prior")
# "sensor": the env plans on the robot's own map; "predicted": on the SLAM head's (the paper's).
PLANNER_MAPS = ("sensor", "predicted")
# Per decision (~25 steps), ANS-noise odometry drifts by a few cm and ~2 deg; a larger jump
# is more likely a decoding error than drift, so a correction is clipped to these.
MAX_CORRECTION_M = 0.25
MAX_CORRECTION_RAD = float(np.radians(5.0))


def bounded_correction(sensor: np.ndarray, estimate: np.ndarray,
                       max_m: float = MAX_CORRECTION_M,
                       max_rad: float = MAX_CORRECTION_RAD) -> np.ndarray:
    """``sensor`` (x, y, heading) moved towards ``estimate`` by at most ``max_m`` metres and
    ``max_rad`` radians -> ``[3] float32``."""
    s, e = np.asarray(sensor, np.float64), np.asarray(estimate, np.float64)
    d = e[:2] - s[:2]
    n = float(np.hypot(*d))
    if n > max_m:
        d *= max_m / n
    dth = float(np.clip((e[2] - s[2] + np.pi) % (2 * np.pi) - np.pi, -max_rad, max_rad))
    th = (s[2] + dth + np.pi) % (2 * np.pi) - np.pi
    return np.array([s[0] + d[0], s[1] + d[1], th], np.float32)


class NTSAgent:
    """Neural Tree Search over the G x G goal cells.

    Args:
      cfg: the NTS config (model, search) the params belong to.
      params: haiku parameters of `build_model(cfg)`.
      planner_map: "sensor" (the env plans on the robot's own map) or "predicted" (the
        decision carries the SLAM head's obstacle map for the planner, the paper's choice).
      temperature: search temperature (gumbel: noise scale; 0 = greedy, the default).
      seed: base seed of the search keys (re-seeded by `reset(seed=...)`).
      stale_window: goal cells chosen in the last N decisions that grew the robot's explored
        map by < 0.25 m^2 are masked at the root too (0 turns it off).
      utility_prior: w >= 0; the root's prior logits get ``w * log(1 + utility)`` of each goal
        cell (`lab.sim.goal_utility`, the utility frontier's score on the robot's own map), so
        the search starts from the prior times ``(1 + utility) ** w`` (0 turns it off; needs
        the planner's map, ``info["traversible"]``).
    """

    def __init__(self, cfg: NTSConfig, params: Any, planner_map: str = "sensor",
                 temperature: float = 0.0, seed: int = 0, stale_window: int = 4,
                 stale_gain_m2: float = 0.25, utility_prior: float = 1.0):
        if planner_map not in PLANNER_MAPS:
            raise ConfigError(f"planner_map must be one of {PLANNER_MAPS}, got {planner_map!r}")
        check_params(params, cfg)
        self.cfg = cfg
        self.goals = cfg.goals
        self.name = f"nts{cfg.goals}"
        self.planner_map = planner_map
        self.temperature = float(temperature)
        # Goal cells chosen in the last `stale_window` decisions that added less than
        # `stale_gain_m2` to the robot's own explored map are masked at the root too (0: off):
        # a greedy search on a weak model otherwise oscillates between two spent goals.
        self.stale_window = int(stale_window)
        self.stale_gain_m2 = float(stale_gain_m2)
        try:
            w = float(utility_prior)
        except (TypeError, ValueError):
            w = float("nan")
        if not (np.isfinite(w) and w >= 0):
            raise ConfigError(f"utility_prior must be a finite number >= 0, got {utility_prior!r}")
        self.utility_prior = w
        self._recent: list[tuple[int, bool]] = []  # (action, gained) of the last decisions
        self._last_action: int | None = None
        self._last_explored: float | None = None
        self.env_kwargs = {"frame_size": cfg.frame_size}  # what lab.evaluation builds the env with
        self._model = build_model(cfg)
        self._params = jax.device_put(params)
        self._decode_fn = jax.jit(lambda p, h: self._model.apply_head(p, SLAM, h))
        self._targets = SlamTargets(cfg.map_size)
        self._key = jax.random.PRNGKey(seed)
        self._tree = None
        self._frame = None
        self._map_size = None
        self.slam_log: list[dict] = []  # this episode, per decision: `frame_metrics`
        self.slam_episodes: list[dict] = []  # per finished episode: the means of slam_log

    # -- ExplorationAgent ----------------------------------------------------------------------
    def reset(self, obs: dict, info: dict, seed: int | None = None) -> None:
        if seed is not None:
            self._key = jax.random.PRNGKey(int(seed))
        self._tree = None
        self._recent, self._last_action, self._last_explored = [], None, None
        self._close_slam_episode()

    def _close_slam_episode(self) -> None:
        if self.slam_log:
            keys = self.slam_log[0].keys()
            self.slam_episodes.append(
                {k: float(np.mean([r[k] for r in self.slam_log])) for k in keys}
            )
        self.slam_log = []

    def slam_summary(self) -> dict:
        """Mean and std over episodes (so far, the current one included) of the per-episode
        mean map IoU and pose error (m) of the root decoding against the truth."""
        self._close_slam_episode()
        if not self.slam_episodes:
            return {}
        out = {"episodes": len(self.slam_episodes)}
        for k in self.slam_episodes[0]:
            vals = [e[k] for e in self.slam_episodes]
            out[f"mean_{k}"] = float(np.mean(vals))
            out[f"std_{k}"] = float(np.std(vals))
        return out

    def act(self, obs: dict, info: dict) -> Decision:
        cfg = self.cfg
        x = preprocess(obs, info, cfg)[None]  # [1, S, S, C]
        valid = np.asarray(info.get("valid_goals", np.ones(cfg.num_actions, bool)), bool)
        if valid.shape != (cfg.num_actions,):
            raise ValueError(f"info['valid_goals'] has shape {valid.shape}; this NTS agent "
                             f"has G={cfg.goals} ({cfg.num_actions} goal cells)")
        if not valid.any():  # nothing known reachable: let the search choose among all
            valid = np.ones_like(valid)
        stale = self._stale_goals(obs, info)
        if (valid & ~stale).any():
            valid = valid & ~stale
        self._key, key = jax.random.split(self._key)
        # greedy acting (evaluation) gets no Dirichlet root noise (muzero search; gumbel has none)
        noise = 0.0 if self.temperature == 0.0 else None
        # The map's information gain per goal: what the model's one-step foresight ranks
        # poorly and the robot's own map knows (docs/results.md, the hard split).
        bias = None
        if self.utility_prior > 0 and "traversible" in info:
            lu = goal_log_utility(obs, info, cfg.goals, LAMBDA)
            lu = np.where(np.isfinite(lu), lu, 0.0)
            bias = (self.utility_prior * lu)[None].astype(np.float32)
        out = self._model.plan(self._params, key, x, ~valid[None], temperature=self.temperature,
                               dirichlet_fraction=noise, prior_bias=bias)
        self._tree = out.tree
        self._frame = tuple(float(v) for v in info["map_frame"])
        self._map_size = int(np.asarray(obs["map"]).shape[-1])
        decoded = self.decode(0)
        action = int(np.asarray(out.action)[0])
        self._last_action = action
        extras: dict[str, Any] = {"predicted_map": decoded["map"],
                                  "predicted_pose": decoded["pose"],
                                  "stale_goals": np.flatnonzero(stale).astype(np.int64),
                                  "tree_depth": tree_depth(out.tree, 0),
                                  "simulations": int(cfg.num_simulations)}
        extras.update(self._slam_metrics(decoded, info))
        if bool(info.get("pose_noise", False)) and not info.get("pose_estimator", False):
            extras["corrected_pose"] = bounded_correction(np.asarray(obs["pose"]),
                                                          decoded["pose"])
        if self.planner_map == "predicted" and "grid_origin" in info:
            extras["planner_obstacle"] = self._grid_obstacles(decoded["map"][0], info)
        return Decision(
            action=action,
            weights=np.asarray(out.weights)[0].astype(np.float32),
            value=float(np.asarray(out.value)[0]),
            tree=tree_view(out.tree, 0),
            extras=extras,
        )

    def _stale_goals(self, obs: dict, info: dict) -> np.ndarray:
        """``[A] bool``: recent goals whose decision barely grew the robot's explored map."""
        stale = np.zeros(self.cfg.num_actions, bool)
        if self.stale_window <= 0:
            return stale
        obs_map = np.asarray(obs["map"])
        cell_m2 = (float(info["map_frame"][2]) / obs_map.shape[-1]) ** 2
        explored = float(np.count_nonzero(obs_map[1])) * cell_m2
        if self._last_action is not None and self._last_explored is not None:
            gained = explored - self._last_explored >= self.stale_gain_m2
            self._recent = (self._recent + [(self._last_action, gained)])[-self.stale_window:]
        self._last_explored = explored
        for a, gained in self._recent:
            if not gained:
                stale[a] = True
        return stale

    # -- decoding ------------------------------------------------------------------------------
    def decode(self, node: int) -> dict:
        """The SLAM head on node ``node`` of the last search tree.

        -> {"map": [2, M, M] float32 (obstacle, explored) probabilities over the map frame,
            "pose": [3] float32 (x, y, heading) in the scene frame}.
        """
        if self._tree is None:
            raise ValueError("no search tree yet: call act() first")
        n = int(self._tree.embeddings.shape[1])
        if isinstance(node, bool) or int(node) != node or not 0 <= int(node) < n:
            raise ValueError(f"node must be an integer in [0, {n}), got {node!r}")
        hidden = self._tree.embeddings[:, int(node)]  # [1, h, h, c]
        map_logits, pose, _ = self._decode_fn(self._params, hidden)
        probs = np.asarray(jax.nn.sigmoid(map_logits[0]), np.float32)  # [R, R, 2]
        m = self._map_size
        if probs.shape[0] != m:
            probs = cv2.resize(probs, (m, m), interpolation=cv2.INTER_LINEAR)
        return {"map": np.ascontiguousarray(np.clip(probs, 0, 1).transpose(2, 0, 1)),
                "pose": decode_pose(np.asarray(pose[0]), self._frame)}

    def _slam_metrics(self, decoded: dict, info: dict) -> dict:
        """`frame_metrics` of the root decoding vs the truth, and the sensor pose's error
        (for reports only; nothing here feeds the decision)."""
        needed = ("gt_obstacle", "map_explored", "grid_origin", "resolution", "pose")
        if not all(k in info for k in needed):
            return {}
        truth, _ = self._targets(info, info["grid_origin"], info["resolution"])
        r = self.cfg.map_size
        pred = cv2.resize(decoded["map"].transpose(1, 2, 0), (r, r), interpolation=cv2.INTER_AREA)
        sensor = np.asarray(info["sensor_pose"]) if "sensor_pose" in info else None
        rec = frame_metrics(pred, truth.astype(np.float32) / 255.0, decoded["pose"],
                            np.asarray(info["pose"]), sensor)
        self.slam_log.append(rec)
        return rec

    def _grid_obstacles(self, obstacle_prob: np.ndarray, info: dict) -> np.ndarray:
        """Predicted obstacles ``[M, M]`` over the map frame -> ``[H, W] bool`` scene grid."""
        h, w = np.asarray(info["gt_obstacle"]).shape
        x0, y0, side = self._frame
        ox, oy = info["grid_origin"]
        res = float(info["resolution"])
        m = obstacle_prob.shape[0]
        cols = np.clip(((ox + (np.arange(w) + 0.5) * res - x0) / side * m).astype(np.int64),
                       0, m - 1)
        rows = np.clip(((oy + (np.arange(h) + 0.5) * res - y0) / side * m).astype(np.int64),
                       0, m - 1)
        return obstacle_prob[rows[:, None], cols[None, :]] > 0.5

    # -- parameters and checkpoints -------------------------------------------------------------
    @property
    def params(self) -> Any:
        return self._params

    def set_params(self, params: Any) -> None:
        """Swap in new parameters of the same model (CheckpointError if they do not fit)."""
        check_params(params, self.cfg)
        self._params = jax.device_put(params)

    def save(self, path: str | Path) -> Path:
        return save_nts(path, self._params, self.cfg, counters={"kind": "agent"})

    def load(self, path: str | Path) -> None:
        """Load a checkpoint of the same G; the agent is unchanged if anything fails."""
        cfg, params, _, _ = load_nts(path)
        if cfg.goals != self.goals:
            raise CheckpointError(f"checkpoint {path} is for G={cfg.goals} goal cells; this "
                                  f"agent uses G={self.goals}")
        if cfg != self.cfg:
            model = build_model(cfg)
            self._model = model
            self._decode_fn = jax.jit(lambda p, h: model.apply_head(p, SLAM, h))
            self._targets = SlamTargets(cfg.map_size)
            self.cfg = cfg
            self.env_kwargs = {"frame_size": cfg.frame_size}
        self._params = jax.device_put(params)
        self._tree = None


def make_agent(checkpoint: str | Path | None = None, goals: int | None = 10, seed: int = 0,
               config: str | dict | None = None, search: dict | None = None) -> NTSAgent:
    """An NTS agent from ``checkpoint`` (None: the shipped ``lab/assets/checkpoints/nts{G}.ckpt``).

    ``goals``: G; with an explicit checkpoint it must match the file's G (None: the file's).
    ``config`` (no checkpoint only, for tests and fresh runs): build an untrained agent.
    ``search``: settings that replace the checkpoint's or config's search (`SEARCH_FIELDS`:
    policy, num_simulations, max_considered) and the acting ones (`ACTING_FIELDS`:
    temperature, planner_map, stale_window, utility_prior), e.g. ``{"max_considered": 4,
    "stale_window": 0}``.
    Raises CheckpointError (missing/corrupt/mismatched file) or ConfigError.
    """
    search = dict(search or {})
    acting = {k: search.pop(k) for k in ACTING_FIELDS if k in search}
    unknown = sorted(set(search) - set(SEARCH_FIELDS))
    if unknown:
        raise ConfigError(f"unknown search setting(s): {', '.join(unknown)}; choose from "
                          f"{', '.join(SEARCH_FIELDS + ACTING_FIELDS)}")
    if config is not None and checkpoint is None:
        cfg = with_search(make_config(config, goals=goals or 10), search)
        return NTSAgent(cfg, init_params(build_model(cfg), cfg, seed), seed=seed, **acting)
    path = Path(checkpoint) if checkpoint is not None else shipped_checkpoint(goals or 10)
    cfg, params, _, _ = load_nts(path)
    cfg = with_search(cfg, search)
    if checkpoint is not None and goals is not None and cfg.goals != goals:
        raise CheckpointError(f"checkpoint {path} is for G={cfg.goals} goal cells, not {goals}")
    return NTSAgent(cfg, params, seed=seed, **acting)
