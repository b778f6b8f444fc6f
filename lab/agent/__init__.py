"""lab.agent: generic MuZero on mctx, dm-haiku and optax (no simulator imports).

Public API (shapes: B batch, K unroll steps, A actions, N = simulations + 1 tree nodes):

  Types (`lab.agent.types`)
    ModelConfig(num_actions, backbone="mlp"|"resnet"|"efficientzero", latent_dim, hidden_sizes,
                channels, repr_blocks, dyn_blocks, pred_blocks, ..., value_transform,
                support_bound, value_support, reward_support, discount)
    SearchConfig(policy="muzero"|"gumbel", num_simulations, max_depth, dirichlet_fraction,
                 dirichlet_alpha, pb_c_init, pb_c_base, max_num_considered_actions, gumbel_scale,
                 explore_epsilon, explore_when_flat, explore_flat_policy, explore_imitate,
                 explore_mu, explore_max_repeat)
    TrainConfig(unroll_steps, td_steps, batch_size, learning_rate, ..., replay_ratio,
                num_envs, max_env_steps, eval_every, eval_episodes, solve_score, seed)
    TrainState(params, opt_state, step); Batch (see its docstring: obs, actions [B,K],
    rewards [B,K], values [B,K+1], policies [B,K+1,A], step_mask, state_mask [B,K+1],
    legal [B,K+1,A], extras {name: [B,K+1,...]}, weights [B], index [B,2]);
    PlanOutput(action [B], weights [B,A], value [B], tree); Unrolled(hidden [B,K+1,...],
    policy_logits [B,K+1,A], value_logits [B,K+1,V], reward_logits [B,K,R], extras);
    Episode; Checkpoint(params, opt_state, config, counters); CheckpointError; AgentError.

  Model
    model = MuZeroModel(ModelConfig(...), SearchConfig(...), representation=None,
                        prediction=None, dynamics=None, heads={"name": factory})
      (factories are zero-arg callables returning haiku modules; see lab.agent.networks)
    params = model.init(rng, obs_batch)            # obs: pytree, leaves [B, ...]
    model.initial_inference(params, obs) / model.recurrent_inference(params, hidden, action)
    model.plan(params, rng, obs, invalid_actions=None, *, temperature=1.0,
               dirichlet_fraction=None, search=None) -> PlanOutput    # jitted
    model.unroll(params, batch) -> Unrolled;  model.apply_head(params, name, hidden)
    model.project(params, hidden) -> (z [B,P], predicted z [B,P])  # ModelConfig.projection_dim P
    model.value(params, obs) -> [B]                 # jitted
  Trees:   tree_view(tree, batch_index=0) -> TreeView; tree_depth(tree, batch_index=0) -> int;
           decode_node(model, params, tree, node, head_name, batch_index=0)
  Supports: h_transform, h_inverse, symlog, symexp, two_hot, from_two_hot,
           scalar_to_support(x, S, transform, bound), logits_to_scalar(logits, S, transform,
           bound), auto_bound(reward_scale, discount); model.to_support / model.to_scalar use
           the ModelConfig's transform and bound (config.bound()); model.adapt_support(scale)
           fixes an auto bound (fit calls it with random_probe(env_fn).scale, before training)
  Exploration (`lab.agent.explore`): extended_epsilon(state, draws, actions, epsilon, legal),
           Explorer(num_actions, seed, env_ids) (the actor's; off when temperature is 0):
           explorer(actions, invalid, search, temperature, obs), observe(returns, envs),
           new_episodes(envs), signal, flat_rate(search), elites, imitated(env, ret)
  Spaces (`lab.agent.spaces`): default_obs_fn(space) -> one-hot codes (one_hot) for
           categorical observation spaces (Discrete, MultiDiscrete, MultiBinary, Tuples of
           them), else None; fit uses it when given no obs_fn
  Probe (`lab.agent.probe`): random_probe(env_fn, steps=1000, seed, mask_fn) ->
           RandomProbe(scale, returns, constant_reward).flat; fit runs it before training
  Loss:    muzero_loss_terms(model, unrolled, batch, train_cfg) -> LossTerms (per-sample [B]);
           muzero_loss(model, params, batch, train_cfg) -> (loss, aux); l2_penalty;
           weighted_mean; make_muzero_loss(model, cfg) -> loss_fn(params, batch);
           consistency_loss(model, params, unrolled, batch) -> [B] (TrainConfig's
           consistency_weight > 0 adds it: unrolled hidden states pulled towards the encoding
           of the real observations ahead, batch.extras["next_obs"] [B, K, ...]; through
           the projector and predictor when ModelConfig.projection_dim > 0; a cosine, or
           with TrainConfig.consistency_metric "mse" the mean squared error; fit turns the
           mse on at consistency_when_flat where its random probe finds the task flat)
  Learner: make_optimizer(cfg); Learner(model, cfg, loss_fn=None); learner.init(rng, obs)
           -> TrainState; learner.update(state, batch) -> (state, metrics)   # jitted, donating
           learner.update_many(state, batches [U, B, ...]) -> U updates in one call (lax.scan)
  Replay:  ReplayBuffer(num_actions, unroll_steps, td_steps, discount, capacity, alpha, beta,
           seed, next_obs=False).add(Episode) / .sample(B, value_fn=None,
           reanalyse_fraction=0.0) -> Batch / .update_priorities(batch.index, priorities);
           n_step_targets; importance_weights (next_obs: batches carry extras["next_obs"])
  Acting:  Actor(model, vector_env | EnvList, seed, obs_fn, targets_fn, mask_fn, env_offset)
           .step(params, rng, temperature) -> [Episode] (one batched search per round, per-env
           seeds and keys); evaluate(model, params, env_fn, episodes, ...) -> returns;
           make_vector_env(env_fn, n); LocalActing(actor, overlap=False): the in-process
           transport (overlap=True steps the next round in a thread while the learner
           updates, one round of parameters behind)
  Loop (lab.agent.loop): Loop(acting, learner, replay, state, cfg, LoopHooks).run() -- the
           one act -> replay -> learn loop; acting = anything with num_envs,
           publish(params, version), collect(rng, temperature) -> Rollout, close()
  Loop:    fit(model, env_fn, TrainConfig, loss_fn=None, learner=None, eval_env_fn=None,
               obs_fn=None, targets_fn=None, mask_fn=None, control=None, on_metrics=None,
               on_params=None, out_dir=None, resume=None, progress=True,
               max_episode_steps=None) -> FitResult(state, env_steps, updates, best_score,
               solved_env_steps, history, wall_time)
           hooks take ONE env's obs / info (no batch axis): obs_fn(obs) -> pytree,
           targets_fn(info) -> {name: array} (stored per observation, T+1 per episode),
           mask_fn(info) -> bool [A] valid actions; out_dir gets best.npz, last.npz and
           metrics.jsonl
           TrainControl(): pause(), resume(), stop(), paused, stopped, wait_if_paused(),
           status() -> dict
  Checkpoints: save_checkpoint(path, params, opt_state, config, counters);
           load_checkpoint(path, params_template=None, opt_state_template=None) -> Checkpoint

Defaults: what `fit` uses when a task gives only its action count (ModelConfig(num_actions=A),
SearchConfig(), TrainConfig()); they hold across discrete Gymnasium tasks, not only CartPole
(`benchmarks/classic_control.py`; tests/agent/test_defaults.py checks this list):
  ModelConfig  value_transform="symlog" support_bound=None value_support=60 reward_support=60
               discount=0.99
      symlog two-hot supports (DreamerV3): 121 bins over symlog(x) in [-b, b], where fit sizes
      b to the task before training: ceil(symlog(4 r / (1 - discount))), r the largest |reward|
      of 1,000 random steps (support.auto_bound: 6 for rewards up to 1, 13 up to 1000), so
      values of any scale fit with a relative resolution and no tuning per task, and the bins
      go to values the task can produce. A fixed bound of 12 left CartPole ~23 bins and 2 seeds
      of 5 that stay solved (the auto bound: 3 of 5, median 15,000; benchmarks/README.md,
      eighth session);
      discount 0.99 (horizon ~100 steps) suits episodes of a few hundred steps.
  SearchConfig policy="muzero" num_simulations=30 dirichlet_fraction=0.25 dirichlet_alpha=0.3
               q_floor=0.0 explore_epsilon=0.0 explore_when_flat=1.0
               explore_flat_policy="linear" explore_imitate=1.0 explore_mu=2.0
               explore_max_repeat=100
      q_floor > 0 makes Q spreads below q_floor x (1 + |V|) within a node ties (off: 0.01
      slowed CartPole; benchmarks/README.md, "the search collapse at initialisation");
      an explore_epsilon of 0.2 makes an env start, with that probability a step while
      acting, an option that repeats one random action for n ~ zeta(2) steps (ez-greedy):
      per-step noise cannot swing Acrobot up or rock MountainCar, repeated actions can. Off
      by default: it cost CartPole its solves (5 seeds); on Acrobot (seed 0, 50k steps) it
      learns with or without it, and MountainCar is never solved either way.
      explore_anneal (True) fades it with the temperature. While an actor's last 20 finished
      episodes all returned the worst return it has seen (no reward signal yet: Acrobot and
      MountainCar time out at their worst return until the goal is reached), each new episode
      is, with probability explore_when_flat, played by a random linear policy of the
      standardised observation (with the default policy "linear"; "options" gives the option
      rate instead), and half of those replay, with noise, a random policy that once beat the worst
      return; the rate fades to 0 as half the episodes come to beat it. CartPole's returns
      beat its first episodes, so it never explores this way. A random policy of the state can
      pump energy where options cannot: MountainCar learns with it (options: -200 on every
      seed; benchmarks/README.md, ninth session). A random-policy episode that beat the worst
      return is imitated: its policy targets become the actions it took (explore_imitate, the
      share; 0 keeps the search's near-uniform targets), so the agent follows the rare
      successes before its value has learnt them (Acrobot, 5 seeds: all beat random clearly
      with it, three without; benchmarks/README.md, tenth session).
      Greedy evaluation never explores.
  TrainConfig  unroll_steps=5 td_steps=50 batch_size=128 learning_rate=0.003 value_weight=0.5
               replay_ratio=1.0 reanalyse_fraction=0.5 priority_alpha=0.6 num_envs=8
               warmup_env_steps=1000 temperature_schedule=((0.0,1.0),(0.5,0.5),(0.75,0.25))
               consistency_weight=0.0 consistency_when_flat=20.0
      50-step targets carry a rare success's return 50 steps back at once; B/2 x (K+1)
      distinct bootstrap values of each batch are recomputed with the latest parameters
      (reanalysis: half the windows' worth, spread over more windows where some reach past
      their episode's end); one update per env step (0.5 solved no CartPole seed,
      benchmarks/README.md); priorities |v - z|^0.6, prioritised replay's published exponent
      (CartPole, 5 seeds: two stay solved with 0.6 or 1.0; median first solve 9,000 env
      steps against 10,000).
      Where 1,000 random steps (lab.agent.probe, the probe that sizes the support) give one
      reward throughout and one return for every episode they finish, the value and reward
      targets say nothing about the dynamics until a goal is found; there fit's own loss adds
      EfficientZero's temporal consistency as a mean squared error at consistency_when_flat,
      so the dynamics is grounded in the real successor states (fit.flat_consistency; a
      consistency_weight of your own takes its place; a consistency_when_flat of 0 turns it off).
      Flat: Acrobot, MountainCar; not CartPole, whose random returns differ and which this
      loss slows (5 seeds at 20: 1 stays solved in 15,000 steps), nor the toy-text tasks. Acrobot at 20 reaches -100 on 5 seeds of
      5 (median 20,000 env steps; without it none of 5), MountainCar gains on 3 of 3
      (benchmarks/README.md, fifteenth session).
      An env with no time limit of its own (CliffWalking-v1, a hand-made env) has its
      episodes cut, as truncation, at 1,000 steps in training and evaluation (fit's and
      evaluate's max_episode_steps, None by default; lab.agent.episode_cap): otherwise one
      episode can take the whole budget and a greedy policy stuck at a wall never returns.

A custom loss with an extra head and extra per-step targets (targets_fn(info) returned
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
"""

