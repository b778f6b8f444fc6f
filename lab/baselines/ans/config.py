"""`ANSConfig`: every setting of the ANS global policy and its PPO training, in three sections.

``model`` (the map features and the network), ``ppo`` (the loss and the optimiser) and
``train`` (the envs, the rollouts and the budget). The sections exist for the one ``--set
section.field=value`` grammar (`lab.overrides`); the config itself is flat. The defaults are
the recipe of the shipped ``ans.ckpt``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from lab.fields import ConfigError, check_fields

# What refines the odometry under noise (`lab.evaluation.registry.POSE_ESTIMATORS` less the
# true pose, as `lab train --noise` takes them): ANS's own, "learned", is NTS's pose net.
POSE_ESTIMATORS = ("none", "scan", "learned")

SECTIONS = {
    "model": ("goals", "head", "size", "window", "channels", "hidden"),
    "ppo": ("lr", "discount", "gae_lambda", "clip", "ent_coef", "vf_coef", "epochs",
            "minibatches", "max_grad_norm"),
    "train": ("num_envs", "rollout", "max_steps", "episodes", "max_minutes", "seed", "scenes",
              "noise", "pose_estimator"),
}

RANGES = {
    "goals": (1, 32), "head": ("grid", "gaussian"), "size": (8, 128), "window": (16, 1024),
    "channels": (1, 256), "hidden": (1, 4096), "lr": (1e-7, 1.0), "discount": (0.0, 1.0),
    "gae_lambda": (0.0, 1.0),
    "clip": (1e-3, 1.0), "ent_coef": (0.0, 1.0), "vf_coef": (0.0, 100.0), "epochs": (1, 64),
    "minibatches": (1, 256), "max_grad_norm": (1e-3, 1e3), "num_envs": (1, 64),
    "rollout": (1, 1024), "max_steps": (1, 20_000), "episodes": (1, 100_000),
    "max_minutes": (0.0, 10_000.0), "seed": (0, 2**31 - 1), "scenes": ("train", "val", "test"),
    "pose_estimator": POSE_ESTIMATORS,
}


@dataclasses.dataclass(frozen=True)
class ANSConfig:
    """The ANS global policy and its PPO recipe.

    Attributes (model): goals: G of the G x G goal grid; head: the goal head, "grid" (a
      categorical over the G x G cells) or "gaussian" (ANS's 2-D Gaussian over the map,
      decoded to the nearest reachable cell; `lab.baselines.ans.heads`); size: S, side of
      each map channel the network reads (S x S, local and global alike; divisible by 2 and
      S/2 by G);
      window: side in scene cells (5 cm) of the local window around the robot; channels: the
      conv trunk's widths; hidden: the dense layer of the value and global-policy heads.
    Attributes (ppo): lr (Adam, constant); discount per
      decision; gae_lambda; clip: PPO's epsilon; ent_coef; vf_coef; epochs and minibatches
      per rollout; max_grad_norm.
    Attributes (train): num_envs vectorised envs; rollout decisions per env between updates;
      max_steps per episode; episodes (budget, all envs together); max_minutes (wall-time
      budget); seed; scenes: the split trained on; noise: ANS's actuation and sensor
      noise; pose_estimator: what refines the noisy odometry (none, scan or learned, the
      default: the frame-to-frame network NTS uses; read only with noise).
    """

    goals: int = 10
    head: str = "grid"
    size: int = 40
    window: int = 160
    channels: tuple[int, ...] = (32, 32, 32)
    hidden: int = 256
    lr: float = 5e-4
    discount: float = 0.9
    gae_lambda: float = 0.9
    clip: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    epochs: int = 4
    minibatches: int = 4
    max_grad_norm: float = 0.5
    num_envs: int = 8
    rollout: int = 32
    max_steps: int = 1000
    episodes: int = 5000
    max_minutes: float = 40.0
    seed: int = 0
    scenes: str = "train"
    noise: bool = False
    pose_estimator: str = "learned"

    def __post_init__(self):
        check_fields(self, RANGES, where="ans")
        if len(self.channels) != 3:
            raise ConfigError(f"ans: channels must be 3 widths, got {self.channels!r}")
        if self.size % 2 or (self.size // 2) % self.goals:
            raise ConfigError(f"ans: size {self.size} must be even and size/2 a multiple of "
                              f"goals {self.goals}")
        if (self.num_envs * self.rollout) % self.minibatches:
            raise ConfigError(f"ans: num_envs x rollout ({self.num_envs * self.rollout}) must "
                              f"divide into {self.minibatches} minibatches")

    @property
    def channels_in(self) -> int:
        """Map channels the network reads: 4 local + 4 global."""
        return 8

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["channels"] = list(self.channels)
        return d


def config_from_dict(d: Any) -> ANSConfig:
    """An `ANSConfig` from `to_dict`'s output (or a subset); ConfigError on anything else."""
    if not isinstance(d, dict):
        raise ConfigError("ans: the config is not an object")
    known = {f.name for f in dataclasses.fields(ANSConfig)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ConfigError(f"ans: unknown setting {str(unknown[0])[:40]!r}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
    try:
        return ANSConfig(**values)
    except TypeError as e:
        raise ConfigError(f"ans: {e}") from None


def config_from_sets(settings: dict[str, dict[str, Any]], **flags: Any) -> ANSConfig:
    """`lab.overrides.parse_sets`'s ``{section: {field: value}}`` plus flag values (None:
    unset) -> ANSConfig; ConfigError names an unknown or misplaced setting."""
    from lab.overrides import OverrideError, flatten_sections

    section_of = {name: section for section, names in SECTIONS.items() for name in names}
    try:
        values = flatten_sections(settings, section_of, "ANS")
    except OverrideError as e:
        raise ConfigError(str(e)) from None
    values.update({k: v for k, v in flags.items() if v is not None})
    return config_from_dict(values)
