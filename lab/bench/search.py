"""Time jitted MuZero planning (mctx search) for the CartPole MLP and an NTS-sized network.

Each row: one jitted `MuZeroModel.plan` call after warm-up (ms_p50 / ms_p90 over repeats),
and beside it `net_ms_p50`: the raw network time of one representation + `simulations`
recurrent calls (jitted, same batch), so the search overhead shows.
"""

from __future__ import annotations

import argparse
import time
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from lab.agent import ModelConfig, MuZeroModel, SearchConfig

MODELS = {
    # The benchmarks/cartpole.py network.
    "cartpole_mlp": (
        ModelConfig(
            num_actions=2, latent_dim=64, hidden_sizes=(64,), value_support=20, reward_support=5
        ),
        (4,),
    ),
    # NTS-sized: hidden state 16x16x64, dynamics of 8 residual blocks, 10x10 goal cells.
    "nts_resnet": (
        ModelConfig(
            num_actions=100,
            backbone="resnet",
            channels=64,
            repr_blocks=2,
            dyn_blocks=8,
            pred_blocks=1,
            head_channels=8,
            head_hidden=64,
            action_channels=8,
            value_support=20,
            reward_support=10,
        ),
        (16, 16, 4),
    ),
    # For comparison: a quarter of the channels and half the dynamics blocks.
    "nts_lite": (
        ModelConfig(
            num_actions=100,
            backbone="resnet",
            channels=32,
            repr_blocks=1,
            dyn_blocks=4,
            pred_blocks=1,
            head_channels=8,
            head_hidden=64,
            action_channels=8,
            value_support=20,
            reward_support=10,
        ),
        (16, 16, 4),
    ),
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--models", nargs="+", default=["cartpole_mlp", "nts_resnet"], choices=list(MODELS)
    )
    p.add_argument(
        "--policies", nargs="+", default=["muzero", "gumbel"], choices=["muzero", "gumbel"]
    )
    p.add_argument("--batches", nargs="+", type=int, default=[1, 16])
    p.add_argument("--simulations", type=int, default=30)
    p.add_argument(
        "--budget-s",
        type=float,
        default=4.0,
        help="time spent measuring each row (3 to 50 repeats)",
    )


def _time(fn: Callable[[], Any], budget_s: float) -> list[float]:
    jax.block_until_ready(fn())  # compile
    jax.block_until_ready(fn())  # warm
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    times = [first]
    for _ in range(int(np.clip(budget_s / max(first, 1e-6), 3, 50)) - 1):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    return [1000.0 * t for t in times]


def _net_fn(model: MuZeroModel, simulations: int):
    def net(params, obs):
        h = model.initial_inference(params, obs).hidden

        def body(i, carry):
            h, acc = carry
            out = model.recurrent_inference(params, h, jnp.full((h.shape[0],), i % 2, jnp.int32))
            return out.hidden, acc + out.value

        return jax.lax.fori_loop(0, simulations, body, (h, jnp.zeros(h.shape[0])))

    return jax.jit(net)


def run(args: argparse.Namespace) -> dict:
    results = []
    for name in args.models:
        cfg, obs_shape = MODELS[name]
        for batch in args.batches:
            obs = jnp.asarray(np.random.default_rng(0).random((batch, *obs_shape)), jnp.float32)
            model = MuZeroModel(cfg)
            params = model.init(jax.random.PRNGKey(0), obs)
            net = _net_fn(model, args.simulations)
            net_ms = _time(lambda net=net, params=params, obs=obs: net(params, obs), args.budget_s)
            for policy in args.policies:
                search = SearchConfig(policy=policy, num_simulations=args.simulations)
                rng = jax.random.PRNGKey(1)
                ms = _time(
                    lambda model=model, params=params, rng=rng, obs=obs, search=search: (
                        model.plan(params, rng, obs, search=search).action
                    ),
                    args.budget_s,
                )
                results.append(
                    {
                        "model": name,
                        "policy": policy,
                        "batch": batch,
                        "simulations": args.simulations,
                        "ms_p50": round(float(np.percentile(ms, 50)), 3),
                        "ms_p90": round(float(np.percentile(ms, 90)), 3),
                        "net_ms_p50": round(float(np.percentile(net_ms, 50)), 3),
                        "repeats": len(ms),
                    }
                )
    return {"backend": jax.default_backend(), "device": str(jax.devices()[0]), "results": results}
