"""`ANSAgent`: the ANS global policy as an `ExplorationAgent` (a policy that reacts: one forward
pass per decision, no search).

Every decision it reads `ans_features` from the observation and info (the maps the classical
agents read), and picks a reachable goal cell of the G x G grid through its goal head
(`lab.baselines.ans.heads`): drawn from the policy (``sample=True``, the default) or the
policy's mode. Drawing is the default because on `train` scenes it covered more by step 1000
(a greedy policy can pick the same spent goal again and again from a map that no longer
changes); docs/results.md.
The env's FMM planner and local policy then drive there, as for every other agent.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax

from lab.baselines.ans.checkpoint import ANSCheckpointError, load_ans, save_ans
from lab.baselines.ans.config import ANSConfig
from lab.baselines.ans.features import ans_features, goal_mask
from lab.env.agent import Decision
from lab.paths import CHECKPOINTS_DIR


def shipped_checkpoint() -> Path:
    """``lab/assets/checkpoints/ans.ckpt``, the agent `lab eval --agent ans` loads."""
    return CHECKPOINTS_DIR / "ans.ckpt"


class ANSAgent:
    """The ANS global policy acting on `ExplorationEnv` in goal mode.

    Args:
      checkpoint: an ``ans.ckpt`` file (None: the shipped one), or None with ``params`` and
        ``cfg`` given.
      params, cfg: parameters and config in memory (e.g. mid-training).
      sample: draw the goal from the policy (the default) instead of taking its most
        probable cell.
      seed: for sampling (``reset(seed=...)`` reseeds, so an episode's goals follow its seed).
    Raises:
      ANSCheckpointError for a checkpoint that cannot be used.
    """

    name = "ans"

    def __init__(self, checkpoint: str | Path | None = None, params: Any = None,
                 cfg: ANSConfig | None = None, sample: bool = True, seed: int | None = 0):
        from lab.baselines.ans.network import make_network
        from lab.baselines.ans.ppo import make_act

        if params is None or cfg is None:
            cfg, params, _, _ = load_ans(checkpoint or shipped_checkpoint())
        self.cfg, self.params = cfg, params
        self.goals = cfg.goals
        self.sample = bool(sample)
        self._act = make_act(cfg, make_network(cfg))
        self._key = jax.random.PRNGKey(0 if seed is None else int(seed))

    def reset(self, obs: dict, info: dict, seed: int | None = None) -> None:
        if seed is not None:
            self._key = jax.random.PRNGKey(int(seed))

    def act(self, obs: dict, info: dict) -> Decision:
        maps = ans_features(obs, info, self.cfg.size, self.cfg.window)[None]
        mask = goal_mask(info)[None]
        if mask.shape[1] != self.goals * self.goals:
            raise ValueError(f"the ANS agent chooses among {self.goals}x{self.goals} goal "
                             f"cells, the env offers {mask.shape[1]}")
        self._key, key = jax.random.split(self._key)
        cell, _, _, value = self._act(self.params, maps, mask, key, not self.sample)
        return Decision(action=int(cell[0]), value=float(value[0]))

    def set_params(self, params: Any) -> None:
        self.params = params

    def save(self, path: str | Path) -> Path:
        return save_ans(path, self.params, self.cfg)

    def load(self, path: str | Path) -> None:
        """Swap in a checkpoint's parameters; on ANSCheckpointError nothing changes."""
        cfg, params, _, _ = load_ans(path)
        if cfg.goals != self.goals or (cfg.size, cfg.window) != (self.cfg.size, self.cfg.window):
            raise ANSCheckpointError(f"checkpoint {str(path)[:200]} is for another ANS network "
                                     f"(G={cfg.goals}, S={cfg.size})")
        from lab.baselines.ans.network import make_network
        from lab.baselines.ans.ppo import make_act

        self.cfg, self.params = cfg, params
        self._act = make_act(cfg, make_network(cfg))
