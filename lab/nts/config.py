"""NTS settings: one frozen dataclass in four sections, two named presets (`small`, `paper`).

`small` (the default) is the shipped recipe: `lab train` with no flags trains it, up to the
seed. `paper` follows the paper's Table II (256-px env frames, 128-px network input,
16x16x64 hidden state, 8 residual blocks, MuZero search with 30 simulations, K = 5, n = 10,
4 trajectories x 16 samples).

Every field belongs to one section, ``model``, ``search``, ``loss`` or ``train``, and the
CLIs set it as ``--set section.field=value`` (`lab.overrides`). docs/training.md says what
each setting does and when to change it.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from lab.fields import ConfigError, check_fields

POLICIES = ("gumbel", "muzero")
SLAM_STEPS = ("root+one", "all")
# What the training env refines the odometry with under noise: nothing (the raw odometry),
# the scan matcher (`lab.sim.scanmatch`) or the learned frame-to-frame net (`lab.nts.pose_net`).
TRAIN_POSE_ESTIMATORS = ("none", "scan", "learned")
# Turning noise on brings NTS's own estimator, the one `lab eval --noise` gives NTS agents
# (`lab.evaluation.registry.NTS_POSE_ESTIMATOR`), unless the settings name another.
NOISE_POSE_ESTIMATOR = "learned"

# Map-derived input planes (`lab.nts.preprocess`): obstacle, explored, visited, frontier,
# robot position, sin(heading), cos(heading).
MAP_PLANES = 7
# Input channels the map memory keeps (`lab.nts.preprocess`): obstacle, explored, frontier.
MEMORY_PLANES = (3, 4, 6)


# Every numeric setting's range: wide enough for every preset and any sweep a workstation or
# a GPU can run, narrow enough that nothing accepted exhausts memory or never finishes (a
# stored ``num_simulations: 1e9`` or ``map_size: 4096`` is refused before a model is built).
RANGES: dict[str, Any] = {
    "goals": (2, 16), "frame_size": (16, 512), "input_size": (8, 256), "hidden_size": (1, 64),
    "hidden_channels": (1, 512), "repr_channels": (1, 512), "repr_blocks": (0, 32),
    "dynamics_blocks": (0, 32), "head_channels": (1, 256), "map_size": (8, 512),
    "slam_channels": (1, 512), "value_support": (1, 1000), "reward_support": (1, 1000),
    "policy": POLICIES, "num_simulations": (1, 1000), "max_considered": (1, 1000),
    "unroll_steps": (1, 50), "td_steps": (1, 1000), "discount": (1e-6, 1.0),
    "value_weight": (0.0, 1e6), "reward_weight": (0.0, 1e6), "policy_weight": (0.0, 1e6),
    "map_weight": (0.0, 1e6), "pose_weight": (0.0, 1e6), "obstacle_pos_weight": (1e-6, 1e6),
    "dice_weight": (0.0, 1e6), "slam_steps": SLAM_STEPS, "l2": (0.0, 1.0),
    "trajectories": (1, 1024), "samples_per_trajectory": (1, 1024),
    "learning_rate": (0.0, 10.0), "warmup_updates": (0, 10_000_000),
    "max_grad_norm": (1e-9, 1e6), "replay_ratio": (0.0, 1000.0),
    "reanalyse_fraction": (0.0, 1.0), "warmup_decisions": (0, 10_000_000),
    "num_envs": (1, 64), "reward_scale": (1e-9, 1e6), "warm_start_steps": (0, 100_000),
    "warm_start_episodes": (1, 1000), "episodes": (1, 1000), "max_minutes": (0.01, 1e5),
    "seed": (0, 2**32 - 1), "pose_estimator": TRAIN_POSE_ESTIMATORS,
}


def _f(section: str, default: Any) -> Any:
    return dataclasses.field(default=default, metadata={"section": section})


@dataclasses.dataclass(frozen=True)
class NTSConfig:
    """Every NTS setting. ``name`` (the preset) and ``goals`` (G) belong to no section.

    model: frame_size (env camera, S x S px), input_size (network input px), hidden_size and
      hidden_channels (the learnt hidden state [h, h, c]; the map memory's channels come on
      top), repr_channels (stride-2 stages down to h), repr_blocks and dynamics_blocks
      (residual blocks), head_channels, map_size (SLAM map R x R over the env's map frame),
      slam_channels (deconvolution stages up to R), value_support and reward_support (h(x)
      supports [-S, S]).
    search: policy ("gumbel" or "muzero"), num_simulations, max_considered (gumbel: root
      actions sequential halving considers).
    loss: unroll_steps (K), td_steps (n), discount, the weights of the value, reward, policy,
      map and pose terms, obstacle_pos_weight (the obstacle class's weight in the map BCE),
      dice_weight (soft dice on the obstacle channel), slam_steps ("root+one": the root and
      one imagined step per sample; "all": every step, the paper's sum), l2.
    train: trajectories x samples_per_trajectory = the batch, learning_rate, warmup_updates,
      max_grad_norm, replay_ratio (updates per decision), reanalyse_fraction, warmup_decisions,
      num_envs (self-play envs, one batched search per round), overlap_acting (self-play
      steps in a thread while the learner updates), noise and pose_estimator (train under ANS
      noise, the odometry refined by "learned", the frame-to-frame net, as NTS is evaluated,
      the default once noise is on; "scan", the scan matcher; or "none"), reward_scale,
      warm_start_steps and warm_start_episodes (frontier demonstrations in the replay and
      updates on them before self-play; 0 steps: none), episodes and max_minutes (the
      budget), seed.
    """

    name: str = "small"
    goals: int = 10
    # model
    frame_size: int = _f("model", 128)
    input_size: int = _f("model", 64)
    hidden_size: int = _f("model", 8)
    hidden_channels: int = _f("model", 32)
    repr_channels: tuple[int, ...] = _f("model", (16, 32, 32))
    repr_blocks: int = _f("model", 1)
    dynamics_blocks: int = _f("model", 2)
    head_channels: int = _f("model", 8)
    map_size: int = _f("model", 64)
    slam_channels: tuple[int, ...] = _f("model", (16, 8, 8))
    value_support: int = _f("model", 10)
    reward_support: int = _f("model", 5)
    # search
    policy: str = _f("search", "gumbel")
    num_simulations: int = _f("search", 30)
    max_considered: int = _f("search", 8)
    # loss
    unroll_steps: int = _f("loss", 5)
    td_steps: int = _f("loss", 10)
    discount: float = _f("loss", 0.99)
    value_weight: float = _f("loss", 0.25)
    reward_weight: float = _f("loss", 1.0)
    policy_weight: float = _f("loss", 1.0)
    map_weight: float = _f("loss", 1.0)
    pose_weight: float = _f("loss", 1.0)
    obstacle_pos_weight: float = _f("loss", 3.0)
    dice_weight: float = _f("loss", 1.0)
    slam_steps: str = _f("loss", "root+one")
    l2: float = _f("loss", 1e-4)
    # train
    trajectories: int = _f("train", 4)
    samples_per_trajectory: int = _f("train", 4)
    learning_rate: float = _f("train", 1e-3)
    warmup_updates: int = _f("train", 50)
    max_grad_norm: float = _f("train", 5.0)
    replay_ratio: float = _f("train", 0.5)
    reanalyse_fraction: float = _f("train", 0.375)
    warmup_decisions: int = _f("train", 40)
    num_envs: int = _f("train", 8)
    overlap_acting: bool = _f("train", True)
    noise: bool = _f("train", False)
    pose_estimator: str = _f("train", "none")
    reward_scale: float = _f("train", 10.0)
    warm_start_steps: int = _f("train", 2000)
    warm_start_episodes: int = _f("train", 60)
    episodes: int = _f("train", 300)
    max_minutes: float = _f("train", 30.0)
    seed: int = _f("train", 0)

    def __post_init__(self) -> None:
        check_fields(self, RANGES, where=f"NTS config {self.name!r}")
        self.validate()

    @property
    def num_actions(self) -> int:
        return self.goals * self.goals

    @property
    def batch_size(self) -> int:
        return self.trajectories * self.samples_per_trajectory

    @property
    def input_channels(self) -> int:
        return 3 + MAP_PLANES

    @property
    def memory_channels(self) -> int:
        """Hidden-state channels holding the map memory: 3 planes x (map_size /
        hidden_size)^2 map cells per hidden cell."""
        return len(MEMORY_PLANES) * (self.map_size // self.hidden_size) ** 2

    def validate(self) -> NTSConfig:
        """Raise ConfigError naming the first setting that does not fit the others (each
        setting's own type and range are checked when the config is built); return self."""
        checks = [
            (self.input_size % self.hidden_size == 0,
             "input_size must be a multiple of hidden_size"),
            (self.input_size // self.hidden_size == 2 ** len(self.repr_channels),
             "input_size / hidden_size must equal 2 ** len(repr_channels)"),
            (self.map_size % self.hidden_size == 0
             and self.map_size // self.hidden_size == 2 ** len(self.slam_channels),
             "map_size / hidden_size must equal 2 ** len(slam_channels)"),
            (self.input_size % self.map_size == 0, "input_size must be a multiple of map_size"),
            (self.noise or self.pose_estimator == "none", "pose_estimator needs noise"),
            (self.frame_size >= self.input_size, "frame_size must be >= input_size"),
        ]
        for ok, msg in checks:
            if not ok:
                raise ConfigError(f"bad NTS config {self.name!r}: {msg}")
        return self

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["repr_channels"] = list(self.repr_channels)
        d["slam_channels"] = list(self.slam_channels)
        return d


FIELDS = {f.name: f for f in dataclasses.fields(NTSConfig)}
SECTION_OF = {name: f.metadata["section"] for name, f in FIELDS.items() if f.metadata}
SEARCH_FIELDS = tuple(n for n, s in SECTION_OF.items() if s == "search")  # see `with_search`

PRESETS: dict[str, NTSConfig] = {
    "small": NTSConfig(),
    "paper": NTSConfig(
        name="paper",
        frame_size=256,
        input_size=128,
        hidden_size=16,
        hidden_channels=64,
        repr_channels=(32, 64, 64),
        repr_blocks=2,
        dynamics_blocks=8,
        head_channels=16,
        map_size=64,
        slam_channels=(32, 16),
        policy="muzero",
        num_simulations=30,
        max_considered=30,
        trajectories=4,
        samples_per_trajectory=16,
        td_steps=10,
        unroll_steps=5,
        max_minutes=60.0,
    ),
}


def flatten_sections(settings: dict[str, Any]) -> dict[str, Any]:
    """``{section: {field: value}}`` (`lab.overrides.parse_sets`) -> ``{field: value}``;
    ConfigError for an unknown section, or a field set under another section than its own."""
    from lab.overrides import OverrideError
    from lab.overrides import flatten_sections as flatten

    try:
        return flatten(settings, SECTION_OF, "NTS")
    except OverrideError as e:
        raise ConfigError(str(e)) from None


def _legacy_pose_estimator(settings: dict[str, Any]) -> None:
    """A boolean ``pose_estimator`` (how configs stored it before it named the estimator)
    becomes its name in place: True -> "scan" (it meant the scan matcher), False -> "none"."""
    if isinstance(settings.get("pose_estimator"), bool):
        settings["pose_estimator"] = "scan" if settings["pose_estimator"] else "none"


def make_config(config: str | dict | NTSConfig | None = None, **overrides: Any) -> NTSConfig:
    """A validated config from a preset name, a dict (``{"name": preset, ...overrides}``) or
    an NTSConfig, with keyword overrides (None values ignored). Settings that turn noise on
    without naming a pose estimator get `NOISE_POSE_ESTIMATOR`."""
    if config is None:
        config = "small"
    if isinstance(config, NTSConfig):
        base, extra = config, {}
    elif isinstance(config, str):
        if config not in PRESETS:
            raise ConfigError(f"unknown NTS config {config!r}; choose one of {sorted(PRESETS)}")
        base, extra = PRESETS[config], {}
    elif isinstance(config, dict):
        extra = dict(config)
        preset = extra.pop("name", "small")
        if preset not in PRESETS:
            raise ConfigError(f"unknown NTS config {preset!r}; choose one of {sorted(PRESETS)}")
        base = PRESETS[preset]
    else:
        raise ConfigError(f"config must be a preset name, dict or NTSConfig, not {type(config)}")
    extra.update({k: v for k, v in overrides.items() if v is not None})
    _legacy_pose_estimator(extra)
    if extra.get("noise") is True and not base.noise and "pose_estimator" not in extra:
        extra["pose_estimator"] = NOISE_POSE_ESTIMATOR
    unknown = sorted(set(extra) - set(FIELDS))
    if unknown:
        raise ConfigError(f"unknown NTS setting(s): {', '.join(unknown)}")
    for key in ("repr_channels", "slam_channels"):
        if isinstance(extra.get(key), list):
            extra[key] = tuple(extra[key])
    return dataclasses.replace(base, **extra)


def with_search(cfg: NTSConfig, search: dict[str, Any] | None) -> NTSConfig:
    """``cfg`` with its search settings (only `SEARCH_FIELDS`) replaced; None/{}: unchanged.

    The model's parameters do not depend on them, so a checkpoint can act with another search.
    """
    if not search:
        return cfg
    unknown = sorted(set(search) - set(SEARCH_FIELDS))
    if unknown:
        raise ConfigError(f"not search setting(s): {', '.join(unknown)}; "
                          f"choose from {', '.join(SEARCH_FIELDS)}")
    return make_config(cfg, **search)


def config_from_dict(d: dict[str, Any]) -> NTSConfig:
    """Rebuild an NTSConfig stored in a checkpoint; settings it lacks take the preset's
    value, and stored settings the lab no longer has are ignored."""
    d = dict(d)
    base = PRESETS.get(d.get("name", "small"), PRESETS["small"])
    kept = {k: v for k, v in d.items() if k in FIELDS}
    _legacy_pose_estimator(kept)
    for key in ("repr_channels", "slam_channels"):
        if isinstance(kept.get(key), list):
            kept[key] = tuple(kept[key])
    return dataclasses.replace(base, **kept)
