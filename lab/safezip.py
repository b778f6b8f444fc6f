"""Reading zip archives and ``.npz`` files that may be hostile, in bounded memory; writing
``.npz`` files atomically (`write_npz`).

Shared by scene uploads and saved scenes (`lab.scenes.archive`) and checkpoints
(`lab.agent.checkpoint`); every function takes the error type to raise, so each caller keeps
its own (SceneError, CheckpointError). What is checked, and when:

- before `zipfile` parses anything: the end-of-central-directory record's entry count;
- per entry, from the central directory: name, symlink and encryption bits, compression
  method, declared size and compression ratio;
- while streaming: the bytes actually produced, chunk by chunk, against the declared size
  (a header that says 1000 B but holds 1 GiB stops after 1000 B and fails its CRC);
- for ``.npy`` members: the array header (dtype, shape) before the array is allocated.

Leaf module: imports only `lab.limits`.
"""

from __future__ import annotations

import math
import os
import stat
import struct
import tempfile
import zipfile
import zlib
from pathlib import Path, PurePosixPath
from typing import IO, Any

import numpy as np

from lab import limits

# What a corrupt or hostile archive makes zipfile/zlib/numpy raise.
READ_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, OSError,
               ValueError, NotImplementedError, RuntimeError, KeyError, OverflowError,
               struct.error, MemoryError)
_EOCD = b"PK\x05\x06"
_NUMERIC_KINDS = "biufc"


def _fail(error: type[Exception], msg: str) -> Exception:
    return error(msg)


def entry_count(fp: IO[bytes], name: str, error: type[Exception], max_entries: int) -> int:
    """The entry count of the zip in `fp`, read from its end record before zipfile parses it."""
    try:
        fp.seek(0, 2)
        size = fp.tell()
        tail_len = min(size, 22 + 65535)
        fp.seek(size - tail_len)
        tail = fp.read(tail_len)
        fp.seek(0)
    except (OSError, ValueError) as e:
        raise _fail(error, f"cannot read {name}: {type(e).__name__}") from None
    at = tail.rfind(_EOCD)
    if at < 0 or at + 22 > len(tail):
        raise _fail(
            error, f"{name} is not a readable zip file (corrupt or truncated: no end record)"
        )
    disk_entries, total, cd_size = struct.unpack("<HHI", tail[at + 8:at + 16])
    if total == 0xFFFF or disk_entries != total:
        raise _fail(error, f"{name} is a multi-part or zip64 archive with too many entries")
    if total > max_entries:
        raise _fail(error, f"{name} holds {total:,} entries, more than {max_entries:,}")
    if cd_size > max_entries * (46 + 3 * 65535):
        raise _fail(error, f"{name} has an oversized central directory")
    return total


def open_zip(fp: IO[bytes], name: str, error: type[Exception],
             max_entries: int = limits.MAX_ZIP_ENTRIES) -> zipfile.ZipFile:
    """A ZipFile over `fp` once its entry count is known to be within `max_entries`."""
    entry_count(fp, name, error, max_entries)
    try:
        zf = zipfile.ZipFile(fp)
    except READ_ERRORS as e:
        raise _fail(error, f"{name} is not a readable zip file ({type(e).__name__})") from None
    if len(zf.infolist()) > max_entries:
        zf.close()
        raise _fail(error, f"{name} holds more than {max_entries:,} entries")
    return zf


def check_name(entry: str, name: str, error: type[Exception]) -> PurePosixPath:
    """An entry name as a safe relative path (no absolute, drive, ``..``, NUL, over-long)."""
    if (not entry or len(entry) > limits.MAX_ZIP_NAME_CHARS or "\x00" in entry or "\\" in entry
            or ":" in entry):
        raise _fail(error, f"{name} holds an unsafe path {entry[:80]!r}")
    rel = PurePosixPath(entry)
    parts = [p for p in rel.parts if p not in ("", ".")]
    if rel.is_absolute() or ".." in parts or not parts:
        raise _fail(error, f"{name} holds an unsafe path {entry[:80]!r}")
    if len(parts) > limits.MAX_ZIP_DEPTH + 1:
        raise _fail(
            error, f"{name} nests {entry[:80]!r} deeper than {limits.MAX_ZIP_DEPTH} folders"
        )
    return PurePosixPath(*parts)


