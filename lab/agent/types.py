"""Shared types of `lab.agent`: configs, train state, batches, plans and unrolls.

Shapes use B = batch, K = unroll steps, A = actions, N = search nodes, V / R = value / reward
support bins (2 * support_size + 1). Observations are pytrees (an array or a dict of arrays).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, NamedTuple

import numpy as np

from lab.agent.support import auto_bound

Params = Any  # haiku params: dict[str, dict[str, Array]]
PyTree = Any


class CheckpointError(ValueError):
    """A checkpoint file is missing, corrupt, truncated, of another version or mismatched
    (a ValueError, so `lab` CLIs print it as one line)."""


class AgentError(ValueError):
    """Bad argument or configuration given to `lab.agent`."""


@dataclasses.dataclass(frozen=True)
class ModelConfig:
    """The network: backbone, sizes and categorical supports.

    backbone: "mlp" (vector observations), "resnet" or "efficientzero" (image observations
    [H, W, C]; "efficientzero" downsamples by 4 in the stem and uses 1x1-reduced heads).
    """

    num_actions: int
    backbone: str = "mlp"
    latent_dim: int = 64  # mlp: hidden-state width
    hidden_sizes: tuple[int, ...] = (64,)  # mlp: layers of each network
    channels: int = 32  # conv: hidden-state channels
    repr_blocks: int = 2
    dyn_blocks: int = 2
    pred_blocks: int = 1
    head_channels: int = 8  # conv: 1x1 reduction before value/policy/reward heads
    head_hidden: int = 64
    action_channels: int = 8  # conv: channels of the broadcast action embedding
    image_key: str | None = None  # conv: which leaf of a dict observation is the image
    # Supports (lab.agent.support): 2S+1 two-hot bins after a squashing transform. "symlog"
    # bins span [-support_bound, support_bound]; None (default) sizes the bound to the task
    # (support.auto_bound, from the rewards fit measures in 1,000 random steps: 6 for
    # |r| <= 1), as 12 (|x| up to 1.6e5) left CartPole ~23 of 121 bins: it stays solved on 3
    # seeds of 5 against 2 (benchmarks/README.md, eighth session). "h" is MuZero's h(x) on
    # the integers [-S, S] (no bound).
    value_transform: str = "symlog"
    support_bound: float | None = None
    # 121 value bins: over a bound of 12, 481 kept CartPole solved on 4 of 5 seeds (121: 2 of
    # 5) but stopped Acrobot learning, as did 241 (benchmarks/README.md, seventh session)
    value_support: int = 60
    reward_support: int = 60
    discount: float = 0.99  # horizon ~100 steps: suits classic control's 200-500-step caps
    # > 0: a projector (2 layers of this width) and a predictor (half, then this width) on the
    # flattened hidden state, for TrainConfig.consistency_weight (EfficientZero's SimSiam form:
    # the cosine then shapes a projection, not the latent itself); 0 compares hidden states
    projection_dim: int = 0

    def __post_init__(self) -> None:
        if self.value_transform not in ("symlog", "h"):
            raise AgentError(f"unknown value_transform {self.value_transform!r} (symlog, h)")
        bound_ok = self.support_bound is None or self.support_bound > 0
        if self.value_support < 1 or self.reward_support < 1 or not bound_ok:
            raise AgentError("value_support, reward_support and support_bound must be > 0")
        if self.num_actions < 1:
            raise AgentError(f"num_actions must be >= 1, got {self.num_actions}")
        if self.projection_dim < 0:
            raise AgentError(f"projection_dim must be >= 0, got {self.projection_dim}")
        if self.backbone not in ("mlp", "resnet", "efficientzero"):
            raise AgentError(f"unknown backbone {self.backbone!r} (mlp, resnet, efficientzero)")
        if not 0.0 < self.discount <= 1.0:
            raise AgentError(f"discount must be in (0, 1], got {self.discount}")

    @property
    def auto_support(self) -> bool:
        """True while a symlog bound waits to be sized to the task (support_bound None)."""
        return self.support_bound is None and self.value_transform == "symlog"

    def bound(self, reward_scale: float = 1.0) -> float:
        """The symlog bins' bound: support_bound, or auto_bound(reward_scale, discount)."""
        if self.support_bound is not None:
            return float(self.support_bound)
        return auto_bound(reward_scale, self.discount)


