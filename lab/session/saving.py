"""Where `Session.save` may write: never over a file that is not a lab checkpoint (unless
forced), keeping an overwritten file's mode, and clearing what interrupted saves left behind.

Checkpoints are written to ``<name>.<random>.tmp`` beside the target and then renamed over it
(`lab.agent.checkpoint.save_checkpoint`); a save killed in between leaves that file behind.
"""

from __future__ import annotations

import logging
import os
import re
import stat
import time
import zipfile
from pathlib import Path

from lab.session.errors import SessionError
from lab.session.validators import shown

CHECKPOINT_MEMBER = "__meta__.npy"  # every lab checkpoint (.npz) holds its metadata here
log = logging.getLogger(__name__)

STALE_TMP_S = 60.0  # a temporary file this old belongs to no save still running


def is_lab_checkpoint(path: Path) -> bool:
    """Is ``path`` a lab checkpoint? (Reads the zip directory only, never the arrays.)"""
    try:
        with zipfile.ZipFile(path) as zf:
            return CHECKPOINT_MEMBER in zf.namelist()
    except (OSError, zipfile.BadZipFile, ValueError, EOFError):
        return False


def prepare_overwrite(path: Path, force: bool = False) -> int | None:
    """Check that a checkpoint may be written to ``path``; the permission bits to give the new
    file (those of the file it replaces), or None when there is no file there yet."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    except OSError as e:
        raise SessionError(f"cannot write {shown(str(path))}: {e.strerror}") from None
    if stat.S_ISDIR(st.st_mode):
        raise SessionError(f"{shown(str(path))} is a folder, not a checkpoint file")
    if not stat.S_ISREG(st.st_mode):
        raise SessionError(f"{shown(str(path))} is not a regular file: not overwritten")
    if not force and not is_lab_checkpoint(path):
        raise SessionError(
            f"{shown(str(path))} exists and is not a lab checkpoint: not overwritten "
            "(pass force=True to replace it)"
        )
    return stat.S_IMODE(st.st_mode)


def clean_stale_tmp(path: Path, now: float | None = None) -> list[Path]:
    """Remove ``path``'s temporary files left by interrupted saves (older than STALE_TMP_S);
    returns those removed. Only regular files named like the writer's are touched."""
    pattern = re.compile(re.escape(path.name) + r"\.[A-Za-z0-9_]{6,16}\.tmp")
    now = time.time() if now is None else now
    removed = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return removed
    for entry in entries:
        if not pattern.fullmatch(entry.name):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
            if stat.S_ISREG(st.st_mode) and now - st.st_mtime > STALE_TMP_S:
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue  # gone already, or not ours to remove
    return removed


def default_mode() -> int | None:
    """The mode a new file gets from this process's umask (the writer's temporary file is
    0600); None where the umask cannot be read without changing it."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    return None


def restore_mode(path: Path, mode: int | None) -> None:
    """Give the written file the mode of the one it replaced (or a new file's usual mode)."""
    mode = default_mode() if mode is None else mode
    if mode is not None:
        try:
            os.chmod(path, mode)
        except OSError as e:  # the checkpoint is written; its mode is a nicety
            log.warning("cannot set the mode of %s: %s", path, e)
