"""Active Neural SLAM's global policy (Chaplot et al., ICLR 2020) as the lab's learned
model-free rival to NTS: a conv policy over ANS's map channels that picks a goal cell every
decision, trained by PPO.

  features    ANS's eight map channels (local window and whole map) and the env wrapper
  network     the haiku conv trunk with a categorical policy head and a value head
  ppo         GAE, the clipped surrogate, value and entropy terms; the jitted update
  trainer     vectorised rollouts, the budget, metrics.jsonl and the checkpoints
  agent       `ANSAgent`, the `ExplorationAgent` that `lab eval --agent ans` runs
  checkpoint  the pickle-free ``ans.ckpt`` format
"""

from lab.baselines.ans.checkpoint import ANSCheckpointError, load_ans, save_ans
from lab.baselines.ans.config import ANSConfig, ConfigError

__all__ = ["ANSAgent", "ANSCheckpointError", "ANSConfig", "ConfigError", "load_ans",
           "save_ans", "train"]


def __getattr__(name):  # the agent and the trainer pull in the env and JAX only when asked
    if name == "ANSAgent":
        from lab.baselines.ans.agent import ANSAgent

        return ANSAgent
    if name == "train":
        from lab.baselines.ans.trainer import train

        return train
    raise AttributeError(name)
