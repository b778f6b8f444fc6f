"""NTS settings: one frozen dataclass, two named presets (`paper`, `small`).

`paper` follows the paper's Table II (256-px env frames, 128-px network input, 16x16x64 hidden
state, 8 residual blocks, 30 simulations, K = 5, n = 10, 4 trajectories x 16 samples).
`small` keeps the same architecture, narrower and shallower, so that acting and training fit
on two CPU cores in well under an hour.
"""

from __future__ import annotations

import ast
import dataclasses
from typing import Any

INPUTS = ("rgb+map", "rgb")
ACTION_ENCODINGS = ("spatial", "scalar")
POLICIES = ("gumbel", "muzero")
POSE_LOSSES = ("l2", "huber_m", "heatmap")
POSE_HEADS = ("linear", "heatmap")
MAP_LOSSES = ("bce", "dice+bce")
PLANNER_MAPS = ("sensor", "predicted")
WARM_STARTS = ("slam", "demos")
SLAM_STEPS = ("root+one", "all")
SEARCH_FIELDS = ("policy", "num_simulations", "max_considered")  # see `with_search`


class ConfigError(ValueError):
    """An NTS setting is unknown or out of range; the message names it."""


@dataclasses.dataclass(frozen=True)
class NTSConfig:
    """Every NTS setting (model, search, loss, training).

    Attributes (model):
      frame_size: env camera frame in pixels (the env renders S x S).
      input_size: network input in pixels; the RGB frame and the map channels are resized
        to ``input_size x input_size``.
      inputs: ``"rgb+map"`` (default: RGB + the robot's own map channels, frontier and pose
        planes) or ``"rgb"`` (the paper's RGB-only representation).
      hidden_size, hidden_channels: the hidden state is ``[hidden_size, hidden_size,
        hidden_channels]``, min-max scaled to [0, 1].
      repr_channels: conv widths of the stride-2 stages down to ``hidden_size``.
      repr_blocks, dynamics_blocks: residual blocks after the downsampling / in dynamics.
      head_channels: channels of the policy/value/reward heads (spatial 3x3 convs).
      action_encoding: ``"spatial"`` (one plane, 1 over the part of the hidden grid the goal
        cell covers) or ``"scalar"`` (the paper's constant plane ``a / (A - 1)``).
      map_size: SLAM head output ``map_size x map_size`` over the env's square map frame.
      slam_channels: widths of the SLAM head's deconvolution stages.
      value_support, reward_support: the categorical supports are ``[-S, S]`` after h(x).
      map_memory: (with ``inputs="rgb+map"``) the hidden state also carries the robot's own
        obstacle, explored and frontier planes at the SLAM map's resolution, folded into
        ``memory_channels`` extra channels of the hidden grid (space-to-depth), beside the
        learnt ``hidden_channels``. The dynamics rewrite that memory (a learnt residual from
        the next state), so every node of the tree carries a full-resolution imagined map,
        and the SLAM head decodes the map as the memory plus a learnt correction. Without
        it the 8x8x32 hidden state (2,048 numbers) must squeeze a 64x64x2 map and returns a
        blur (obstacle IoU 0.06-0.24 on val after 3,950 updates; benchmarks/eval_table.md).
      frontier_min_cells: 0 gives the frontier plane every explored free cell beside an
        unexplored one, including the one-cell holes that far floor leaves; N > 0 gives the
        frontier baseline's frontier (holes closed, regions under N map cells dropped).
        Trained with 30, NTS-10 covered less on val (0.969 / 0.958 against 0.984 / 0.977 at
        step 1000, two seeds; benchmarks/eval_table.md): the holes count as uncovered, so
        the raw plane shows coverage still to gain.
    Search: policy, num_simulations, max_considered (gumbel), temperature.
      ``small`` searches with Gumbel MuZero, 30 simulations over 4 considered root actions:
      sequential halving then gives each considered child several visits, which the
      deterministic non-root selection spends one level deeper each time, so the tree has
      depth (median 3 over a val episode with the second session's NTS-10, against 1 for 16
      over 16; benchmarks/README.md, "Search shape"; 11 over 20 val episodes with today's
      shipped NTS-10, benchmarks/eval_table.md).
    Loss: unroll_steps (K), td_steps (n), discount, weights, l2.
      obstacle_pos_weight: weight of the positive (obstacle) class in the obstacle channel's
        BCE; obstacles are a few percent of the map, so 1.0 (plain BCE) learns "no obstacle".
      pose_loss: ``"l2"`` (squared error on the map-frame-normalised x, y, sin, cos) or
        ``"huber_m"`` (Huber with ``pose_huber_m`` metres on the position error in metres,
        plus the squared sin/cos error), whose gradient does not vanish with the frame side.
      The defaults (1.0, "l2") are what trained the shipped NTS-10. Single 30-episode `small`
      runs, val (benchmarks/nts_eval.py): defaults 0.911 coverage, pose error 3.50 m;
      obstacle_pos_weight=3: 0.918, obstacle IoU still 0.014; =10: 0.927, obstacle IoU 0.087
      (shipped: 0.943, 0.014), pose error 3.77 m; obstacle_pos_weight=3 with
      "huber_m": pose error 0.34 m (pose_weight=1) / 2.52 m (0.25) but coverage 0.49 / 0.78
      and no map learnt, so none of them is the default.
      These figures predate the occupancy targets and the settings below.
      map_loss: ``"dice+bce"`` (default: BCE on both channels + ``dice_weight`` x soft dice
        on the obstacle channel, which rare walls cannot satisfy by predicting nothing) or
        ``"bce"`` (the v1 checkpoints' loss).
      slam_steps: which of the K+1 unrolled hidden states the SLAM head decodes in the loss.
        ``"root+one"`` (default): the root and ONE imagined step per sample, step
        ``1 + (b mod K)`` for batch row b (rows are sampled at random, so every step is
        trained equally often), weighted 1: an unbiased estimate of the mean over steps
        1..K at a third of the decoding (with "all" the head's gradient is 145 of the 192 ms
        of a 16-sample update on this CPU; with "root+one" 49 of 132 ms;
        benchmarks/README.md). ``"all"``: every step, the paper's sum.
      pose_head: ``"heatmap"`` (default: the position is the soft-argmax of a spatial logit
        map over the map frame, translation-equivariant like the robot's position plane) or
        ``"linear"`` (linear layers; the v1 checkpoints). ``pose_loss="heatmap"``
        (needs that head): cross-entropy of the logit map against the true pose's cell plus
        the squared sin/cos error.
    Warm start (the lab's departure from the paper, off by default): warm_start_steps
      supervised updates of the representation + SLAM head (and, with
      warm_start_policy_weight > 0, the policy prior imitating frontier goals) on
      warm_start_episodes frontier and random rollouts per driver (`lab.nts.warmstart`),
      before self-play; never on resume. warm_start_mode "demos" instead puts
      warm_start_episodes frontier rollouts into the replay as demonstration episodes
      (`lab.nts.demos`: the frontier goal as policy target, the return-to-go as value) and
      runs warm_start_steps updates of the full NTS loss on them (dynamics, reward, value,
      policy and the SLAM head along the unroll); they stay in the replay for self-play.
    Training: batch (= trajectories x samples), learning_rate, replay_ratio (updates per
      decision), reanalyse_fraction (each batch's bootstrap values recomputed with the
      latest parameters: round(f x B) x (K+1) distinct positions, `ReplayBuffer.sample`),
      warmup_decisions, reward_scale (env reward multiplier for the supports),
      overlap_acting (local self-play steps its envs in a background thread during the
      learner's updates, one round of parameters behind; `lab.agent.actor.LocalActing`),
      noise and pose_estimator (self-play, demonstrations and warm-start rollouts in the env
      with ANS's actuation and pose-sensor noise, and its scan-matching pose estimator; the
      pose target stays the true pose, so the SLAM head learns to correct the sensor's),
      late_start (that share of self-play episodes begins after a frontier prefix of up to
      late_start_max_steps env steps, unrecorded: more endgame samples; `lab.nts.latestart`).
    """

    name: str = "small"
    goals: int = 10
    # model
    frame_size: int = 128
    input_size: int = 64
    inputs: str = "rgb+map"
    hidden_size: int = 8
    hidden_channels: int = 32
    repr_channels: tuple[int, ...] = (16, 32, 32)
    repr_blocks: int = 1
    dynamics_blocks: int = 2
    head_channels: int = 8
    action_encoding: str = "spatial"
    map_size: int = 64
    slam_channels: tuple[int, ...] = (16, 8, 8)
    value_support: int = 10
    reward_support: int = 5
    map_memory: bool = True
    frontier_min_cells: int = 0
    # search
    policy: str = "gumbel"
    num_simulations: int = 30
    max_considered: int = 4
    temperature: float = 1.0
    planner_map: str = "sensor"
    # loss
    unroll_steps: int = 5
    td_steps: int = 10
    discount: float = 0.97
    value_weight: float = 0.25
    reward_weight: float = 1.0
    policy_weight: float = 1.0
    map_weight: float = 1.0
    pose_weight: float = 1.0
    obstacle_pos_weight: float = 1.0
    pose_loss: str = "heatmap"
    pose_huber_m: float = 1.0
    map_loss: str = "dice+bce"
    dice_weight: float = 1.0
    pose_head: str = "heatmap"
    slam_steps: str = "root+one"
    l2: float = 1e-4
    # training
    trajectories: int = 4
    samples_per_trajectory: int = 4
    learning_rate: float = 1e-3
    warmup_updates: int = 50
    max_grad_norm: float = 5.0
    replay_ratio: float = 0.5
    reanalyse_fraction: float = 0.375
    warmup_decisions: int = 40
    num_envs: int = 8  # self-play envs, one batched search per decision round
    # local self-play runs its next round in a thread while the learner updates (LocalActing)
    overlap_acting: bool = True
    noise: bool = False  # train under ANS noise (ExplorationEnv(noise=...))
    pose_estimator: bool = False  # with noise: the env's scan-matching pose estimator
    late_start: float = 0.0  # share of self-play episodes that frontier starts (lab.nts.latestart)
    late_start_max_steps: int = 700  # the longest such frontier prefix, env steps
    reward_scale: float = 10.0
    warm_start_steps: int = 0  # supervised SLAM (+ prior) updates on baseline rollouts first
    warm_start_episodes: int = 10  # rollouts per baseline driver for the warm start
    warm_start_policy_weight: float = 0.0  # frontier-imitation weight in the warm start
    warm_start_mode: str = "slam"  # "slam": SLAM head + prior only; "demos": full loss on demos
    episodes: int = 30
    max_minutes: float = 40.0
    seed: int = 0

    @property
    def num_actions(self) -> int:
        return self.goals * self.goals

    @property
    def batch_size(self) -> int:
        return self.trajectories * self.samples_per_trajectory

    @property
    def input_channels(self) -> int:
        return 3 if self.inputs == "rgb" else 3 + MAP_PLANES

    @property
    def memory_channels(self) -> int:
        """Hidden-state channels holding the map memory (0 without one): 3 planes x
        (map_size / hidden_size)^2 map cells per hidden cell."""
        if not (self.map_memory and self.inputs == "rgb+map"):
            return 0
        return len(MEMORY_PLANES) * (self.map_size // self.hidden_size) ** 2

    def validate(self) -> NTSConfig:
        """Raise ConfigError naming the first bad setting; return self."""
        checks = [
            (self.goals in (4, 10) or 2 <= self.goals <= 16, "goals must be in [2, 16]"),
            (self.inputs in INPUTS, f"inputs must be one of {INPUTS}"),
            (self.action_encoding in ACTION_ENCODINGS,
             f"action_encoding must be one of {ACTION_ENCODINGS}"),
            (self.policy in POLICIES, f"policy must be one of {POLICIES}"),
            (self.pose_loss in POSE_LOSSES, f"pose_loss must be one of {POSE_LOSSES}"),
            (self.obstacle_pos_weight > 0.0, "obstacle_pos_weight must be > 0"),
            (self.pose_huber_m > 0.0, "pose_huber_m must be > 0"),
            (self.map_loss in MAP_LOSSES, f"map_loss must be one of {MAP_LOSSES}"),
            (self.dice_weight >= 0.0, "dice_weight must be >= 0"),
            (self.pose_head in POSE_HEADS, f"pose_head must be one of {POSE_HEADS}"),
            (self.slam_steps in SLAM_STEPS, f"slam_steps must be one of {SLAM_STEPS}"),
            (self.pose_loss != "heatmap" or self.pose_head == "heatmap",
             'pose_loss="heatmap" needs pose_head="heatmap"'),
            (self.planner_map in PLANNER_MAPS, f"planner_map must be one of {PLANNER_MAPS}"),
            (self.warm_start_mode in WARM_STARTS, f"warm_start_mode must be one of {WARM_STARTS}"),
            (self.input_size % self.hidden_size == 0, "input_size must be a multiple of hidden_size"),
            (self.input_size // self.hidden_size == 2 ** len(self.repr_channels),
             "input_size / hidden_size must equal 2 ** len(repr_channels)"),
            (self.map_size % self.hidden_size == 0
             and self.map_size // self.hidden_size == 2 ** len(self.slam_channels),
             "map_size / hidden_size must equal 2 ** len(slam_channels)"),
            (self.unroll_steps >= 1, "unroll_steps must be >= 1"),
            (self.td_steps >= 1, "td_steps must be >= 1"),
            (0.0 < self.discount <= 1.0, "discount must be in (0, 1]"),
            (self.num_simulations >= 1, "num_simulations must be >= 1"),
            (self.max_considered >= 1, "max_considered must be >= 1"),
            (1 <= self.episodes <= 1000, "episodes must be in [1, 1000]"),
            (self.replay_ratio >= 0.0, "replay_ratio must be >= 0"),
            (0.0 <= self.reanalyse_fraction <= 1.0, "reanalyse_fraction must be in [0, 1]"),
            (1 <= self.num_envs <= 64, "num_envs must be in [1, 64]"),
            (isinstance(self.overlap_acting, bool), "overlap_acting must be True or False"),
            (isinstance(self.noise, bool) and isinstance(self.pose_estimator, bool),
             "noise and pose_estimator must be True or False"),
            (self.noise or not self.pose_estimator, "pose_estimator needs noise"),
            (0.0 <= self.late_start <= 1.0, "late_start must be in [0, 1]"),
            (100 <= self.late_start_max_steps <= 900, "late_start_max_steps must be in [100, 900]"),
            (self.frame_size >= self.input_size, "frame_size must be >= input_size"),
            (isinstance(self.frontier_min_cells, int) and self.frontier_min_cells >= 0,
             "frontier_min_cells must be an integer >= 0"),
            (not self.memory_channels or self.input_size % self.map_size == 0,
             "map_memory needs input_size to be a multiple of map_size"),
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


# Map-derived input planes when inputs == "rgb+map": obstacle, explored, visited, frontier,
# robot position, sin(heading), cos(heading).
MAP_PLANES = 7
# Input channels the map memory keeps (`lab.nts.preprocess`): obstacle, explored, frontier.
MEMORY_PLANES = (3, 4, 6)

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


def make_config(config: str | dict | NTSConfig | None = None, **overrides: Any) -> NTSConfig:
    """A validated config from a preset name, a dict (``{"name": preset, ...overrides}``) or
    an NTSConfig, with keyword overrides (None values ignored)."""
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
    fields = {f.name for f in dataclasses.fields(NTSConfig)}
    unknown = sorted(set(extra) - fields)
    if unknown:
        raise ConfigError(f"unknown NTS setting(s): {', '.join(unknown)}")
    for key in ("repr_channels", "slam_channels"):
        if key in extra:
            extra[key] = tuple(int(c) for c in extra[key])
    return dataclasses.replace(base, **extra).validate()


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
    """Rebuild an NTSConfig stored in a checkpoint (all fields present)."""
    d = dict(d)
    name = d.get("name", "small")
    base = PRESETS.get(name, PRESETS["small"])
    fields = {f.name for f in dataclasses.fields(NTSConfig)}
    kept = {k: v for k, v in d.items() if k in fields}
    # checkpoints from before these settings existed were trained with the linear pose head,
    # its l2 pose loss and the plain BCE map loss
    kept.setdefault("pose_head", "linear")
    kept.setdefault("pose_loss", "l2")
    kept.setdefault("map_loss", "bce")
    kept.setdefault("map_memory", False)
    for key in ("repr_channels", "slam_channels"):
        if key in kept:
            kept[key] = tuple(int(c) for c in kept[key])
    return dataclasses.replace(base, **kept).validate()


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["KEY=VALUE", ...]`` (the CLIs' ``--set``) -> {KEY: VALUE}; values are Python
    literals where they parse as one (``3``, ``0.5``, ``(16, 8)``), else strings."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            out[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            out[key] = value
    return out
