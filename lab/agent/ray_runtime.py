"""Start or join the Ray runtime that `lab.agent.ray_acting.RayActing` runs its actors on.

- No address: a new local runtime on loopback only (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``
  makes Ray bind its GCS and workers to 127.0.0.1, as it does on macOS; ``address="local"``
  never joins a stale cluster a killed driver left in ``<tmp>/ray/ray_current_cluster``).
- ``"auto"`` or ``HOST:PORT``: join that cluster. The address is checked with a plain TCP
  connect first, because ``ray.init`` retries an unreachable GCS for minutes; an
  unreachable or stale address fails in seconds with one `RayStartError` line.
- Ray already initialised in this process (a test fixture, a `ray.cluster_utils.Cluster`):
  used as it is, and left running.
"""

from __future__ import annotations

import os
import socket
import sys
import tempfile
from pathlib import Path

from lab.agent.types import AgentError

LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
CONNECT_TIMEOUT_S = 3.0
_LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")


class RayStartError(AgentError):
    """Ray could not be started or joined, or its actors could not start (one line)."""


def parse_address(address: str) -> tuple[str, int]:
    """'HOST:PORT' -> (host, port); RayStartError if malformed."""
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise RayStartError(f"--ray-address must be 'auto' or HOST:PORT, got {address!r}")
    return host.strip("[]"), int(port)


def check_reachable(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """A TCP connect to the cluster's GCS; RayStartError naming the address if it fails."""
    host, port = parse_address(address)
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as e:
        reason = e.strerror or type(e).__name__
        raise RayStartError(f"no Ray cluster reachable at {host}:{port} ({reason})") from None


def _current_cluster_file() -> Path:
    return Path(tempfile.gettempdir()) / "ray" / "ray_current_cluster"


def resolve_auto() -> str:
    """The address "auto" means: $RAY_ADDRESS, else the last cluster `ray start` recorded
    (removed if nothing answers there any more)."""
    env = os.environ.get("RAY_ADDRESS", "").strip()
    if env and env not in ("auto", "local"):
        return env.removeprefix("ray://")
    path = _current_cluster_file()
    recorded = path.read_text().strip() if path.is_file() else ""
    if not recorded:
        raise RayStartError("--ray-address auto: no running Ray cluster found "
                            "(start one with `ray start --head`, or give HOST:PORT)")
    try:
        check_reachable(recorded)
    except RayStartError:
        path.unlink(missing_ok=True)  # a killed cluster's leftover: the next start is clean
        raise RayStartError(f"--ray-address auto: the recorded cluster {recorded} is gone "
                            "(removed the stale record)") from None
    return recorded


def preflight(address: str | None) -> None:
    """The address checks of `connect` without starting anything (a CLI runs them before it
    builds a model, so a bad address fails in seconds)."""
    if address is None or address == "local":
        return
    check_reachable(resolve_auto() if address == "auto" else address.removeprefix("ray://"))


def connect(address: str | None, num_cpus: int) -> bool:
    """Make sure Ray is initialised; -> True if this call started or joined it (the caller
    then owns `ray.shutdown()`), False if it was initialised already.

    address None: a local loopback runtime with `num_cpus` logical CPUs.
    """
    if "ray" in sys.modules and sys.modules["ray"].is_initialized():
        return False
    if address is None or address == "local":
        _loopback_only()
        import ray

        try:
            ray.init(address="local", num_cpus=int(num_cpus), include_dashboard=False,
                     log_to_driver=False, configure_logging=False)
        except Exception as e:  # noqa: BLE001 - any start failure is one line
            # Ray gives its raylet a fixed 30 s to register; a saturated machine can miss it
            # (a retry would leave the half-started processes running: the user retries)
            raise RayStartError(f"could not start a local Ray runtime: {_one_line(e)}") from None
        return True
    target = resolve_auto() if address == "auto" else address.removeprefix("ray://")
    check_reachable(target)
    if parse_address(target)[0] in _LOOPBACK_HOSTS:
        _loopback_only()  # else Ray rewrites 127.0.0.1 to the machine's address
    import ray

    try:
        ray.init(address=target, log_to_driver=False, configure_logging=False)
    except Exception as e:  # noqa: BLE001
        raise RayStartError(f"could not join the Ray cluster at {target}: {_one_line(e)}") from None
    return True


def _loopback_only() -> None:
    """Every Ray socket on 127.0.0.1: the switch Ray reads when `ray` is imported (children
    inherit it); if Ray is imported already, its constant too."""
    os.environ[LOOPBACK_ENV] = "0"
    constants = sys.modules.get("ray._private.ray_constants")
    if constants is not None:
        constants.ENABLE_RAY_CLUSTER = False


def _one_line(e: BaseException) -> str:
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    return f"{type(e).__name__}: {lines[-1] if lines else ''}"[:300]
