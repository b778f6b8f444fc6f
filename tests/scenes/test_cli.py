import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import pytest

from lab.cli import main
from lab.scenes import BUNDLED

from .conftest import files_under
from .test_floorplan import draw_plan

CHECKOUT = Path(__file__).resolve().parents[2]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_list_json(capsys, lab_home):
    code, out, _ = run(capsys, "scenes", "list", "--json")
    assert code == 0
    entries = json.loads(out)
    assert isinstance(entries, list) and [e["name"] for e in entries] == BUNDLED
    for e in entries:
        assert {"name", "source", "explorable_m2"} <= set(e)
    code, out, _ = run(capsys, "scenes", "list")
    assert code == 0 and "cosy-flat" in out and "(default)" in out


def test_import_then_list_and_show(capsys, lab_home, tmp_path):
    plan = tmp_path / "plan.png"
    cv2.imwrite(str(plan), draw_plan(20))
    code, out, _ = run(capsys, "scenes", "import", str(plan), "--name", "My Plan", "--json")
    assert code == 0
    obj = json.loads(out)
    assert (obj["name"] == "my-plan" and obj["source"] == "floorplan:plan.png"
            and obj["explorable_m2"] > 15)
    code, out, _ = run(capsys, "scenes", "list", "--json")
    assert json.loads(out)[-1]["name"] == "my-plan"
    # Importing again needs --force.
    code, _, err = run(capsys, "scenes", "import", str(plan), "--name", "my-plan")
    assert code == 2 and "already exists" in err and len(err.strip().splitlines()) == 1
    code, _, _ = run(capsys, "scenes", "import", str(plan), "--name", "my-plan", "--force")
    assert code == 0
    png = tmp_path / "out" / "preview.png"
    code, out, _ = run(capsys, "scenes", "show", "my-plan", "--out", str(png), "--json")
    assert code == 0 and json.loads(out)["preview"] == str(png)
    img = cv2.imread(str(png))
    assert img is not None and img.shape[0] > 100


def test_show_bundled_text(capsys, tmp_path):
    code, out, _ = run(capsys, "scenes", "show", "studio")
    assert code == 0 and "explorable_m2" in out and "studio" in out


@pytest.mark.parametrize("argv, message", [
    (["scenes", "show", "nowhere"], "no scene or file"),
    (["scenes", "import", "missing.png"], "no such file"),
    (["scenes", "import", "tests/data/lse_arena.yaml", "--resolution", "-1"], "resolution"),
])
def test_errors_are_one_line(capsys, lab_home, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 2 and message in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert files_under(lab_home) == []


def test_subprocess_error_exit(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not an image")
    env = dict(os.environ, LAB_HOME=str(tmp_path / "home"))
    proc = subprocess.run([sys.executable, "-m", "lab.cli", "scenes", "import", str(bad)],
                          capture_output=True, text=True, env=env, cwd=CHECKOUT, timeout=120)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert (len(lines) == 1 and "unreadable or corrupt" in lines[0]
            and "Traceback" not in proc.stderr)
    assert not (tmp_path / "home").exists()
