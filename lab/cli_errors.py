"""`CLIError`, the one error type subcommands raise for the `lab` command to print, and the
checks of output paths that every subcommand makes before its work starts.

A leaf module (imports nothing from the lab), so that `lab.cli` and the subcommand modules
it loads never need to import each other.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

MAX_PATH_CHARS = 1024


class CLIError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def _writable_dir(folder: Path, flag: str, path: Path) -> None:
    """`folder` exists (or can be made under its nearest existing ancestor) and a file can be
    made in it: probed with a real temporary file (permission bits say nothing to root, nor
    about /proc)."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    try:
        if not probe.is_dir():
            raise NotADirectoryError(str(probe))
        fd, tmp = tempfile.mkstemp(prefix=".lab-probe-", dir=probe)
        os.close(fd)
        os.unlink(tmp)
    except OSError:
        raise CLIError(f"{flag} {path}: cannot write in {probe}") from None


def check_output_file(path: Path | None, flag: str) -> None:
    """CLIError unless `path` (None: nothing to check) can be written as a file: not a folder,
    not an existing read-only or special file, in a folder that exists or can be made."""
    if path is None:
        return
    path = Path(path)
    if len(str(path)) > MAX_PATH_CHARS:
        raise CLIError(f"{flag}: the path is longer than {MAX_PATH_CHARS} characters")
    if path.is_dir():
        raise CLIError(f"{flag} {path} is a folder, not a file")
    if path.exists():
        try:
            if not path.is_file():
                raise IsADirectoryError(str(path))
            with open(path, "ab"):  # opened, nothing written
                pass
        except OSError:
            raise CLIError(f"{flag} {path}: cannot write this file") from None
        return
    _writable_dir(path.parent, flag, path)


def check_output_dir(path: Path, flag: str) -> None:
    """CLIError unless `path` is a writable folder or one that can be made."""
    path = Path(path)
    if len(str(path)) > MAX_PATH_CHARS:
        raise CLIError(f"{flag}: the path is longer than {MAX_PATH_CHARS} characters")
    if path.exists() and not path.is_dir():
        raise CLIError(f"{flag} {path} is not a folder")
    _writable_dir(path, flag, path)
