"""A DQN reference: what a tuned DQN-class agent reaches within the classic-control budget.

    .venv/bin/python benchmarks/dqn_reference.py --tasks Acrobot-v1 MountainCar-v0 --seeds 0 1 2 \
        --json benchmarks/results/dqn_reference.json

How far a DQN-class method gets in the classic-control budget (50,000 env steps), as the
yardstick for `fit`'s defaults: DQN as Stable-Baselines3 implements it (Mnih et al. 2015:
Huber loss, a hard target-network copy every `target_update_interval` env steps, linear
epsilon decay over `exploration_fraction` of the run, Adam, gradients clipped at norm 10),
with RL Baselines3 Zoo's tuned hyperparameters for each task (`HYPERPARAMS`,
rl-baselines3-zoo `hyperparams/dqn.yml`). The zoo's runs are longer than the budget (Acrobot
100,000 steps, MountainCar 120,000), so the schedules follow the zoo's length and the budget
is the first 50,000 steps of the zoo's own run. Greedy evaluations as in
`classic_control.py`: 20 episodes every 5,000 env steps, fresh seeds.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import NamedTuple

import gymnasium as gym
import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np
import optax

sys.path.insert(0, str(Path(__file__).resolve().parent))
from classic_control import BUDGET, EVAL_EPISODES, EVAL_EVERY, threshold

# rl-baselines3-zoo hyperparams/dqn.yml; every network is an MLP [256, 256].
HYPERPARAMS: dict[str, dict] = {
    "Acrobot-v1": {"n_timesteps": 100_000, "learning_rate": 6.3e-4, "batch_size": 128,
                   "buffer_size": 50_000, "learning_starts": 0, "gamma": 0.99,
                   "target_update_interval": 250, "train_freq": 4,
                   "gradient_steps": 4,  # the zoo's -1: as many as env steps per rollout
                   "exploration_fraction": 0.12, "exploration_final_eps": 0.1},
    "MountainCar-v0": {"n_timesteps": 120_000, "learning_rate": 4e-3, "batch_size": 128,
                       "buffer_size": 10_000, "learning_starts": 1_000, "gamma": 0.98,
                       "target_update_interval": 600, "train_freq": 16, "gradient_steps": 8,
                       "exploration_fraction": 0.2, "exploration_final_eps": 0.07},
    "CartPole-v1": {"n_timesteps": 50_000, "learning_rate": 2.3e-3, "batch_size": 64,
                    "buffer_size": 100_000, "learning_starts": 1_000, "gamma": 0.99,
                    "target_update_interval": 10, "train_freq": 256, "gradient_steps": 128,
                    "exploration_fraction": 0.16, "exploration_final_eps": 0.04},
}
MAX_GRAD_NORM = 10.0  # SB3's DQN default
EVAL_SEED = 10**6  # evaluation episodes use seeds EVAL_SEED + eval_index * 1000 + episode


class _State(NamedTuple):
    params: hk.Params
    target: hk.Params
    opt: optax.OptState


def _q_net(num_actions: int) -> hk.Transformed:
    return hk.without_apply_rng(hk.transform(
        lambda x: hk.nets.MLP([256, 256, num_actions])(x)))


def _epsilon(step: int, hp: dict) -> float:
    """SB3's linear schedule: 1.0 -> exploration_final_eps over exploration_fraction of the run."""
    frac = min(1.0, step / (hp["exploration_fraction"] * hp["n_timesteps"]))
    return 1.0 + frac * (hp["exploration_final_eps"] - 1.0)


