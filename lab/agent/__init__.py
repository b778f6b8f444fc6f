"""lab.agent: MuZero for any discrete Gymnasium task, on mctx, dm-haiku and optax.

It knows nothing of the simulator: an observation is any pytree of arrays, an action an index.
Shapes: B batch, K unroll steps, A actions, N = simulations + 1 tree nodes.

    model = MuZeroModel(ModelConfig(num_actions=A), SearchConfig())
    result = fit(model, lambda: gym.make("CartPole-v1"), TrainConfig(max_env_steps=15_000),
                 out_dir="runs/cartpole")            # best.npz, last.npz, metrics.jsonl
    returns = evaluate(model, result.state.params, env_fn, episodes=20)

Configs (`lab.agent.types`): `ModelConfig` (backbone "mlp" | "resnet" | "efficientzero",
sizes, symlog or h(x) categorical supports, discount), `SearchConfig` (mctx "muzero" or
"gumbel", simulations, Dirichlet noise, PUCT constants), `TrainConfig` (unroll K, n-step
targets, batch, optimiser, replay ratio, prioritised replay, reanalysis, envs, budget,
evaluation). Their defaults are what `fit` uses on a task that gives only its action count.

Pieces, for a loop of your own or a custom loss:
  MuZeroModel(config, search, representation=None, prediction=None, dynamics=None,
              heads={"name": factory}).init / plan(params, rng, obs, invalid_actions) ->
              PlanOutput / unroll(params, batch) -> Unrolled / apply_head(params, name, h)
  muzero_loss_terms(model, unrolled, batch, cfg) -> per-sample [B] terms; weighted_mean;
              l2_penalty; make_muzero_loss(model, cfg) -> loss_fn(params, batch)
  Learner(model, cfg, loss_fn=None).init(rng, obs) -> TrainState; .update(state, batch);
              .with_schedule(cfg) (another lr schedule, the same compiled updates)
  ReplayBuffer(num_actions, unroll_steps, td_steps, discount, ...).add(Episode) /
              .sample(B) -> Batch / .update_priorities(index, priorities)
  Actor(model, envs, seed, obs_fn, targets_fn, mask_fn).step(params, rng, temperature)
  TrainControl(): pause / resume / stop a `fit` from another thread
  save_checkpoint / load_checkpoint (one npz, no pickle; CheckpointError on a bad file)
  tree_view(tree) -> TreeView; tree_depth(tree); decode_node(model, params, tree, node, head)

A custom loss with an extra head and extra per-step targets (targets_fn(info) returns
{"pose_target": [3]}; the batch carries it as extras["pose_target"] [B, K+1, 3]):

    model = MuZeroModel(cfg, heads={"pose": lambda: hk.nets.MLP([64, 3], name="pose")})
    def loss_fn(params, batch):
        un = model.unroll(params, batch)
        terms = muzero_loss_terms(model, un, batch, train_cfg)
        err = jnp.sum((un.extras["pose"] - batch.extras["pose_target"]) ** 2, -1)  # [B, K+1]
        pose = jnp.sum(err * batch.state_mask, 1) / jnp.sum(batch.state_mask, 1)
        loss = weighted_mean(terms.total + 0.5 * pose, batch)
        loss += train_cfg.weight_decay * l2_penalty(params)
        return loss, {"pose_loss": jnp.mean(pose), "priorities": terms.priorities}
    fit(model, env_fn, train_cfg, loss_fn=loss_fn, targets_fn=..., obs_fn=..., mask_fn=...)

docs/toolkit.md walks through it; the submodules hold the rest (supports, search, probe,
`lab.agent.flat_tasks`, Ray acting).
"""

from lab.agent.actor import Actor, evaluate
from lab.agent.checkpoint import load_checkpoint, save_checkpoint
from lab.agent.control import TrainControl
from lab.agent.fit import FitResult, fit
from lab.agent.learner import Learner
from lab.agent.loss import l2_penalty, make_muzero_loss, muzero_loss_terms, weighted_mean
from lab.agent.model import MuZeroModel
from lab.agent.replay import ReplayBuffer
from lab.agent.tree import TreeView, decode_node, tree_depth, tree_view
from lab.agent.types import (
    AgentError,
    Batch,
    CheckpointError,
    ConfigError,
    Episode,
    ModelConfig,
    PlanOutput,
    SearchConfig,
    TrainConfig,
    TrainState,
    Unrolled,
)

__all__ = [
    "Actor",
    "AgentError",
    "Batch",
    "CheckpointError",
    "ConfigError",
    "Episode",
    "FitResult",
    "Learner",
    "ModelConfig",
    "MuZeroModel",
    "PlanOutput",
    "ReplayBuffer",
    "SearchConfig",
    "TrainConfig",
    "TrainControl",
    "TrainState",
    "TreeView",
    "Unrolled",
    "decode_node",
    "evaluate",
    "fit",
    "l2_penalty",
    "load_checkpoint",
    "make_muzero_loss",
    "muzero_loss_terms",
    "save_checkpoint",
    "tree_depth",
    "tree_view",
    "weighted_mean",
]
