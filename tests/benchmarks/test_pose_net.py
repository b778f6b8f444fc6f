"""benchmarks/pose_net.py trains on train scenes only and writes a loadable checkpoint."""

import json
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCH))


def test_pose_net_benchmark_writes_a_checkpoint_and_every_error(tmp_path):
    import pose_net

    from lab.nts.pose_net import load

    ckpt, out = tmp_path / "p.ckpt", tmp_path / "p.json"
    assert pose_net.main(["--scenes", "3", "--first", "7", "--steps", "3", "--max-steps", "80",
                          "--hidden", "16", "--workers", "2", "--out", str(ckpt),
                          "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["scenes"] == 2 and r["first_scene"] == 7 and r["pairs"] > 100
    assert set(r["held_out_rms_std"]) == {f"{w}_{a}" for w in ("odometry", "argmax", "net")
                                          for a in ("turn", "forward", "left")}
    _, cfg = load(ckpt)
    assert cfg.hidden == (16,)
    # two processes collect what one does
    from lab.nts.pose_net import PoseNetConfig

    one = pose_net.collect(7, 2, 80, PoseNetConfig(), workers=1)
    two = pose_net.collect(7, 2, 80, PoseNetConfig(), workers=2)
    assert len(one) == len(two) == r["pairs"]
    assert (one.targets == two.targets).all()
