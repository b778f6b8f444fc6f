"""Supervised warm start of the SLAM head (and optionally the policy prior) on baseline rollouts.

The lab's departure from the paper (which learns the SLAM head only inside NTS's own
self-play): frontier and random agents drive the simulator (~1000 steps/s) on `train`
scenes; at every decision the network input (`lab.nts.preprocess`) and the SLAM targets
(`lab.nts.targets`) are kept, then the representation + SLAM head are fitted with the SLAM
loss alone (`lab.nts.loss.slam_loss`, the same terms as in training). With
``policy_weight > 0`` the prediction head's policy also imitates the frontier agent's goal
cells (cross-entropy; random decisions carry no policy target).

  frames = collect_frames(cfg, episodes=8, seed=0)                  # -> SlamFrames
  params, log = warm_start_slam(params, cfg, frames=frames, steps=300)
  scores = evaluate_slam(params, cfg, val_frames)                    # obstacle IoU, pose error...
"""

from __future__ import annotations

import time
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from lab.nts.config import NTSConfig
from lab.nts.loss import slam_loss
from lab.nts.model import SLAM, build_model
from lab.nts.preprocess import preprocess
from lab.nts.slam_metrics import batch_metrics
from lab.nts.targets import SlamTargets

DRIVERS = ("frontier", "random")


class SlamFrames(NamedTuple):
    """Decision frames of baseline rollouts (N frames).

    obs [N, S, S, C] uint8 network inputs; map [N, R, R, 2] uint8 occupancy targets (0/255);
    pose [N, 4] float32 normalised true pose; side [N] float32 frame side (m);
    sensor_pose [N, 4] float32 the robot's own pose, normalised likewise (= pose without
    noise); action [N] int32 the goal cell chosen there, -1 where no policy target (random).
    """

    obs: np.ndarray
    map: np.ndarray
    pose: np.ndarray
    side: np.ndarray
    sensor_pose: np.ndarray
    action: np.ndarray

    def __len__(self) -> int:
        return int(self.obs.shape[0])


def collect_frames(cfg: NTSConfig, scenes: Any = "train", episodes: int = 4, seed: int = 0,
                   max_steps: int = 1000, drivers: tuple[str, ...] = DRIVERS,
                   noise: bool = False, pose_estimator: bool = False) -> SlamFrames:
    """Roll out ``episodes`` episodes per driver ("frontier", "random") on ``scenes``.

    Episode i of driver d uses env seed ``seed + i`` (so the drivers see the same scenes and
    start poses). Returns every decision frame (and the final one) of every episode.
    """
    from lab.baselines import FrontierAgent, RandomAgent
    from lab.env import ExplorationEnv

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    bad = sorted(set(drivers) - set(DRIVERS))
    if bad or not drivers:
        raise ValueError(f"drivers must be a non-empty subset of {DRIVERS}, got {drivers!r}")
    env = ExplorationEnv(scenes, goals=cfg.goals, frame_size=cfg.frame_size,
                         max_steps=max_steps, noise=noise, pose_estimator=pose_estimator)
    targets = SlamTargets(cfg.map_size)
    out: dict[str, list] = {k: [] for k in SlamFrames._fields}

    def keep(obs, info, action):
        m8, pose = targets(info, info["grid_origin"], info["resolution"])
        x0, y0, side = (float(v) for v in info["map_frame"])
        sx, sy, sth = (float(v) for v in obs["pose"])
        out["obs"].append(preprocess(obs, info, cfg))
        out["map"].append(m8)
        out["pose"].append(pose)
        out["side"].append(np.float32(side))
        out["sensor_pose"].append(np.array([(sx - x0) / side, (sy - y0) / side,
                                            np.sin(sth), np.cos(sth)], np.float32))
        out["action"].append(np.int32(action))

    try:
        for d, name in enumerate(drivers):
            for i in range(episodes):
                agent = (FrontierAgent(cfg.goals, seed=seed + i) if name == "frontier"
                         else RandomAgent(cfg.goals, seed=seed + i))
                obs, info = env.reset(seed=seed + i)
                agent.reset(obs, info, seed=seed + 1000 * d + i)
                while True:
                    action = agent.act(obs, info).action
                    keep(obs, info, action if name == "frontier" else -1)
                    obs, _, term, trunc, info = env.step(action)
                    if term or trunc:
                        keep(obs, info, -1)
                        break
    finally:
        env.close()
    return SlamFrames(*(np.stack(out[k]) for k in SlamFrames._fields))


def _slam_objective(model, cfg: NTSConfig, policy_weight: float):
    """loss(params, obs, map8, pose, side, action) -> (loss, metrics) over a batch."""

    def loss_fn(params, obs, map8, pose_t, side, action):
        hidden = model.represent(params, obs)
        head = model.apply_head(params, SLAM, hidden)
        map_t = map8.astype(jnp.float32) / 255.0
        map_l, pose_l = slam_loss(head, map_t, pose_t, side, cfg)
        loss = jnp.mean(cfg.map_weight * map_l + cfg.pose_weight * pose_l)
        metrics = batch_metrics(head[0], head[1], map_t, pose_t, side)
        metrics.update(map_loss=jnp.mean(map_l), pose_loss=jnp.mean(pose_l))
        if policy_weight > 0.0:
            logits, _ = model.predict(params, hidden)
            has = action >= 0
            ce = -jnp.take_along_axis(jax.nn.log_softmax(logits), jnp.maximum(action, 0)[:, None],
                                      axis=-1)[:, 0]
            pol = jnp.sum(jnp.where(has, ce, 0.0)) / jnp.maximum(jnp.sum(has), 1)
            loss = loss + policy_weight * pol
            metrics["policy_loss"] = pol
        metrics["loss"] = loss
        return loss, metrics

    return loss_fn