def check_entries(zf: zipfile.ZipFile, name: str, error: type[Exception],
                  max_total: int = limits.MAX_ZIP_UNPACKED_BYTES,
                  max_entry: int = limits.MAX_ZIP_UNPACKED_BYTES) -> list[zipfile.ZipInfo]:
    """The file entries of `zf`, each checked from the central directory; refuses the whole
    archive on a symlink, an encrypted entry, an unsupported method, a duplicate or
    conflicting name, a declared size or ratio over the limits."""
    files, seen, total = [], {}, 0
    for info in zf.infolist():
        rel = check_name(info.filename, name, error)
        mode = info.external_attr >> 16
        if info.create_system == 3 and stat.S_ISLNK(mode):
            raise _fail(error, f"{name} holds a symbolic link {info.filename[:80]!r}")
        if info.flag_bits & 0x1:
            raise _fail(error, f"{name} holds an encrypted entry {info.filename[:80]!r}")
        if info.compress_type not in limits.ZIP_METHODS:
            raise _fail(error, f"{name} uses zip compression method {info.compress_type} "
                               f"for {info.filename[:80]!r} (only stored and deflated are read)")
        key = str(rel).casefold()
        is_dir = info.is_dir()
        if key in seen and not (is_dir and seen[key]):
            raise _fail(error, f"{name} holds {info.filename[:80]!r} twice")
        seen[key] = is_dir
        if is_dir:
            continue
        if info.file_size > max_entry or total + info.file_size > max_total:
            raise _fail(error, f"{name} unpacks to more than {max_total // limits.MIB} MiB")
        if info.file_size > limits.MAX_DECODE_RATIO * max(info.compress_size, 1):
            raise _fail(error, f"{name}: entry {info.filename[:80]!r} claims a compression ratio "
                               f"over {limits.MAX_DECODE_RATIO}:1")
        total += info.file_size
        files.append(info)
    for info in files:  # a file that is also a folder of another entry cannot be extracted
        parents = PurePosixPath(str(check_name(info.filename, name, error))).parents
        for parent in list(parents)[:-1]:
            if seen.get(str(parent).casefold()) is False:
                raise _fail(error, f"{name} holds {str(parent)[:80]!r} as both a file and a folder")
    return files


def read_entry(zf: zipfile.ZipFile, info: zipfile.ZipInfo, name: str, error: type[Exception],
               cap: int | None = None) -> bytes:
    """The bytes of one entry, streamed in chunks and refused past its declared size or `cap`."""
    cap = info.file_size if cap is None else min(cap, info.file_size)
    chunks, got = [], 0
    try:
        with zf.open(info) as f:
            while True:
                chunk = f.read(limits.ZIP_READ_CHUNK)
                if not chunk:
                    break
                got += len(chunk)
                if got > cap:
                    raise _fail(error, f"{name}: entry {info.filename[:80]!r} holds more than its "
                                       f"declared {cap:,} bytes")
                chunks.append(chunk)
    except READ_ERRORS as e:
        if isinstance(e, error):
            raise
        raise _fail(
            error, f"{name}: entry {info.filename[:80]!r} is corrupt ({type(e).__name__})"
        ) from None
    if got != info.file_size:
        raise _fail(error, f"{name}: entry {info.filename[:80]!r} is truncated")
    return b"".join(chunks)


def extract(zf: zipfile.ZipFile, files: list[zipfile.ZipInfo], dest: Path, name: str,
            error: type[Exception]) -> list[Path]:
    """Write checked entries under `dest` (a fresh, empty folder); returns their paths."""
    out = []
    for info in files:
        rel = check_name(info.filename, name, error)
        target = dest.joinpath(*rel.parts)
        data = read_entry(zf, info, name, error)
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            with open(target, "xb") as f:
                f.write(data)
        except OSError as e:
            raise _fail(error, f"{name}: cannot unpack {info.filename[:80]!r} "
                               f"({e.strerror or type(e).__name__})") from None
        out.append(target)
    return out


