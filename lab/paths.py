"""Where the lab keeps its files: the repo's static assets and the user's lab home."""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
STATIC_DIR = REPO_ROOT / "static"
BUNDLED_SCENES_DIR = STATIC_DIR / "scenes"
CHECKPOINTS_DIR = STATIC_DIR / "checkpoints"


def lab_home() -> Path:
    """`$LAB_HOME`, else the per-user data folder (XDG_DATA_HOME/nts-lab)."""
    env = os.environ.get("LAB_HOME")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_DATA_HOME") or os.path.join(Path.home(), ".local", "share")
    return Path(base) / "nts-lab"


def user_scenes_dir() -> Path:
    return lab_home() / "scenes"
