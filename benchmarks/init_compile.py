"""How long XLA takes to compile a model's init, at the default level and at `lab.jit_init`'s.

    env -u JAX_COMPILATION_CACHE_DIR .venv/bin/python benchmarks/init_compile.py \
        --json benchmarks/results/init_compile.json

For the NTS `small` and `paper` models, the toolkit's CartPole model and ANS's global policy:
the compile time of ``jax.jit(init)`` at XLA:CPU's default optimisation level and at level 1
(`lab.jit_init.INIT_COMPILER_OPTIONS`), each lowered once and compiled without the persistent
cache, and whether the two give the same parameters bit for bit.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", type=Path, default=None, help="write the result here")
    args = p.parse_args()
    os.environ.pop("JAX_COMPILATION_CACHE_DIR", None)

    import jax
    import jax.numpy as jnp
    import numpy as np

    from lab.agent import ModelConfig, MuZeroModel, SearchConfig
    from lab.baselines.ans.config import ANSConfig
    from lab.baselines.ans.network import example_inputs, make_network
    from lab.jit_init import INIT_COMPILER_OPTIONS
    from lab.nts.config import make_config
    from lab.nts.model import build_model, example_obs

    key = jax.random.PRNGKey(0)
    models = {}
    for name in ("small", "paper"):
        model = build_model(make_config(name))
        models[f"nts-{name}"] = (model._net.init, (key, example_obs(make_config(name))))
    toolkit = MuZeroModel(ModelConfig(num_actions=2), SearchConfig())
    models["cartpole-mlp"] = (toolkit._net.init, (key, jnp.zeros((1, 4))))
    models["ans"] = (make_network(ANSConfig()).init, (key, *example_inputs(ANSConfig())))
    rows = []
    for name, (init, inputs) in models.items():
        lowered = jax.jit(init).lower(*inputs)
        row, params = {"model": name}, {}
        for level, options in (("default", None), ("level_1", INIT_COMPILER_OPTIONS)):
            t0 = time.perf_counter()
            compiled = lowered.compile(compiler_options=options)
            row[f"{level}_compile_s"] = round(time.perf_counter() - t0, 2)
            params[level] = jax.tree_util.tree_leaves(compiled(*inputs))
        row["parameters"] = len(params["default"])
        row["identical"] = all(np.array_equal(a, b)
                               for a, b in zip(params["default"], params["level_1"]))
        print(json.dumps(row), flush=True)
        rows.append(row)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"models": rows, "load": os.getloadavg()[0]},
                                        indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
