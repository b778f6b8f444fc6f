"""`import lab`: registers the Gymnasium environment and stays light."""

import subprocess
import sys

HEAVY = ("jax", "cv2", "trimesh", "viser", "lab.env", "lab.sim", "lab.scenes", "lab.session")

PROBE = f"""
import sys
import lab
import gymnasium as gym
spec = gym.spec("lab/Exploration-v0")
assert spec.entry_point == "lab.env.exploration:ExplorationEnv", spec.entry_point
loaded = [m for m in {HEAVY!r} if m in sys.modules]
assert not loaded, f"import lab loaded {{loaded}}"
from gymnasium.envs.registration import load_env_creator
from lab.env.exploration import ExplorationEnv
assert load_env_creator(spec.entry_point) is ExplorationEnv
"""


def test_import_lab_registers_the_env_by_a_string_entry_point():
    # a fresh interpreter: this one has long since imported the heavy modules
    done = subprocess.run(
        [sys.executable, "-c", PROBE], check=False, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-2000:]
