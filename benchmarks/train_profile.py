"""Where NTS training time goes: one decision and one update of a config, part by part.

    .venv/bin/python benchmarks/train_profile.py --config small --json benchmarks/train_profile.json
    .venv/bin/python benchmarks/train_profile.py --set slam_steps=all --set map_memory=False

Decision: preprocessing, SLAM targets, a batch-1 search, a per-env batched search over N envs
(per decision), one env step. Update (batch B): replay sampling, host->device copy, the
jitted update (loss + grad + Adam), U updates fused in one `update_many` call (per update),
the priorities' device->host copy, their write-back; the SLAM head's share of the gradient;
the exact phase-decomposed transposed convolution against haiku's. Medians in ms.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import jax
import jax.numpy as jnp
import numpy as np


def _median_ms(fn, repeats: int) -> float:
    jax.block_until_ready(fn())  # compile / warm
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    return round(1000.0 * float(np.median(times)), 2)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default="small")
    p.add_argument("--decisions", type=int, default=40)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--json", default=None)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override an NTS setting, e.g. --set slam_steps=all")
    args = p.parse_args()

    from lab.agent import Learner, MuZeroModel, ReplayBuffer
    from lab.agent.actor import Actor, EnvList
    from lab.env import ExplorationEnv
    from lab.nts import model as nts_model
    from lab.nts.config import make_config, parse_overrides
    from lab.nts.loss import make_nts_loss, slam_step_index
    from lab.nts.preprocess import preprocess
    from lab.nts.trainer import NTSInputs, SlamTargetsFn, goal_mask

    overrides = parse_overrides(args.set)
    cfg = make_config(args.config, **overrides)
    model = nts_model.build_model(cfg)
    tcfg = nts_model.train_config(cfg, 1000)
    learner = Learner(model, tcfg, make_nts_loss(model, cfg, tcfg))
    params = nts_model.init_params(model, cfg, 0)
    out: dict = {"config": cfg.name, "overrides": overrides, "backend": jax.default_backend(),
                 "load_average": round(os.getloadavg()[0], 2), "decision_ms": {}, "update_ms": {}}

    # -- one decision, part by part (one env, batch-1 search as the old trainer did)
    env = ExplorationEnv("train", goals=cfg.goals, frame_size=cfg.frame_size)
    targets = SlamTargetsFn(cfg)
    obs, info = env.reset(seed=1)
    parts: dict[str, list] = {k: [] for k in ("preprocess", "targets", "search_b1", "env_step")}
    rng = jax.random.PRNGKey(0)
    for i in range(args.decisions):
        t0 = time.perf_counter()
        x = preprocess(obs, info, cfg)
        t1 = time.perf_counter()
        targets(info)
        t2 = time.perf_counter()
        rng, key = jax.random.split(rng)
        plan = model.plan(params, key, x[None], ~goal_mask(info)[None], temperature=1.0)
        action = int(np.asarray(plan.action)[0])
        t3 = time.perf_counter()
        obs, _, _, trunc, info = env.step(action)
        t4 = time.perf_counter()
        if i >= 2:
            for k, dt in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
                parts[k].append(dt)
        if trunc:
            obs, info = env.reset(seed=100 + i)
    out["decision_ms"] = {k: round(1000 * float(np.median(v)), 2) for k, v in parts.items()}
    n = cfg.num_envs
    envs = EnvList([NTSInputs(ExplorationEnv("train", goals=cfg.goals, frame_size=cfg.frame_size),
                              cfg) for _ in range(n)])
    actor = Actor(model, envs, seed=0, targets_fn=targets, mask_fn=goal_mask)
    episodes, times = [], []
    for i in range(max(args.decisions, 60)):
        t0 = time.perf_counter()
        rng, key = jax.random.split(rng)
        episodes += actor.step(params, key)
        if i >= 2:
            times.append(time.perf_counter() - t0)
    out["decision_ms"][f"actor_round_{n}_envs_per_decision"] = round(
        1000 * float(np.median(times)) / n, 2)
    net_obs = np.stack([np.asarray(o) for o in actor._obs])
    invalid = actor._invalid()
    keys = jax.random.split(rng, n)
    out["decision_ms"][f"search_{n}_envs_per_decision"] = round(_median_ms(
        lambda: actor._plan(params, keys, net_obs, invalid, 1.0, 0.0), args.repeats) / n, 2)
    actor.close()
    env.close()

    # -- one update, part by part
    replay = ReplayBuffer(cfg.num_actions, cfg.unroll_steps, cfg.td_steps, cfg.discount, seed=0)
    for ep in episodes or []:
        replay.add(ep)
    if not replay.num_episodes:
        raise SystemExit("no episode finished: raise --decisions")
    b = cfg.batch_size
    u = max(1, round(cfg.replay_ratio * n))
    state = learner.init_from_params(params)
    batch = replay.sample(b)
    dev = jax.device_put(batch._replace(index=None))
    upd = out["update_ms"]
    upd["sample"] = _median_ms(lambda: replay.sample(b), args.repeats)
    upd[f"sample_many_{u}_per_update"] = round(_median_ms(lambda: replay.sample_many(u, b),
                                                          args.repeats) / u, 2)
    value_fn = lambda o: model.value(params, o)  # noqa: E731
    frac = tcfg.reanalyse_fraction
    upd[f"sample_many_{u}_reanalysed_{frac}_per_update"] = round(_median_ms(
        lambda: replay.sample_many(u, b, value_fn, frac), args.repeats) / u, 2)
    # the share of the first R windows' bootstrap positions that exist and are distinct: what
    # reanalysing those windows alone (the code before the sixth session) refreshed per slot
    k1, r = cfg.unroll_steps + 1, round(frac * b)
    shares = []
    for _ in range(50):
        ix = replay.sample(b).index[:r]
        pos = {(int(e), int(i)) for e, t in ix
               for i in replay._store[int(e)].boot[t:t + k1]
               if i < replay._store[int(e)].episode.length}
        shares.append(len(pos) / (r * k1))
    out["reanalysis_useful_share_first_R_windows"] = round(float(np.mean(shares)), 3)
    upd["host_to_device"] = _median_ms(lambda: jax.device_put(batch._replace(index=None)),
                                       args.repeats)
    loss_grad = jax.jit(jax.grad(lambda p, x: learner.loss_fn(p, x)[0]))
    upd["update_plain_jit"] = _median_ms(lambda: loss_grad(state.params, dev), args.repeats)
    holder = {"s": state}

    def one():
        holder["s"], m = learner.update(holder["s"], dev)
        return m["loss"]

    upd["update_whole_jit"] = _median_ms(one, args.repeats)
    many = jax.device_put(replay.sample_many(u, b)._replace(index=None))

    def fused():
        holder["s"], m = learner.update_many(holder["s"], many)
        return m["loss"]

    upd[f"update_many_{u}_per_update"] = round(_median_ms(fused, args.repeats) / u, 2)
    _, m = learner.update(holder["s"], dev)
    prios = m["priorities"]
    upd["priorities_to_host"] = _median_ms(lambda: np.asarray(prios + 0), args.repeats)
    upd["write_priorities"] = _median_ms(
        lambda: replay.update_priorities(batch.index, np.asarray(prios)), args.repeats)
    upd["learner_compiles"] = learner.compiles
    decodes = int(slam_step_index(b, cfg.unroll_steps, cfg.slam_steps).size)
    h = jnp.zeros((decodes, cfg.hidden_size, cfg.hidden_size,
                   cfg.hidden_channels + cfg.memory_channels))

    def head_sum(pp, hh):
        return sum(jnp.sum(x) for x in jax.tree_util.tree_leaves(
            model.apply_head(pp, nts_model.SLAM, hh)))

    head_grad = jax.jit(jax.grad(head_sum))
    upd["slam_head_grad"] = _median_ms(lambda: head_grad(params, h), args.repeats)
    upd["slam_head_decodes"] = decodes
    plain = MuZeroModel(model.config, model.search, scale_hidden=model.scale_hidden,
                        representation=lambda: nts_model.Representation(cfg),
                        prediction=lambda: nts_model.Prediction(cfg),
                        dynamics=lambda: nts_model.Dynamics(cfg),
                        heads={nts_model.SLAM: lambda: nts_model.SlamHead(cfg)})
    plain_grad = jax.jit(jax.grad(lambda p, x: make_nts_loss(plain, cfg, tcfg)(p, x)[0]))
    upd["update_plain_jit_haiku_conv_transpose"] = _median_ms(lambda: plain_grad(params, dev),
                                                              args.repeats)
    out["batch_size"], out["updates_per_call"], out["num_envs"] = b, u, n
    out["load_average_end"] = round(os.getloadavg()[0], 2)
    text = json.dumps(out, indent=1)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
