"""Where the lab keeps its files: the assets inside the package and the user's lab home."""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

# A wheel installs as plain files, so the package's resources are a real folder; Path() makes
# that explicit for the callers, which open, list and np.load them.
ASSETS_DIR = Path(str(resources.files("lab.assets")))
BUNDLED_SCENES_DIR = ASSETS_DIR / "scenes"
CHECKPOINTS_DIR = ASSETS_DIR / "checkpoints"


def lab_home() -> Path:
    """`$LAB_HOME`, else the per-user data folder (XDG_DATA_HOME/nts-lab)."""
    env = os.environ.get("LAB_HOME")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_DATA_HOME") or os.path.join(Path.home(), ".local", "share")
    return Path(base) / "nts-lab"


def user_scenes_dir() -> Path:
    return lab_home() / "scenes"
