"""NTS Lab: MCTS-based reinforcement learning for active SLAM."""

__version__ = "0.1.0"


def __getattr__(name):
    # `lab.Session` without importing JAX and the simulator on `import lab`.
    if name == "Session":
        from lab.session import Session

        return Session
    raise AttributeError(f"module 'lab' has no attribute {name!r}")


__all__ = ["Session", "__version__"]
