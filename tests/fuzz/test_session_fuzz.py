"""Mutation fuzzing of the upload path through `Session.import_scene`, in process.

The same deterministic mutations as `tests.fuzz.cases` (PNG, ROS zip, ROS yaml then its
image, OBJ), fed to one live session: every call returns a row or raises SessionError (no
other type), within the import time bound, and a refusal leaves the episode (scene, seed,
steps, version) and the scene list as they were. ``LAB_SESSION_FUZZ_CASES`` sets the count
(50 in CI, about 15 s on two shared cores).
"""

from __future__ import annotations

import os
import time
import zlib

import numpy as np
import pytest

from lab import limits
from lab.session import SessionError
from tests.fuzz import bounded, cases
from tests.fuzz import hostile as h

CASES = int(os.environ.get("LAB_SESSION_FUZZ_CASES", "50"))
SEEDS = {
    "png": lambda: ("plan.png", h.encode(h.plan_image(10))),
    "roszip": lambda: ("map.zip", h.ros_zip()),
    "yaml": lambda: ("map.yaml", h.ros_yaml()),
    "obj": lambda: ("room.obj", h.room_obj()),
}
PGM = h.encode(h.plan_image(10), ".pgm")


def mutated(seed: str, i: int) -> tuple[str, bytes]:
    """Case ``i`` of ``seed``: deterministic (numpy RNG seeded by the seed's name and i)."""
    filename, data = SEEDS[seed]()
    rng = np.random.default_rng([zlib.crc32(b"session:" + seed.encode()), i])
    if seed == "roszip" and rng.random() < 0.7:
        return filename, cases.mutate_zip(data, rng)
    return filename, cases.mutate(data, rng, text=seed in ("yaml", "obj"))


def state(s) -> tuple:
    summary = s.summary()
    return (summary["scene"], summary["seed"], summary["steps"], summary["version"],
            sorted(r["name"] for r in s.list_scenes()))


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    from lab.baselines import FrontierAgent
    from lab.session import Session

    mp = pytest.MonkeyPatch()
    mp.setenv("LAB_HOME", str(tmp_path_factory.mktemp("labhome")))
    s = Session("studio", agent=FrontierAgent(10), goals=10, seed=1)
    s.step()  # an episode under way: a refusal must not move it
    yield s
    s.close()
    mp.undo()


def upload(s, filename: str, data: bytes) -> str:
    """One upload: "accepted", "waiting" or "refused"; any other exception fails the test."""
    before = state(s)
    t0 = time.monotonic()
    try:
        row = s.import_scene(filename, data)
    except SessionError as e:
        outcome = "refused"
        assert "\n" not in str(e), f"{filename}: a multi-line error"
        assert state(s) == before, f"{filename}: state changed by a refused upload"
    else:
        outcome = "accepted" if row["status"] == "imported" else "waiting"
        assert state(s)[:4] == before[:4], f"{filename}: the episode moved"
    elapsed = time.monotonic() - t0
    assert elapsed <= limits.MAX_IMPORT_SECONDS * bounded.load_slack(), (
        f"{filename}: {elapsed:.1f} s"
    )
    return outcome


def test_mutated_uploads_through_the_session(session):
    outcomes = []
    for i in range(CASES):
        seed = sorted(SEEDS)[i % len(SEEDS)]
        filename, data = mutated(seed, i)
        outcome = upload(session, filename, data)
        if outcome == "waiting":  # a yaml that still names an image: send it one
            outcome = upload(session, "map.pgm", PGM)
        outcomes.append(outcome)
    assert "refused" in outcomes and "accepted" in outcomes  # the fuzzer reaches both sides
    session.reset(scene=session.scene.name)  # and the session still works
    session.step()


def test_mutation_stream_is_deterministic():
    assert [mutated("yaml", i) for i in range(3)] == [mutated("yaml", i) for i in range(3)]
    assert mutated("png", 0) != mutated("png", 1)
