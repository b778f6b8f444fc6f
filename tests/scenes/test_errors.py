"""Every bad input gives its SceneError and writes nothing."""

import io
import zipfile

import cv2
import numpy as np
import pytest

from lab.scenes import SceneError, import_scene, import_scene_bytes

from .conftest import files_under
from .test_floorplan import draw_plan


def png(img):
    ok, buf = cv2.imencode(".png", img)
    return buf.tobytes()


def zip_of(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


GOOD = png(draw_plan(20))
CASES = [
    ("corrupt.png", b"\x89PNG\r\n\x1a\nthis is not a png", {}, "unreadable or corrupt"),
    ("truncated.png", GOOD[: len(GOOD) // 3], {}, "unreadable or corrupt"),
    ("plan.txt", b"hello", {}, "unsupported scene file type '.txt'"),
    ("noext", b"hello", {}, "unsupported scene file type"),
    ("empty.png", b"", {}, "empty"),
    ("empty.obj", b"# no faces\nv 0 0 0\n", {}, "empty|cannot read"),
    ("corrupt.glb", b"glTF\x02\x00\x00\x00\xff\xff", {}, "cannot read|empty"),
    ("black.png", png(np.zeros((100, 100), np.uint8)), {}, "no explorable space"),
    ("tiny.png", png(np.pad(np.full((20, 20), 255, np.uint8), 3)), {}, r"only .* m\^2"),
    ("huge.png", png(draw_plan(20)), {"resolution": 0.5}, "larger than"),
    ("plan.png", GOOD, {"resolution": 0.0}, "resolution"),
    ("plan.png", GOOD, {"resolution": -0.05}, "resolution"),
    ("plan.png", GOOD, {"resolution": float("nan")}, "resolution"),
    ("plan.png", GOOD, {"resolution": 5.0}, "resolution"),
    ("plan.png", GOOD, {"max_extent_m": 5.0}, "5 m limit"),
    ("map.yaml", b"image: map.pgm\n", {}, "needs its image"),
    ("bad.zip", b"PK\x03\x04 nope", {}, "not a readable zip"),
    ("nothing.zip", zip_of({"readme.txt": b"hi"}), {}, "holds no ROS map yaml"),
    ("evil.zip", zip_of({"../../x.yaml": b"image: a.pgm\n"}), {}, "unsafe path"),
    ("two.zip", zip_of({"a.yaml": b"image: a.pgm\n", "b.yaml": b"image: b.pgm\n"}), {}, "several"),
    ("noimage.zip", zip_of({"m.yaml": b"image: gone.pgm\nresolution: 0.05\n"}), {},
     "does not exist"),
]


@pytest.mark.parametrize("filename, data, kwargs, message", CASES,
                         ids=[c[0] + str(i) for i, c in enumerate(CASES)])
def test_bad_upload(lab_home, filename, data, kwargs, message):
    with pytest.raises(SceneError, match=message):
        import_scene_bytes(filename, data, **kwargs)
    assert files_under(lab_home) == []


@pytest.mark.parametrize("filename, data, kwargs, message",
                         [c for c in CASES if c[0] not in ("map.yaml", "empty.png")][:12])
def test_bad_file(lab_home, tmp_path, filename, data, kwargs, message):
    path = tmp_path / filename
    path.write_bytes(data)
    with pytest.raises(SceneError, match=message):
        import_scene(path, **kwargs)
    assert files_under(lab_home) == []


def test_missing_and_directory(lab_home, tmp_path):
    with pytest.raises(SceneError, match="no such file"):
        import_scene(tmp_path / "gone.png")
    (tmp_path / "dir.png").mkdir()
    with pytest.raises(SceneError, match="not a file"):
        import_scene(tmp_path / "dir.png")
    assert files_under(lab_home) == []


def test_failed_overwrite_keeps_the_old_scene(lab_home):
    import_scene_bytes("keep.png", GOOD)
    before = (lab_home / "scenes" / "keep.npz").read_bytes()
    with pytest.raises(SceneError, match="no explorable space"):
        import_scene_bytes("keep.png", png(np.zeros((100, 100), np.uint8)), force=True)
    assert (lab_home / "scenes" / "keep.npz").read_bytes() == before
    assert [p.name for p in files_under(lab_home)] == ["keep.npz"]  # no temporary left over


def test_corrupt_saved_scene(lab_home, tmp_path):
    from lab.scenes import list_scenes, load_scene

    (lab_home / "scenes").mkdir(parents=True)
    (lab_home / "scenes" / "broken.npz").write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(SceneError, match="corrupt"):
        load_scene("broken")
    entry = [e for e in list_scenes() if e["name"] == "broken"][0]
    assert entry["explorable_m2"] is None and "corrupt" in entry["error"]
