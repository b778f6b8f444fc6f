"""Hostile inputs: each refused with a typed error, in bounded time and memory,
before the expensive step, writing nothing; textured meshes import with their colours.

The bounded cases run in child processes (`tests.fuzz.bounded`) so that their peak RSS is
measured; the cases are grouped so that a group's peak is attributable to its heaviest case.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from lab.scenes import SceneError, import_scene_bytes, read_scene, save_scene, scene_mesh
from tests.fuzz import bounded, cases
from tests.fuzz import hostile as h

HEAVY = ("obj_room_49_9m", "obj_5m_faces")  # each alone: their own peak memory
CHECKPOINTS = tuple(n for n in cases.REGRESSION if n.startswith("ckpt_") or n == "zlib_checkpoint")
LIGHT = tuple(n for n in cases.REGRESSION if n not in HEAVY + CHECKPOINTS)
MESSAGES = {  # what the one-line refusal must say
    "yaml_laughs_mode": "alias|anchor", "yaml_laughs_origin": "alias|anchor",
    "zip_image_absolute": "outside its own folder", "zip_image_dotdot": "outside its own folder",
    "yaml_first_absolute": "outside its own folder", "yaml_first_dotdot": "outside its own folder",
    "png_24000_rgba16": "24000x24000", "npz_grid_20000": "MiB|cells",
    "npz_grid_20000_saved": "MiB|cells",
    "obj_vertex_z_1e12": "tall", "obj_5m_faces": "5,000,000 triangles",
    "obj_polygon_3m_corners": "triangles", "zip_entry_1000b_holds_1gib": "corrupt|declared",
    "ckpt_member_4_5gib": "MiB", "ckpt_num_simulations_1e9": "num_simulations",
    "ckpt_num_simulations_5000": "num_simulations", "ckpt_float16": "float16",
    "ckpt_int64": "int64", "ckpt_complex64": "complex64", "yaml_3000_deep": "deeper",
    "yaml_first_3000_deep": "deeper", "zip_method_9": "method 9", "zip_method_99": "method 99",
    "zip_encrypted": "encrypted", "zip_symlink": "symbolic link",
    "zip_5000_entries": "5,000 entries",
    "zip_duplicate_entry": "twice", "zip_file_and_folder": "file and a folder",
}


def _check(results: list[dict]) -> None:
    assert bounded.problems(results) == []
    for r in results:
        expect = cases.REGRESSION[r["name"]]
        assert expect == "any" or r["outcome"] == expect, (r["name"], r["outcome"], r["message"])
        if r["name"] in MESSAGES:
            assert re.search(MESSAGES[r["name"]], r["message"]), (r["name"], r["message"])
            assert "\n" not in r["message"]


@pytest.mark.parametrize("group", [LIGHT, CHECKPOINTS] + [(n,) for n in HEAVY],
                         ids=["light", "checkpoints"] + list(HEAVY))
def test_hostile_cases_refused_in_bounds(group):
    _check(bounded.run_cases(list(group)))


def test_every_hostile_case_is_covered():
    assert set(LIGHT + CHECKPOINTS + HEAVY) == set(cases.REGRESSION)
    assert len(cases.REGRESSION) >= 40


def test_bounds_catch_a_hungry_case():
    """The harness itself: an untyped error and a memory hog are both reported."""
    results = [{"name": "x", "outcome": "bug", "error": "ValueError", "message": "m",
                "seconds": 0.1, "cpu_seconds": 0.1, "rss_mb": 10.0},
               {"name": "y", "outcome": "refused", "error": "SceneError", "message": "m",
                "seconds": 0.1, "cpu_seconds": 0.1, "rss_mb": 2000.0},
               {"name": "z", "outcome": "refused", "error": "SceneError", "message": "m",
                "seconds": 30.0, "cpu_seconds": 30.0, "rss_mb": 10.0}]
    assert len(bounded.problems(results)) == 3


# -- in process: precise messages and the feature --------------------------------------------------
def test_zip_image_must_be_an_entry(lab_home):
    with pytest.raises(SceneError, match="outside its own folder"):
        import_scene_bytes("m.zip", h.zip_of({"m.yaml": h.ros_yaml("/etc/hostname")}))
    # the image beside the yaml is fine
    scene = import_scene_bytes("m.zip", h.ros_zip(), save=False)
    assert scene.explorable_m2 > 2


def test_png_header_checked_before_decoding(monkeypatch):
    import cv2

    def no_decode(*a, **k):
        raise AssertionError("decoded before the header check")

    monkeypatch.setattr(cv2, "imdecode", no_decode)
    with pytest.raises(SceneError, match="24000x24000"):
        import_scene_bytes("bomb.png", h.png_bomb(), save=False)


def test_textured_glb_keeps_its_colours(lab_home):
    scene = import_scene_bytes("tex.glb", h.textured_glb(64))
    mesh = scene.mesh
    assert mesh.visual.kind == "vertex"
    rgb = np.asarray(mesh.visual.vertex_colors)[:, :3]
    # the room's 8 corners sample 4 texels of a random texture (+ the table's colour)
    texture_rgb = {tuple(c) for c in np.unique(rgb, axis=0)} - {(120, 80, 40), (160, 160, 160)}
    assert len(texture_rgb) == 4
    # the grid's colours come from the texture too, not only from the default palette
    assert len(np.unique(scene.colors.reshape(-1, 3), axis=0)) > 5
    # what the 3D view sends (viser exports the trimesh to GLB) carries the vertex colours
    import io

    import trimesh

    sent = trimesh.load(io.BytesIO(scene_mesh(scene).export(file_type="glb")), file_type="glb",
                        force="mesh")
    assert texture_rgb <= {tuple(c) for c in np.asarray(sent.visual.vertex_colors)[:, :3]}
    # and a saved scene keeps them
    back = read_scene(save_scene(scene, lab_home / "t.npz"))
    np.testing.assert_array_equal(np.asarray(back.mesh.visual.vertex_colors),
                                  np.asarray(mesh.visual.vertex_colors))


def test_texture_header_checked(lab_home):
    """A GLB whose embedded texture declares 60000 x 60000 pixels is refused before Pillow
    decodes it."""
    glb = h.textured_glb(16)
    at = glb.find(b"\x89PNG\r\n\x1a\n")  # the embedded texture; its IHDR size follows
    assert at > 0 and glb[at + 12:at + 16] == b"IHDR"
    bad = glb[:at + 16] + (60000).to_bytes(4, "big") * 2 + glb[at + 24:]
    with pytest.raises(SceneError, match="60000x60000"):
        import_scene_bytes("tex.glb", bad, save=False)