from lab.agent.actor import Actor, evaluate, make_vector_env, split_info
from lab.agent.checkpoint import FORMAT_VERSION, load_checkpoint, save_checkpoint
from lab.agent.control import TrainControl
from lab.agent.fit import FitResult, fit
from lab.agent.learner import Learner, make_optimizer
from lab.agent.loss import (
    LossTerms,
    consistency_loss,
    l2_penalty,
    make_muzero_loss,
    muzero_loss,
    muzero_loss_terms,
    weighted_mean,
)
from lab.agent.model import Inference, MuZeroModel, scale_gradient
from lab.agent.networks import min_max_scale
from lab.agent.replay import ReplayBuffer, importance_weights, n_step_targets
from lab.agent.search import run_search
from lab.agent.support import (
    auto_bound,
    from_two_hot,
    h_inverse,
    h_transform,
    logits_to_scalar,
    scalar_to_support,
    symexp,
    symlog,
    two_hot,
)
from lab.agent.tree import TreeView, decode_node, node_embedding, tree_depth, tree_view
from lab.agent.types import (
    AgentError,
    Batch,
    Checkpoint,
    CheckpointError,
    Episode,
    LossFn,
    ModelConfig,
    PlanOutput,
    SearchConfig,
    TrainConfig,
    TrainState,
    Unrolled,
    config_from_dict,
    config_to_dict,
)

__all__ = [
    "FORMAT_VERSION",
    "Actor",
    "AgentError",
    "Batch",
    "Checkpoint",
    "CheckpointError",
    "Episode",
    "FitResult",
    "Inference",
    "Learner",
    "LossFn",
    "LossTerms",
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
    "config_from_dict",
    "config_to_dict",
    "consistency_loss",
    "decode_node",
    "evaluate",
    "auto_bound",
    "fit",
    "from_two_hot",
    "h_inverse",
    "h_transform",
    "importance_weights",
    "l2_penalty",
    "load_checkpoint",
    "logits_to_scalar",
    "make_muzero_loss",
    "make_optimizer",
    "make_vector_env",
    "min_max_scale",
    "muzero_loss",
    "muzero_loss_terms",
    "n_step_targets",
    "node_embedding",
    "run_search",
    "save_checkpoint",
    "scalar_to_support",
    "scale_gradient",
    "split_info",
    "symexp",
    "symlog",
    "tree_depth",
    "tree_view",
    "two_hot",
    "weighted_mean",
]
