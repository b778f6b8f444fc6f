"""The SLAM module's learned pose estimator: ANS's step-by-step odometry correction.

ANS learns its pose estimator on pairs of consecutive egocentric projections with the true
relative motion as the target. Here the network reads the frame-to-frame cost volume of
`lab.sim.framematch` (the current frame's points scored against the previous frame at
``K^3`` candidate motions around the odometry's reading, in units of the sensor's noise) and
regresses the sensor's error in those units; a plain MLP, trained by supervision on
simulator rollouts under ANS noise (`collect`, `train`). At run time the MLP runs in NumPy
(`readout`), one call per low-level step.

The checkpoint is `lab.agent`'s format with ``{"kind": "pose_net", ...}`` as its config;
the shipped one is ``lab/assets/checkpoints/pose_net.ckpt`` (`benchmarks/pose_net.py`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np
import optax

from lab.agent import CheckpointError, load_checkpoint, save_checkpoint
from lab.jit_init import jit_init
from lab.paths import CHECKPOINTS_DIR
from lab.sim.framematch import FEATURES, FrameMatcher, Readout
from lab.sim.noise import relative_motion

KIND = "pose_net"


def shipped_pose_net() -> Path:
    return CHECKPOINTS_DIR / "pose_net.ckpt"


@dataclasses.dataclass(frozen=True)
class PoseNetConfig:
    """Cost volume (size K, span in noise stds, the previous frame's point spread sigma in
    metres) and MLP widths."""

    size: int = 9
    span: float = 3.0
    hidden: tuple[int, ...] = (256, 256)
    sigma: float = 0.01

    def to_dict(self) -> dict:
        return {"size": self.size, "span": self.span, "hidden": list(self.hidden),
                "sigma": self.sigma}

    def matcher(self, readout: Readout | None) -> FrameMatcher:
        return FrameMatcher(readout=readout, size=self.size, span=self.span, sigma=self.sigma)

    @staticmethod
    def from_dict(d: dict) -> PoseNetConfig:
        try:
            cfg = PoseNetConfig(int(d["size"]), float(d["span"]),
                                tuple(int(h) for h in d["hidden"]), float(d["sigma"]))
        except (KeyError, TypeError, ValueError) as e:
            raise CheckpointError(f"pose net config is malformed: {e!r}") from None
        if not (2 <= cfg.size <= 15 and 0 < cfg.span <= 10 and 1 <= len(cfg.hidden) <= 4
                and all(1 <= h <= 2048 for h in cfg.hidden) and 0.002 <= cfg.sigma <= 0.2):
            raise CheckpointError(f"pose net config is out of range: {cfg}")
        return cfg


@dataclasses.dataclass
class PoseData:
    """Training pairs: ``volumes [N, K, K, K]``, ``features [N, F]``, ``targets [N, 3]``
    (the sensor's error negated, i.e. true minus read relative motion, as (turn, forward,
    left) in noise stds)."""

    volumes: np.ndarray
    features: np.ndarray
    targets: np.ndarray

    def __len__(self) -> int:
        return len(self.targets)

    def split(self, fraction: float) -> tuple[PoseData, PoseData]:
        k = round(len(self) * fraction)
        return (PoseData(self.volumes[:k], self.features[:k], self.targets[:k]),
                PoseData(self.volumes[k:], self.features[k:], self.targets[k:]))

    @staticmethod
    def concat(parts: Sequence[PoseData]) -> PoseData:
        return PoseData(np.concatenate([p.volumes for p in parts]),
                        np.concatenate([p.features for p in parts]),
                        np.concatenate([p.targets for p in parts]))


class _Recorder(FrameMatcher):
    """A FrameMatcher that keeps the guess and records each volume with its true target."""

    def __post_init__(self):
        super().__post_init__()
        self.sim = None
        self.rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._prev_true = None

    def update(self, depth, guess, prior_std):
        true = None if self.sim is None else self.sim.true_pose
        if prior_std is not None and self._prev is not None and self._prev_true is not None:
            read = relative_motion(self._prev, guess)
            actual = relative_motion(self._prev_true, true)
            sxy, sth = max(prior_std[0], 1e-4), max(prior_std[1], 1e-5)
            self._target = np.array([(actual[2] - read[2]) / sth, (actual[0] - read[0]) / sxy,
                                     (actual[1] - read[1]) / sxy])
        else:
            self._target = None
        pose = super().update(depth, guess, prior_std)
        self._prev_true = true
        return pose

    def record(self, volume, features, prior_std):
        if self._target is not None:
            self.rows.append((volume.astype(np.float32), features.astype(np.float32),
                              self._target.astype(np.float32)))


def collect(scenes: Sequence, agent_factory: Callable[[int], object], seed: int = 0,
            max_steps: int = 1000, cfg: PoseNetConfig = PoseNetConfig()) -> PoseData:
    """One noisy episode per scene driven by ``agent_factory(seed)`` (an ExplorationAgent);
    every matched low-level step becomes a training pair."""
    from lab.env import ExplorationEnv  # the env sits beside this module, not below lab.sim

    holder: list[_Recorder] = []

    def factory():
        r = _Recorder(readout=None, size=cfg.size, span=cfg.span, sigma=cfg.sigma)
        r.on_volume = r.record
        holder.append(r)
        return r

    env = ExplorationEnv(noise=True, pose_estimator=factory, max_steps=max_steps)
    parts = []
    seed = int(seed)
    for i, scene in enumerate(scenes):
        holder.clear()
        obs, info = env.reset(seed=seed + i, options={"scene": scene})
        rec = holder[-1]
        rec.sim, rec._prev_true = env.sim, env.sim.true_pose
        agent = agent_factory(seed + i)
        agent.reset(obs, info, seed=seed + i)
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(agent.act(obs, info).action)
            done = term or trunc
        if rec.rows:
            v, f, t = (np.stack(c) for c in zip(*rec.rows))
            parts.append(PoseData(v, f, t))
    env.close()
    if not parts:
        raise ValueError("no matched steps were collected")
    return PoseData.concat(parts)


def _standardise(xp, flat, features):
    """Per sample: the volume standardised (its shape, whatever the scene's texture), beside
    its mean and log spread (how much the frames overlap, how sharply) and the features."""
    mean = flat.mean(axis=1, keepdims=True)
    std = flat.std(axis=1, keepdims=True) + 1e-6
    return xp.concatenate([(flat - mean) / std, mean, xp.log(std), features], axis=1)


def _inputs(volumes: jnp.ndarray, features: jnp.ndarray) -> jnp.ndarray:
    return _standardise(jnp, volumes.reshape(volumes.shape[0], -1), features)


def _net(cfg: PoseNetConfig) -> hk.Transformed:
    def f(volumes, features):
        return hk.nets.MLP([*cfg.hidden, 3], name="pose_mlp")(_inputs(volumes, features))

    return hk.without_apply_rng(hk.transform(f))


def train(data: PoseData, cfg: PoseNetConfig = PoseNetConfig(), steps: int = 3000,
          batch: int = 256, learning_rate: float = 1e-3, seed: int = 0,
          log: Callable[[str], None] | None = None) -> dict:
    """Fit the MLP to `data` (mean squared error in noise stds) -> haiku params."""
    net = _net(cfg)
    rng = np.random.default_rng(seed)
    params = jit_init(net.init)(jax.random.PRNGKey(seed), jnp.asarray(data.volumes[:2]),
                                jnp.asarray(data.features[:2]))
    sched = optax.cosine_decay_schedule(learning_rate, steps)
    opt = optax.adam(sched)
    state = opt.init(params)
    targets = np.clip(data.targets, -cfg.span, cfg.span)

    @jax.jit
    def update(params, state, v, f, t):
        def loss(p):
            return jnp.mean((net.apply(p, v, f) - t) ** 2)

        value, grads = jax.value_and_grad(loss)(params)
        upd, state = opt.update(grads, state, params)
        return optax.apply_updates(params, upd), state, value

    t0 = time.perf_counter()
    for i in range(steps):
        idx = rng.integers(len(data), size=batch)
        params, state, value = update(params, state, data.volumes[idx], data.features[idx],
                                      targets[idx])
        if log is not None and (i % 500 == 0 or i == steps - 1):
            log(f"step {i}: loss {float(value):.4f} ({time.perf_counter() - t0:.0f} s)")
    return jax.device_get(params)


def predict(params: dict, cfg: PoseNetConfig, volumes: np.ndarray,
            features: np.ndarray) -> np.ndarray:
    """``[N, 3]`` corrections (noise stds) for a batch, in NumPy (the run-time path)."""
    h = _standardise(np, volumes.reshape(len(volumes), -1).astype(np.float64), features)
    layers = sorted((k for k in params if k.startswith("pose_mlp")),
                    key=lambda k: int(k.rsplit("_", 1)[1]))
    for j, k in enumerate(layers):
        h = h @ params[k]["w"] + params[k]["b"]
        if j < len(layers) - 1:
            h = np.maximum(h, 0.0)
    return h


def readout(params: dict, cfg: PoseNetConfig) -> Readout:
    """The learned readout for `FrameMatcher`."""
    p = jax.tree_util.tree_map(lambda x: np.asarray(x, np.float64), params)

    def r(volume: np.ndarray, features: np.ndarray) -> np.ndarray:
        return predict(p, cfg, volume[None], features[None])[0]

    return r


def errors(params: dict, cfg: PoseNetConfig, data: PoseData) -> dict[str, float]:
    """RMS error per axis (noise stds) of the odometry (zero correction) and of the net."""
    t = data.targets.astype(np.float64)
    pred = np.clip(predict(params, cfg, data.volumes, data.features), -cfg.span, cfg.span)
    out = {}
    for j, axis in enumerate(("turn", "forward", "left")):
        out[f"odometry_{axis}"] = float(np.sqrt(np.mean(t[:, j] ** 2)))
        out[f"net_{axis}"] = float(np.sqrt(np.mean((t[:, j] - pred[:, j]) ** 2)))
    return out


def save(path: str | Path, params: dict, cfg: PoseNetConfig, counters: dict) -> Path:
    return save_checkpoint(path, params, (), {"kind": KIND, **cfg.to_dict(),
                                              "features": list(FEATURES)}, counters)


def load(path: str | Path) -> tuple[dict, PoseNetConfig]:
    """Params and config of a pose-net checkpoint; CheckpointError names what is wrong."""
    ck = load_checkpoint(path)
    if not isinstance(ck.config, dict) or ck.config.get("kind") != KIND:
        raise CheckpointError(f"{path}: not a pose net checkpoint")
    cfg = PoseNetConfig.from_dict(ck.config)
    template = jax.eval_shape(_net(cfg).init, jax.random.PRNGKey(0),
                              jnp.zeros((1,) + (cfg.size,) * 3), jnp.zeros((1, len(FEATURES))))
    got = {m: {k: tuple(v.shape) for k, v in d.items()} for m, d in ck.params.items()}
    want = {m: {k: tuple(v.shape) for k, v in d.items()} for m, d in template.items()}
    if got != want:
        raise CheckpointError(f"{path}: pose net parameters do not match its config")
    bad = [m for m, d in ck.params.items() for v in d.values() if not np.all(np.isfinite(v))]
    if bad:
        raise CheckpointError(f"{path}: pose net parameters are not finite ({bad[0]})")
    return ck.params, cfg


def learned_estimator(path: str | Path | None = None) -> Callable[[], FrameMatcher]:
    """A factory of learned frame-to-frame pose estimators (for ``pose_estimator=``); the
    checkpoint is read once, here."""
    params, cfg = load(shipped_pose_net() if path is None else path)
    r = readout(params, cfg)
    return lambda: cfg.matcher(r)
