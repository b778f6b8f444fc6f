"""Run named cases in a child process under `resource` limits; report each case's outcome,
wall time and the child's peak resident memory.

    results = run_cases(["png_bomb", "zip_liar"])     # parent (the tests)
    python -m tests.fuzz.bounded '{"cases": [...]}'   # child: one JSON line per case

A case (see `tests.fuzz.cases`) is built in the child (so the parent never holds its bytes),
then its target is timed: it may return (accepted) or raise SceneError / CheckpointError
(refused); anything else is a bug and is reported with its type. The child's address space
is capped (RLIMIT_AS) as a backstop on the shared machine; the bound the tests assert is
the peak RSS (VmHWM, see `peak_rss_mb`), which only grows within a child, so a batch reports the
worst of its cases so far.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
MAX_SECONDS = 10.0  # lab.limits.MAX_IMPORT_SECONDS, restated: the tests check the lab's claim
MAX_RSS_MB = 1536.0  # lab.limits.MAX_IMPORT_RSS_BYTES
AS_LIMIT_BYTES = 6 << 30  # address-space backstop (jax and BLAS reserve more than they touch)


def run_cases(names: list[str], timeout: float = 300.0,
              as_limit: int = AS_LIMIT_BYTES) -> list[dict]:
    """Run `names` in one child; returns one dict per case: name, outcome ("accepted",
    "refused" or "bug"), error, message, seconds, rss_mb. A child that dies early leaves the
    remaining cases as outcome "died"."""
    with tempfile.TemporaryDirectory(prefix="lab-fuzz-") as home:
        env = dict(os.environ, LAB_HOME=str(Path(home) / "labhome"), OMP_NUM_THREADS="1",
                   OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", JAX_PLATFORMS="cpu",
                   XLA_FLAGS="--xla_force_host_platform_device_count=1", PYTHONHASHSEED="0")
        spec = json.dumps({"cases": names, "as_limit": as_limit, "home": home})
        try:
            proc = subprocess.run([sys.executable, "-m", "tests.fuzz.bounded", spec], cwd=REPO,
                                  env=env, capture_output=True, text=True, timeout=timeout)
            out, err = proc.stdout, proc.stderr
        except subprocess.TimeoutExpired as e:
            out = e.stdout.decode() if isinstance(e.stdout, bytes) else (e.stdout or "")
            err = f"timed out after {timeout} s"
        written = sorted(str(p.relative_to(home)) for p in Path(home).rglob("*") if p.is_file())
    results = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    done = {r["name"] for r in results}
    for name in names:
        if name not in done:
            results.append({"name": name, "outcome": "died", "error": err.strip()[-400:],
                            "message": "", "seconds": float("nan"),
                            "cpu_seconds": float("nan"), "rss_mb": float("nan")})
    for r in results:
        r["written"] = written
    return results


def load_slack() -> float:
    """How much slower wall time runs than CPU time on this machine now (>= 1): tests run on
    shared cores, so the wall-time bound is scaled by the load; the CPU-time bound is not."""
    return max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))


def problems(results: list[dict], max_seconds: float = MAX_SECONDS,
             max_rss_mb: float = MAX_RSS_MB) -> list[str]:
    """One line per case that escaped with an untyped error, ran long, used too much memory
    or wrote a file."""
    bad = []
    for r in results:
        if r["outcome"] not in ("accepted", "refused"):
            bad.append(f"{r['name']}: {r['outcome']} {r['error']}: {r['message'][:200]}")
        elif not r["cpu_seconds"] <= max_seconds or not r["seconds"] <= max_seconds * load_slack():
            bad.append(f"{r['name']}: took {r['seconds']:.1f} s ({r['cpu_seconds']:.1f} s of CPU)")
        elif not r["rss_mb"] <= max_rss_mb:
            bad.append(f"{r['name']}: peak RSS {r['rss_mb']:.0f} MB")
        if r.get("written"):
            bad.append(f"{r['name']}: wrote {r['written'][:3]}")
    return bad


def peak_rss_mb() -> float:
    """This process's own peak resident memory. ``ru_maxrss`` is not that on Linux: across
    fork + exec it keeps the parent's RSS at the fork, so a child of a grown pytest process
    (a whole suite, GBs) would report the parent's size; VmHWM belongs to this process's
    address space alone."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _child(spec: dict) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (spec["as_limit"], spec["as_limit"]))
    from lab.agent import CheckpointError
    from lab.scenes import SceneError
    from lab.session import SessionError
    from tests.fuzz import cases, recordings

    typed = (SceneError, CheckpointError, SessionError)
    scratch = Path(tempfile.mkdtemp(prefix="case-", dir=spec["home"]))
    for name in spec["cases"]:
        row = {"name": name, "outcome": "accepted", "error": "", "message": ""}
        t0, cpu0 = time.perf_counter(), time.process_time()
        try:
            make = recordings.build if name.startswith("rec") else cases.build
            thunk = make(name, scratch)
            t0, cpu0 = time.perf_counter(), time.process_time()
            thunk()
        except typed as e:
            row.update(outcome="refused", error=type(e).__name__, message=str(e)[:300])
        except BaseException as e:
            row.update(outcome="bug", error=type(e).__name__, message=str(e)[:300])
        row["seconds"] = time.perf_counter() - t0
        row["cpu_seconds"] = time.process_time() - cpu0
        row["rss_mb"] = peak_rss_mb()
        for p in sorted(scratch.rglob("*"), reverse=True):  # the case's own inputs
            p.unlink() if p.is_file() else p.rmdir()
        print(json.dumps(row), flush=True)
    scratch.rmdir()


if __name__ == "__main__":
    _child(json.loads(sys.argv[1]))
