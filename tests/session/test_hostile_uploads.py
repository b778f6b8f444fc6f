"""Hostile uploads through `Session.import_scene`: the YAML-first path reads with the scenes
package's map loader (no aliases, bounded depth, no huge integers), zips are refused from
their directory before anything is imported, and a refusal is one SessionError line (the
session's convention: scene errors arrive wrapped as SessionError) that changes nothing.
"""

from __future__ import annotations

import pytest

from lab.session import SessionError
from tests.fuzz import hostile as h

HOSTILE_YAML = [
    ("aliases", h.yaml_laughs, "anchor"),
    ("3000-deep list", h.yaml_deep_list, "nests deeper"),
    ("5000-digit integer", h.yaml_big_int, "longer than 1024 characters"),
]


@pytest.mark.parametrize("make, message", [c[1:] for c in HOSTILE_YAML],
                         ids=[c[0] for c in HOSTILE_YAML])
def test_hostile_map_yaml_is_one_session_error_and_keeps_the_pending_yaml(
    frontier_session, make, message
):
    s = frontier_session
    good = h.ros_yaml("plan.pgm")
    assert s.import_scene("map.yaml", good)["status"] == "waiting"
    before, summary = s.list_scenes(), s.summary()
    with pytest.raises(SessionError,
                       match=f"upload 'map.yaml' rejected: map.yaml .*{message}") as e:
        s.import_scene("map.yaml", make())
    assert "\n" not in str(e.value) and len(str(e.value)) < 300
    assert s.list_scenes() == before and s.summary() == summary
    # the YAML received before the hostile one still waits for its image
    row = s.import_scene("plan.pgm", h.encode(h.plan_image(), ".pgm"))
    assert row["status"] == "imported" and row["name"] == "map"


@pytest.mark.parametrize("image", ["/etc/hostname", "../../etc/hostname", "C:/x.pgm"])
def test_map_yaml_naming_a_file_outside_the_upload_is_refused(frontier_session, image):
    with pytest.raises(SessionError, match="outside its own folder"):
        frontier_session.import_scene("map.yaml", h.ros_yaml(image))


ZIPS = [
    ("symlink entry", lambda: h.zip_symlink(), "link"),
    ("65 entries", lambda: h.zip_of({f"f{i}.txt": b"x" for i in range(65)}), "entries"),
    ("method 99", lambda: h.zip_entry(method=99), "method"),
    ("entry outside", lambda: h.zip_of({"../map.yaml": h.ros_yaml(), "map.pgm": b"x"}),
     "unsafe path"),
]


@pytest.mark.parametrize("make, message", [z[1:] for z in ZIPS], ids=[z[0] for z in ZIPS])
def test_a_hostile_zip_is_refused_from_its_directory(frontier_session, monkeypatch, lab_home,
                                                     make, message):
    import lab.scenes

    def never(*a, **kw):  # the archive checks come first: the importer is not reached
        raise AssertionError("import_scene_bytes called on a zip refused by its directory")

    monkeypatch.setattr(lab.scenes, "import_scene_bytes", never)
    s = frontier_session
    before = s.list_scenes()
    with pytest.raises(SessionError, match=f"upload 'map.zip' rejected: .*{message}"):
        s.import_scene("map.zip", make())
    assert s.list_scenes() == before
    assert not (lab_home / "scenes").exists() or not any((lab_home / "scenes").iterdir())


def test_a_zip_whose_yaml_names_a_server_file_is_refused(frontier_session, lab_home):
    s = frontier_session
    before = s.list_scenes()
    with pytest.raises(SessionError, match="outside its own folder"):
        s.import_scene("map.zip", h.ros_zip(h.ros_yaml("/etc/hostname")))
    assert s.list_scenes() == before


def test_a_good_ros_zip_still_imports(frontier_session):
    row = frontier_session.import_scene("map.zip", h.ros_zip())
    assert row["status"] == "imported" and row["name"] == "map" and row["explorable_m2"] > 1
