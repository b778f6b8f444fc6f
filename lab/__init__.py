"""NTS Lab: MCTS-based reinforcement learning for active SLAM.

``import lab`` registers ``lab/Exploration-v0`` with Gymnasium, by a string entry point: the
environment module (simulator, scenes, OpenCV) loads only when ``gym.make`` builds one.
"""

from importlib import metadata as _metadata

import gymnasium as _gym

try:
    __version__ = _metadata.version("nts-lab")
except _metadata.PackageNotFoundError:  # a checkout on sys.path that pip never installed
    __version__ = "0+unknown"

ENV_ID = "lab/Exploration-v0"

if ENV_ID not in _gym.registry:
    _gym.register(id=ENV_ID, entry_point="lab.env.exploration:ExplorationEnv")


def __getattr__(name):
    # `lab.Session` without importing JAX and the simulator on `import lab`.
    if name == "Session":
        from lab.session import Session

        return Session
    raise AttributeError(f"module 'lab' has no attribute {name!r}")


__all__ = ["ENV_ID", "Session", "__version__"]
