"""Shared types of `lab.agent`: configs, train state, batches, plans and unrolls.

Shapes use B = batch, K = unroll steps, A = actions, N = search nodes, V / R = value / reward
support bins (2 * support_size + 1). Observations are pytrees (an array or a dict of arrays).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, NamedTuple

import numpy as np

from lab.agent.support import auto_bound
from lab.fields import ConfigError as _ConfigError
from lab.fields import check_fields

Params = Any  # haiku params: dict[str, dict[str, Array]]
PyTree = Any


class CheckpointError(ValueError):
    """A checkpoint file is missing, corrupt, truncated, of another version or mismatched
    (a ValueError, so `lab` CLIs print it as one line)."""


class AgentError(ValueError):
    """Bad argument or configuration given to `lab.agent`."""


class ConfigError(AgentError, _ConfigError):
    """A config field of `lab.agent` has the wrong type or is out of range; the message names
    the field and its range (an AgentError, and a `lab.fields.ConfigError`)."""


BIG = 10**9  # counts (steps, updates, capacity) no run on any machine reaches
# Every field's range: what a workstation or a GPU can run, not what none can.
MODEL_RANGES = {
    "num_actions": (1, 100_000), "backbone": ("mlp", "resnet", "efficientzero"),
    "latent_dim": (1, 8192), "hidden_sizes": (1, 8192), "channels": (1, 1024),
    "repr_blocks": (0, 64), "dyn_blocks": (0, 64), "pred_blocks": (0, 64),
    "head_channels": (1, 1024), "head_hidden": (1, 8192), "action_channels": (1, 1024),
    "value_transform": ("symlog", "h"), "support_bound": (1e-6, 1e6),
    "value_support": (1, 1000), "reward_support": (1, 1000), "discount": (1e-6, 1.0),
}
SEARCH_RANGES = {
    "policy": ("muzero", "gumbel"), "num_simulations": (1, 4096), "max_depth": (1, 4096),
    "dirichlet_fraction": (0.0, 1.0), "dirichlet_alpha": (1e-6, 1e3), "pb_c_init": (0.0, 1e3),
    "pb_c_base": (1.0, 1e9), "max_num_considered_actions": (1, 100_000),
    "gumbel_scale": (0.0, 1e3),
}
TRAIN_RANGES = {
    "unroll_steps": (1, 50), "td_steps": (1, 10_000), "batch_size": (1, 65_536),
    "learning_rate": (0.0, 10.0), "warmup_steps": (0, BIG), "decay_steps": (0, BIG),
    "end_lr_fraction": (0.0, 1.0), "max_grad_norm": (1e-9, 1e6), "weight_decay": (0.0, 1.0),
    "adamw_decay": (0.0, 1.0), "value_weight": (0.0, 1e6), "reward_weight": (0.0, 1e6),
    "policy_weight": (0.0, 1e6), "consistency_weight": (0.0, 1e6),
    "buffer_capacity": (1, 100_000_000), "priority_alpha": (0.0, 10.0),
    "priority_beta": (0.0, 10.0), "reanalyse_fraction": (0.0, 1.0), "num_envs": (1, 4096),
    "replay_ratio": (0.0, 1000.0), "warmup_env_steps": (0, BIG), "max_env_steps": (1, BIG),
    "eval_every": (1, BIG), "eval_episodes": (1, 100_000), "solve_score": (-1e30, 1e30),
    "checkpoint_every": (0, BIG), "log_every": (1, BIG), "updates_per_call": (1, 1024),
    "max_updates_per_decision": (0.0, 1e6), "log_every_updates": (0, BIG), "seed": (0, 2**32 - 1),
}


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
    # (support.auto_bound, from the largest reward of fit's random probe), so the bins go to
    # returns the task can produce. "h" is MuZero's h(x) on the integers [-S, S] (no bound).
    value_transform: str = "symlog"
    support_bound: float | None = None
    value_support: int = 60
    reward_support: int = 60
    discount: float = 0.99  # horizon ~100 steps: suits classic control's 200-500-step caps

    def __post_init__(self) -> None:
        check_fields(self, MODEL_RANGES, ConfigError, "ModelConfig")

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

    def __post_init__(self) -> None:
        check_fields(self, SEARCH_RANGES, ConfigError, "SearchConfig")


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
    # > 0: unrolled hidden states are pulled (mean squared error) towards the encoding of the
    # real later observations (EfficientZero's temporal consistency; the replay carries them)
    consistency_weight: float = 0.0
    # fit only: the aids for tasks that random play finds flat (`lab.agent.flat_tasks`:
    # random-policy exploration, imitation of its successes, and the consistency loss)
    flat_task_aids: bool = True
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
        check_fields(self, TRAIN_RANGES, ConfigError, "TrainConfig")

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
        model = ModelConfig(**{k: _tuplify(v) for k, v in d["model"].items()})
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
