"""Fuzzing every importer, the upload path and the checkpoint loaders.

- mutation: seeds of every format (PNG, JPEG, BMP, PGM, ROS zip, ROS yaml, OBJ, textured
  GLB, saved scene, checkpoint) mutated deterministically and run in child processes under
  `resource` limits: typed errors only, bounded time and peak memory, nothing written;
- Hypothesis, in process: the header parsers and the YAML loader on arbitrary bytes.

CI runs a few hundred cases (about 30 s on two shared cores); ``make fuzz`` runs thousands
(LAB_FUZZ_CASES, LAB_FUZZ_EXAMPLES).
"""

from __future__ import annotations

import io
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lab.scenes import SceneError
from tests.fuzz import bounded, cases

CASES = int(os.environ.get("LAB_FUZZ_CASES", "200"))
EXAMPLES = int(os.environ.get("LAB_FUZZ_EXAMPLES", "60"))
START = int(os.environ.get("LAB_FUZZ_START", "0"))  # another slice of the same stream
SCENE_SEEDS = sorted(set(cases.SEEDS) - {"ckpt"})


@pytest.mark.parametrize("seeds", [SCENE_SEEDS, ["ckpt"]], ids=["scenes", "checkpoints"])
def test_mutations_refused_typed_and_bounded(seeds):
    share = CASES * len(seeds) // len(cases.SEEDS)
    names = cases.fuzz_names(max(share, len(seeds)), seeds, START)
    results = bounded.run_cases(names, timeout=600 + CASES)
    assert bounded.problems(results) == []
    outcomes = {r["outcome"] for r in results}
    assert "refused" in outcomes  # the mutations do break things
    if seeds == SCENE_SEEDS:
        assert "accepted" in outcomes  # and some still import: the fuzzer is not all noise


def test_mutation_is_deterministic(tmp_path):
    a, b = cases.fuzz_names(5, ["png"]), cases.fuzz_names(5, ["png"])
    assert a == b
    rng = __import__("numpy").random.default_rng(3)
    data = b"0123456789" * 20
    assert (cases.mutate(data, __import__("numpy").random.default_rng(3), True)
            == cases.mutate(data, rng, True))


_fuzz_settings = settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
_PREFIXES = [b"", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", b"\xff\xd8\xff", b"BM", b"P5\n",
             b"P2 ", b"P6\n# c\n"]


@_fuzz_settings
@given(st.sampled_from(_PREFIXES), st.binary(max_size=200))
def test_image_header_parser_only_raises_scene_error(prefix, body):
    from lab.scenes.imageinfo import check_image

    try:
        info = check_image(prefix + body, "x.png")
    except SceneError:
        return
    assert 0 < info.width and 0 < info.height and info.decoded_bytes <= 160 << 20


@_fuzz_settings
@given(st.text(max_size=400) | st.binary(max_size=400))
def test_yaml_loader_only_raises_scene_error(text):
    from lab.scenes.rosmap import map_image_name
    from lab.scenes.safeyaml import load_yaml

    for call in (lambda: load_yaml(text, "m.yaml"), lambda: map_image_name(
            text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text, "m.yaml")):
        try:
            call()
        except SceneError:
            pass


@_fuzz_settings
@given(st.lists(st.sampled_from([b"v 1 2 3", b"f 1 2 3", b"f 1 2 3 4 5", b"f", b"f\t1", b"vn 0 0 1",
                                 b"# f 1 2 3", b"", b"f  1  2  3 ", b"\r"]), max_size=40))
def test_obj_face_count_matches_a_line_by_line_count(lines):
    from lab.scenes.meshcheck import count_obj

    text = b"\n".join(lines)
    want_faces = sum(max(len(ln.split()) - 3, 0) for ln in text.split(b"\n")
                     if ln[:1] == b"f" and ln[1:2] in (b" ", b"\t"))
    want_verts = sum(1 for ln in text.split(b"\n") if ln[:2] == b"v ")
    assert count_obj(text, "x.obj", chunk=64) == (want_faces, want_verts)


@_fuzz_settings
@given(st.binary(max_size=300), st.sampled_from([".glb", ".ply", ".stl", ".gltf", ".obj"]))
def test_mesh_counters_only_raise_scene_error(data, suffix):
    from lab.scenes.meshcheck import check_mesh_bytes

    head = {".glb": b"glTF\x02\x00\x00\x00",
            ".ply": b"ply\nformat binary_little_endian 1.0\n"}.get(suffix, b"")
    try:
        check_mesh_bytes(head + data, suffix, "m" + suffix)
    except SceneError:
        pass


@_fuzz_settings
@given(st.binary(max_size=400))
def test_zip_reader_only_raises_scene_error(data):
    from lab import safezip

    try:
        zf = safezip.open_zip(io.BytesIO(b"PK\x03\x04" + data + b"PK\x05\x06" + data[:18]),
                              "z.zip", SceneError)
        with zf:
            for info in safezip.check_entries(zf, "z.zip", SceneError):
                safezip.read_entry(zf, info, "z.zip", SceneError)
    except SceneError:
        pass
