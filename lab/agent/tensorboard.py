"""TensorBoard event files beside metrics.jsonl: a sink for the same JSON records.

`TensorBoardLog(folder)(record)` writes every finite number of a record (bools, strings,
None, NaN and infinities are left out) as the scalar ``GROUP/FIELD`` at the record's step,
so ``tensorboard --logdir RUN`` shows what metrics.jsonl holds. A record's group is its
``kind`` ("update", "episode", ...) unless `group` says otherwise; its step is the field
`steps` names for that group (default_step for the rest), and the step field itself is not
written again. A record without its step field is skipped.

The event file is opened at the first write (a run that fails before its first record
leaves no folder behind). Writing never stops training: a folder that cannot be opened, a
missing tensorboardX or a failed write gives one logged warning, and the sink writes nothing
from then on. A writer opened on a folder that already holds event files (a resumed run)
adds a new file beside them, which TensorBoard reads as the same run.
"""

from __future__ import annotations

import itertools
import logging
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

_SERIAL = itertools.count()  # two writers of one process never share an event file name


def record_group(record: dict, default: str = "train") -> str:
    """A record's group: its ``kind`` when it is a string, else `default`."""
    kind = record.get("kind")
    return kind if isinstance(kind, str) and kind else default


def scalar_fields(record: dict, skip: tuple[str, ...] = ()) -> dict[str, float]:
    """The finite numbers of a record (bools and the fields in `skip` left out)."""
    out = {}
    for key, value in record.items():
        if key in skip or key == "kind" or isinstance(value, (bool, np.bool_)):
            continue
        if isinstance(value, (int, float, np.integer, np.floating)) and math.isfinite(value):
            out[key] = float(value)
    return out


class TensorBoardLog:
    """Records -> TensorBoard scalars (and images) under `folder` (module docstring).

    steps: group -> the field holding that group's step, e.g. {"update": "updates"};
      groups not named use `default_step`.
    group: record -> its group (default: `record_group`).
    """

    def __init__(self, folder: str | Path, steps: Mapping[str, str] | None = None,
                 default_step: str = "env_steps",
                 group: Callable[[dict], str] = record_group, flush_secs: int = 30):
        self.folder = Path(folder)
        self.steps, self.default_step, self.group = dict(steps or {}), default_step, group
        self.flush_secs = flush_secs
        self._writer: Any = None
        self._off = False  # failed or closed: nothing more is written

    @property
    def active(self) -> bool:
        """True until a failure or `close`."""
        return not self._off

    def _open(self) -> Any:
        """The SummaryWriter, opened on first use; None once off."""
        if self._writer is None and not self._off:
            try:
                from tensorboardX import SummaryWriter

                self.folder.mkdir(parents=True, exist_ok=True)
                self._writer = SummaryWriter(
                    str(self.folder), flush_secs=self.flush_secs,
                    filename_suffix=f".{os.getpid()}.{next(_SERIAL)}")
            except Exception as e:  # noqa: BLE001 - any failure only costs the event files
                self._fail(f"cannot open {self.folder}: {e}")
        return self._writer

    def _fail(self, why: str) -> None:
        log.warning("TensorBoard events off for this run (%s); training goes on", why)
        self.close(quiet=True)

    def step_of(self, record: dict) -> tuple[str, int] | None:
        """(the step field, its value) of a record, or None when it has none."""
        field = self.steps.get(self.group(record), self.default_step)
        value = record.get(field)
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            return None
        return field, int(value)

    def __call__(self, record: dict) -> None:
        """Write a record's finite numbers as ``GROUP/FIELD`` scalars at its step."""
        step = self.step_of(record)
        if step is None or self._open() is None:
            return
        field, value = step
        group = self.group(record)
        try:
            for key, x in scalar_fields(record, skip=(field,)).items():
                self._writer.add_scalar(f"{group}/{key}", x, value)
        except Exception as e:  # noqa: BLE001
            self._fail(f"writing {group} scalars failed: {e}")

    def image(self, tag: str, picture: np.ndarray, step: int) -> None:
        """An ``[H, W, 3] uint8`` picture at `step`."""
        picture = np.asarray(picture)
        if picture.ndim != 3 or picture.shape[-1] != 3 or picture.dtype != np.uint8:
            raise ValueError(f"picture must be [H, W, 3] uint8, got {picture.shape} "
                             f"{picture.dtype}")
        if self._open() is None:
            return
        try:
            self._writer.add_image(tag, picture, int(step), dataformats="HWC")
        except Exception as e:  # noqa: BLE001
            self._fail(f"writing image {tag} failed: {e}")

    def close(self, quiet: bool = False) -> None:
        """Flush and close the event file; nothing is written after (idempotent)."""
        writer, self._writer, self._off = self._writer, None, True
        if writer is None:
            return
        try:
            writer.close()
        except Exception as e:  # noqa: BLE001
            if not quiet:
                log.warning("TensorBoard events of %s not closed cleanly: %s", self.folder, e)