# -- .npy members of an .npz ------------------------------------------------------------------
def npy_header(zf: zipfile.ZipFile, info: zipfile.ZipInfo, name: str,
               error: type[Exception]) -> tuple[tuple[int, ...], np.dtype, int]:
    """(shape, dtype, data bytes) of a ``.npy`` entry, from its header only.

    Refuses object and structured dtypes and a header that disagrees with the entry's
    declared size (so nothing larger than the zip says is ever allocated).
    """
    what = f"{name}: array {info.filename[:80]!r}"
    try:
        with zf.open(info) as f:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
            elif version in ((2, 0), (3, 0)):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
            else:
                raise ValueError(f"npy version {version}")
            offset = f.tell()
    except Exception as e:  # numpy's header parser (tokenize, ast) raises many types on bad bytes
        raise _fail(error, f"{what} has an unreadable header ({type(e).__name__})") from None
    if dtype.hasobject or dtype.fields is not None or dtype.subdtype is not None or (
            dtype.kind not in _NUMERIC_KINDS + "U"):
        raise _fail(error, f"{what} has unsupported dtype {str(dtype)[:40]}")
    if len(shape) > 8 or any(not isinstance(n, int) or n < 0 for n in shape):
        raise _fail(error, f"{what} has an invalid shape")
    nbytes = math.prod(shape) * dtype.itemsize
    if offset + nbytes != info.file_size:
        raise _fail(error, f"{what} declares {nbytes:,} bytes of data but its entry holds "
                           f"{max(info.file_size - offset, 0):,}")
    return tuple(shape), dtype, nbytes


def read_npy(
    zf: zipfile.ZipFile, info: zipfile.ZipInfo, name: str, error: type[Exception]
) -> np.ndarray:
    """The array of a ``.npy`` entry whose header `npy_header` has checked."""
    try:
        with zf.open(info) as f:
            return np.lib.format.read_array(f, allow_pickle=False)
    except Exception as e:  # as in npy_header: the header is parsed again here
        raise _fail(
            error, f"{name}: array {info.filename[:80]!r} is corrupt ({type(e).__name__})"
        ) from None


def read_npz(fp: IO[bytes], name: str, error: type[Exception], *, max_entries: int,
             max_member: int, max_total: int, allowed: Any = None) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` in `fp`, each sized from its header before it is read.

    Args:
      allowed: a predicate on the key (entry name without ``.npy``); others are refused.
      max_member, max_total: bytes of one array / of all arrays.
    """
    zf = open_zip(fp, name, error, max_entries)
    with zf:
        infos = check_entries(zf, name, error, max_total=max_total + max_entries * 4096,
                              max_entry=max_member + 4096)
        headers, total = {}, 0
        for info in infos:
            if not info.filename.endswith(".npy"):
                raise _fail(error, f"{name} holds {info.filename[:80]!r}, which is not an array")
            key = info.filename[:-4]
            if allowed is not None and not allowed(key):
                raise _fail(error, f"{name} holds an unexpected array {key[:80]!r}")
            shape, dtype, nbytes = npy_header(zf, info, name, error)
            if nbytes > max_member:
                raise _fail(error, f"{name}: array {key[:80]!r} is {nbytes / limits.MIB:.0f} MiB, "
                                   f"more than {max_member // limits.MIB} MiB")
            total += nbytes
            if total > max_total:
                raise _fail(
                    error, f"{name} holds more than {max_total // limits.MIB} MiB of arrays"
                )
            headers[key] = info
        return {key: read_npy(zf, info, name, error) for key, info in headers.items()}


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    """Save `arrays` as an ``.npz`` at `path` through a temporary file and a rename: a reader
    never sees a partial file, and a failed write leaves the previous one as it was."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