def run_one(task: str, seed: int, budget: int, eval_every: int) -> dict:
    hp = HYPERPARAMS[task]
    env = gym.make(task)
    num_actions = int(env.action_space.n)
    dim = int(np.prod(env.observation_space.shape))
    net = _q_net(num_actions)
    opt = optax.chain(optax.clip_by_global_norm(MAX_GRAD_NORM), optax.adam(hp["learning_rate"]))
    params = net.init(jax.random.PRNGKey(seed), jnp.zeros((1, dim), jnp.float32))
    state = _State(params, params, opt.init(params))
    gamma = hp["gamma"]

    @jax.jit
    def update(state: _State, obs, act, rew, nxt, done):
        def loss_fn(p):
            q = jnp.take_along_axis(net.apply(p, obs), act[:, None], 1)[:, 0]
            target = rew + gamma * (1.0 - done) * net.apply(state.target, nxt).max(1)
            return optax.huber_loss(q, jax.lax.stop_gradient(target)).mean()

        grads = jax.grad(loss_fn)(state.params)
        updates, opt_state = opt.update(grads, state.opt, state.params)
        return state._replace(params=optax.apply_updates(state.params, updates), opt=opt_state)

    greedy = jax.jit(lambda p, x: jnp.argmax(net.apply(p, x), -1))

    cap = hp["buffer_size"]
    buf_obs = np.zeros((cap, dim), np.float32)
    buf_nxt = np.zeros((cap, dim), np.float32)
    buf_act = np.zeros(cap, np.int32)
    buf_rew = np.zeros(cap, np.float32)
    buf_done = np.zeros(cap, np.float32)  # terminated only: a time-limit cut bootstraps
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    size, ptr, evals, solved_at = 0, 0, [], None
    solve = threshold(task)
    t0 = time.perf_counter()
    for step in range(1, budget + 1):
        if rng.random() < _epsilon(step, hp):
            action = int(rng.integers(num_actions))
        else:
            action = int(greedy(state.params, obs[None].astype(np.float32))[0])
        nxt, reward, term, trunc, _ = env.step(action)
        buf_obs[ptr], buf_nxt[ptr], buf_act[ptr] = obs, nxt, action
        buf_rew[ptr], buf_done[ptr] = reward, float(term)
        ptr, size = (ptr + 1) % cap, min(size + 1, cap)
        obs = env.reset()[0] if term or trunc else nxt
        if step > hp["learning_starts"] and step % hp["train_freq"] == 0:
            for _ in range(hp["gradient_steps"]):
                i = rng.integers(size, size=hp["batch_size"])
                state = update(state, buf_obs[i], buf_act[i], buf_rew[i], buf_nxt[i],
                               buf_done[i])
        if step % hp["target_update_interval"] == 0:
            state = state._replace(target=state.params)
        if step % eval_every == 0:
            mean = _evaluate(task, greedy, state.params, EVAL_SEED + len(evals) * 1000)
            evals.append({"env_steps": step, "eval_mean": mean})
            print(
                json.dumps({"task": task, "seed": seed, **evals[-1]}), file=sys.stderr, flush=True
            )
            if solved_at is None and solve is not None and mean >= solve:
                solved_at = step
    env.close()
    return {"task": task, "seed": seed, "env_steps_to_solve": solved_at,
            "best_eval_mean": max(e["eval_mean"] for e in evals), "evals": evals,
            "wall_time_s": round(time.perf_counter() - t0, 1)}


def _evaluate(task: str, greedy, params, seed: int) -> float:
    env = gym.make(task)
    returns = []
    for ep in range(EVAL_EPISODES):
        obs, _ = env.reset(seed=seed + ep)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(int(greedy(params, obs[None].astype(np.float32))[0]))
            total, done = total + float(r), term or trunc
        returns.append(total)
    env.close()
    return float(np.mean(returns))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", nargs="+", default=["Acrobot-v1", "MountainCar-v0"],
                   choices=sorted(HYPERPARAMS))
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--budget", type=int, default=BUDGET)
    p.add_argument("--eval-every", type=int, default=EVAL_EVERY)
    p.add_argument("--json", type=Path)
    args = p.parse_args()
    runs = [run_one(t, s, args.budget, args.eval_every) for t in args.tasks for s in args.seeds]
    out: dict = {"budget_env_steps": args.budget, "eval_episodes": EVAL_EPISODES,
                 "hyperparams": {t: HYPERPARAMS[t] for t in args.tasks}, "tasks": {}}
    for task in args.tasks:
        mine = [r for r in runs if r["task"] == task]
        steps = [r["env_steps_to_solve"] for r in mine]
        out["tasks"][task] = {
            "solve_score": threshold(task),
            "seeds_solved": sum(s is not None for s in steps),
            "median_best_eval_mean": statistics.median(r["best_eval_mean"] for r in mine),
            "seeds": mine,
        }
    text = json.dumps(out, indent=1)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