def warm_start_slam(params: Any, cfg: NTSConfig, frames: SlamFrames | None = None, *,
                    steps: int | None = None, seconds: float | None = None, batch: int = 32,
                    learning_rate: float = 1e-3, policy_weight: float = 0.0, seed: int = 0,
                    episodes: int = 4, scenes: Any = "train", noise: bool = False,
                    log_every: int = 50) -> tuple[Any, list[dict]]:
    """Fit the representation + SLAM head (+ the policy prior) on baseline frames.

    Args:
      params: the NTS model's parameters (`build_model(cfg)`); returned updated, the input
        is not modified. Only parameters with a gradient move (dynamics, value and reward
        heads keep theirs).
      frames: the training frames; None: `collect_frames(cfg, scenes, episodes, seed, noise=...)`.
      steps / seconds: stop after that many updates / that much wall time (at least one).
      batch: frames per update (drawn uniformly, with the explicit ``seed``).
      policy_weight: weight of the frontier-imitation cross-entropy (0: off).
    Returns:
      (params, log): log has one dict per ``log_every`` updates (step, time_s, loss,
      map_loss, pose_loss, obstacle_iou, explored_iou, pose_error_m on that batch).
    """
    if steps is None and seconds is None:
        raise ValueError("give steps or seconds (or both)")
    if (steps is not None and steps < 1) or (seconds is not None and seconds <= 0):
        raise ValueError(f"steps must be >= 1 and seconds > 0, got {steps!r}, {seconds!r}")
    if batch < 1:
        raise ValueError(f"batch must be >= 1, got {batch}")
    if frames is None:
        frames = collect_frames(cfg, scenes, episodes, seed, noise=noise)
    if len(frames) == 0:
        raise ValueError("no frames to fit")
    model = build_model(cfg)
    opt = optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(learning_rate))
    opt_state = opt.init(params)
    grad_fn = jax.value_and_grad(_slam_objective(model, cfg, policy_weight), has_aux=True)

    @jax.jit
    def update(p, s, *data):
        (_, m), g = grad_fn(p, *data)
        u, s = opt.update(g, s, p)
        return optax.apply_updates(p, u), s, m

    rng = np.random.default_rng(seed)
    log: list[dict] = []
    t0 = time.perf_counter()
    step = 0
    while True:
        idx = rng.integers(0, len(frames), batch)
        data = (frames.obs[idx], frames.map[idx], frames.pose[idx], frames.side[idx],
                frames.action[idx])
        params, opt_state, m = update(params, opt_state, *data)
        step += 1
        done = ((steps is not None and step >= steps)
                or (seconds is not None and time.perf_counter() - t0 >= seconds))
        if step % log_every == 0 or done:
            log.append({"step": step, "time_s": time.perf_counter() - t0,
                        **{k: float(v) for k, v in m.items()}})
        if done:
            return params, log


def evaluate_slam(params: Any, cfg: NTSConfig, frames: SlamFrames, batch: int = 64) -> dict:
    """The SLAM metrics of the root decoding over ``frames`` (pooled IoUs, mean errors), with
    the sensor pose's error beside the head's."""
    model = build_model(cfg)

    @jax.jit
    def decode(p, obs):
        return model.apply_head(p, SLAM, model.represent(p, obs))

    inter = np.zeros(2)
    union = np.zeros(2)
    head_err, sensor_err = [], []
    for s in range(0, len(frames), batch):
        sl = slice(s, s + batch)
        map_logits, pose, _ = decode(params, frames.obs[sl])
        pred = np.asarray(map_logits) > 0.0
        true = frames.map[sl] > 127
        seen = true[..., 1]
        for c, (a, b) in enumerate([(pred[..., 0] & seen, true[..., 0]),
                                    (pred[..., 1], true[..., 1])]):
            inter[c] += np.count_nonzero(a & b)
            union[c] += np.count_nonzero(a | b)
        side = frames.side[sl]
        head_err.append(np.linalg.norm(np.asarray(pose)[:, :2] - frames.pose[sl, :2], axis=-1) * side)
        sensor_err.append(np.linalg.norm(frames.sensor_pose[sl, :2] - frames.pose[sl, :2],
                                         axis=-1) * side)
    iou = np.where(union > 0, inter / np.maximum(union, 1), 1.0)
    head, sensor = np.concatenate(head_err), np.concatenate(sensor_err)
    return {"frames": len(frames), "obstacle_iou": float(iou[0]), "explored_iou": float(iou[1]),
            "pose_error_m": float(head.mean()), "pose_error_m_p90": float(np.quantile(head, 0.9)),
            "sensor_pose_error_m": float(sensor.mean())}