@dataclasses.dataclass(frozen=True)
class SearchConfig:
    """mctx settings. Hashable: `plan` compiles once per distinct SearchConfig.

    policy: "muzero" (PUCT + Dirichlet noise, visit-count sampling with `temperature`) or
    "gumbel" (Gumbel MuZero; `temperature` scales the Gumbel noise, 0 = greedy).
    """

    policy: str = "muzero"
    num_simulations: int = 30
    max_depth: int | None = None
    dirichlet_fraction: float = 0.25
    dirichlet_alpha: float = 0.3
    pb_c_init: float = 1.25
    pb_c_base: float = 19652.0
    max_num_considered_actions: int = 16
    gumbel_scale: float = 1.0
    # muzero: Q ranges inside a node below q_floor x (1 + |V(node)|) count as ties (the prior
    # decides) instead of being min-max stretched to [0, 1] (0 = mctx's plain min-max, which
    # turns float-noise-level Q differences into a full-scale preference). Off by default:
    # 0.01 slowed CartPole (benchmarks/README.md, "the search collapse at initialisation").
    q_floor: float = 0.0
    # Acting only (lab.agent.explore, "ez-greedy"): while acting with temperature > 0, an env
    # starts with probability explore_epsilon an option that repeats one random legal action
    # for n ~ zeta(explore_mu) steps, 1 <= n <= explore_max_repeat. Off (0) by default: at 0.2
    # it cost CartPole its solves (benchmarks/README.md); 0.2 is the setting to try where a
    # per-step random policy never reaches the reward.
    # explore_anneal: scale epsilon by the acting temperature, so that options fade with the
    # temperature schedule (TrainConfig.temperature_schedule) instead of staying at full rate.
    explore_epsilon: float = 0.0
    # while an actor's last 20 returns are all its worst (no reward signal: Acrobot / MountainCar
    # time out at their worst return until the goal is reached), explore at this rate, fading
    # to 0 as half of them come to beat the worst (lab.agent.explore). explore_flat_policy
    # "linear": the rate is the chance that a new episode is played by a random linear policy
    # of the standardised observation, half of them noisy replays of one that once beat the
    # worst return (MountainCar learns with it, not with options); "options": the eighth
    # session's ez-greedy options at that rate (benchmarks/README.md, ninth session).
    explore_when_flat: float = 1.0
    explore_flat_policy: str = "linear"
    explore_mu: float = 2.0
    explore_max_repeat: int = 100
    explore_anneal: bool = False
    # Self-imitation (as in Oh et al. 2018) of the random policies: in a random-policy episode
    # that beat the worst return (one that becomes an elite), this share of each step's policy
    # target goes to the action taken, the rest stays the search's. The search's targets stay
    # near uniform until the value has learnt the rare successes, so without it the agent may
    # watch elites succeed all run and never follow them (Acrobot seed 1: -492.6 at 0, -148.7
    # at 1, -193.3 at 0.5; benchmarks/README.md, tenth session). 0 turns it off.
    explore_imitate: float = 1.0

    def __post_init__(self) -> None:
        if self.policy not in ("muzero", "gumbel"):
            raise AgentError(f"unknown search policy {self.policy!r} (muzero, gumbel)")
        if self.num_simulations < 1:
            raise AgentError(f"num_simulations must be >= 1, got {self.num_simulations}")
        if not self.q_floor >= 0.0:
            raise AgentError(f"q_floor must be >= 0, got {self.q_floor}")
        if not 0.0 <= self.explore_epsilon <= 1.0 or self.explore_max_repeat < 1:
            raise AgentError("explore_epsilon must be in [0, 1] and explore_max_repeat >= 1")
        if not 0.0 <= self.explore_when_flat <= 1.0:
            raise AgentError(f"explore_when_flat must be in [0, 1], got {self.explore_when_flat}")
        if not 0.0 <= self.explore_imitate <= 1.0:
            raise AgentError(f"explore_imitate must be in [0, 1], got {self.explore_imitate}")
        if self.explore_flat_policy not in ("linear", "options"):
            raise AgentError(f"unknown explore_flat_policy {self.explore_flat_policy!r} "
                             "(linear, options)")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Learner, replay and loop settings used by `Learner`, `ReplayBuffer` and `fit`."""

    unroll_steps: int = 5  # K
    td_steps: int = 50  # n: with discount 0.99 (0.99^50 = 0.6) a rare success reaches far back
    batch_size: int = 128
    learning_rate: float = 3e-3
    warmup_steps: int = 200
    decay_steps: int = 20_000  # cosine decay to lr * end_lr_fraction after warm-up
    end_lr_fraction: float = 0.1
    max_grad_norm: float = 5.0
    weight_decay: float = 1e-4  # L2 in the loss (AdamW's decoupled decay: adamw_decay)
    adamw_decay: float = 0.0
    value_weight: float = 0.5
    reward_weight: float = 1.0
    policy_weight: float = 1.0
    # > 0: unrolled hidden states are pulled (by consistency_metric) towards the encoding of the
    # real later observations (EfficientZero's temporal consistency; the replay carries them)
    consistency_weight: float = 0.0
    # "cosine" (EfficientZero's) or "mse": the mean squared error over the features, where every
    # feature's deviation counts (a cosine over the min-max-scaled state hardly sees a slowly
    # varying one, such as CartPole's cart position; benchmarks/README.md, fourteenth session)
    consistency_metric: str = "cosine"
    # fit only, with its own loss and consistency_weight 0: the weight of the mse consistency
    # where the random probe finds the task flat (`lab.agent.probe`: every reward and random
    # return the same, as in Acrobot and MountainCar, not CartPole); 0: never
    consistency_when_flat: float = 20.0
    buffer_capacity: int = 100_000  # steps
    priority_alpha: float = 0.6  # prioritised replay's published exponent
    priority_beta: float = 1.0
    # f: each batch recomputes round(f x B) x (K+1) distinct bootstrap values (reanalysis)
    reanalyse_fraction: float = 0.5
    num_envs: int = 8
    async_envs: bool = False
    replay_ratio: float = 1.0  # gradient updates per environment step
    warmup_env_steps: int = 1_000  # acting before the first update
    max_env_steps: int = 100_000
    temperature_schedule: tuple[tuple[float, float], ...] = ((0.0, 1.0), (0.5, 0.5), (0.75, 0.25))
    eval_every: int = 2_000  # env steps
    eval_episodes: int = 20
    solve_score: float | None = None  # stop when a greedy evaluation mean reaches it
    checkpoint_every: int = 0  # env steps; 0 = only best/last
    log_every: int = 500  # env steps between metric records
    updates_per_call: int = 1  # U: updates fused into one jitted call (lax.scan)
    max_updates_per_decision: float = 0.0  # catch-up cap per acting round; 0 = none
    log_every_updates: int = 0  # updates between "update" records (the first at once); 0 = none
    seed: int = 0

    def __post_init__(self) -> None:
        if self.unroll_steps < 1 or self.td_steps < 1 or self.batch_size < 1:
            raise AgentError("unroll_steps, td_steps and batch_size must be >= 1")
        if self.consistency_weight < 0 or self.consistency_when_flat < 0:
            raise AgentError("consistency_weight and consistency_when_flat must be >= 0")
        if self.consistency_metric not in ("cosine", "mse"):
            raise AgentError(f"unknown consistency_metric {self.consistency_metric!r} "
                             "(cosine, mse)")

    def temperature(self, progress: float) -> float:
        """The acting temperature at `progress` in [0, 1] of max_env_steps."""
        t = self.temperature_schedule[0][1]
        for start, value in self.temperature_schedule:
            if progress >= start:
                t = value
        return float(t)


def config_to_dict(
    model: ModelConfig, search: SearchConfig, train: TrainConfig | None = None
) -> dict:
    """JSON-ready {"model", "search", "train"} (stored in checkpoints)."""
    out = {"model": dataclasses.asdict(model), "search": dataclasses.asdict(search)}
    if train is not None:
        out["train"] = dataclasses.asdict(train)
    return out


def _tuplify(x: Any) -> Any:
    return tuple(_tuplify(v) for v in x) if isinstance(x, list) else x


def config_from_dict(d: dict) -> tuple[ModelConfig, SearchConfig, TrainConfig | None]:
    """Inverse of `config_to_dict`; raises AgentError on unknown or missing fields."""
    try:
        fields = {k: _tuplify(v) for k, v in d["model"].items()}
        fields.setdefault("value_transform", "h")  # checkpoints older than the field used h(x)
        model = ModelConfig(**fields)
        search = SearchConfig(**d.get("search", {}))
        train = (
            TrainConfig(**{k: _tuplify(v) for k, v in d["train"].items()})
            if d.get("train")
            else None
        )
    except (KeyError, TypeError) as e:
        raise AgentError(f"bad agent config: {e}") from e
    return model, search, train


class TrainState(NamedTuple):
    params: Params
    opt_state: Any
    step: Any  # [] int32 update counter


class Batch(NamedTuple):
    """K-step windows sampled from replay (numpy or jax arrays).

    obs:        pytree, leaves [B, ...]: observation at the window start.
    actions:    [B, K] int32; past an episode's end a uniform-random padding action.
    rewards:    [B, K] reward targets of the K unrolled transitions (0 past the end).
    values:     [B, K+1] n-step value targets (0 after termination, bootstrap after truncation).
    policies:   [B, K+1, A] policy targets (uniform past the end, masked by step_mask).
    step_mask:  [B, K+1] 1 where a real decision was taken at that position.
    state_mask: [B, K+1] 1 where a real observation exists (includes the final one).
    legal:      [B, K+1, A] bool valid actions (all True when unknown or past the end).
    extras:     dict name -> [B, K+1, ...] per-step extra targets (edge-padded; use state_mask).
    weights:    [B] importance weights (max 1).
    index:      [B, 2] int64 (episode id, start step) to update priorities.
    """

    obs: PyTree
    actions: Any
    rewards: Any
    values: Any
    policies: Any
    step_mask: Any
    state_mask: Any
    legal: Any
    extras: dict
    weights: Any
    index: Any


class PlanOutput(NamedTuple):
    """Result of `MuZeroModel.plan`.

    action:  [B] int32 chosen action.
    weights: [B, A] search action weights (visit distribution / improved policy).
    value:   [B] root value of the search.
    tree:    the `mctx.Tree` (node index = mctx node index; see `tree_view`).
    """

    action: Any
    weights: Any
    value: Any
    tree: Any


class Unrolled(NamedTuple):
    """The model unrolled K steps along a batch's actions (`MuZeroModel.unroll`).

    hidden:         [B, K+1, ...] hidden states (min-max scaled).
    policy_logits:  [B, K+1, A]
    value_logits:   [B, K+1, V]
    reward_logits:  [B, K, R]
    extras:         dict head -> [B, K+1, ...] outputs of the extra heads on `hidden`.
    """

    hidden: Any
    policy_logits: Any
    value_logits: Any
    reward_logits: Any
    extras: dict


class Checkpoint(NamedTuple):
    params: Params
    opt_state: Any
    config: dict
    counters: dict


@dataclasses.dataclass
class Episode:
    """One finished (or cut) trajectory of T decisions, as stored in replay.

    obs:      pytree, leaves [T+1, ...] (the final observation included).
    actions:  [T] int32
    rewards:  [T] float32
    policies: [T, A] float32 search weights
    values:   [T+1] float32 search root values; values[T] = value of the final observation
              if truncated, 0 if terminated.
    legal:    [T, A] bool or None
    extras:   dict name -> [T+1, ...]
    terminated / truncated: how it ended.
    """

    obs: PyTree
    actions: np.ndarray
    rewards: np.ndarray
    policies: np.ndarray
    values: np.ndarray
    legal: np.ndarray | None = None
    extras: dict = dataclasses.field(default_factory=dict)
    terminated: bool = False
    truncated: bool = False

    @property
    def length(self) -> int:
        return int(len(self.actions))

    @property
    def score(self) -> float:
        return float(np.sum(self.rewards))


LossFn = Callable[[Params, Batch], tuple[Any, dict]]
"""`loss_fn(params, batch) -> (loss, aux)`; aux: scalar metrics plus optional "priorities" [B]."""
