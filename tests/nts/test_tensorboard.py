"""NTS training in TensorBoard: the map picture, and `train` writing tb/ beside metrics.jsonl
(every episode and update record as scalars at its own step, the map image every N episodes)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from lab.nts import train
from lab.nts.config import ConfigError
from lab.nts.map_images import FREE, MAP_IMAGE_TAG, OBSTACLE, UNSEEN, map_picture

from .nts_helpers import TINY

QUICK = {**TINY, "warmup_decisions": 0, "replay_ratio": 1.0, "warmup_updates": 1}


def test_map_picture_puts_the_truth_left_the_prediction_right_north_up():
    r = 8
    truth = np.zeros((r, r, 2), np.float32)
    truth[0, 0] = (1.0, 1.0)  # an obstacle in the lowest row (y0), first column
    truth[0, 1] = (0.0, 1.0)  # explored free beside it
    pred = np.zeros_like(truth)
    pred[r - 1, r - 1, 1] = 1.0  # the prediction: one explored cell at the top right
    pic = map_picture(truth, pred)
    s = 256 // r
    assert pic.shape == (s * r, s * (2 * r + 1), 3) and pic.dtype == np.uint8
    bottom, top = s * r - 1, 0
    np.testing.assert_array_equal(pic[bottom, 0], OBSTACLE.astype(np.uint8))
    np.testing.assert_array_equal(pic[bottom, s], FREE.astype(np.uint8))
    np.testing.assert_array_equal(pic[top, 0], UNSEEN.astype(np.uint8))
    right = s * (r + 1)  # the prediction starts after the truth and a one-cell gap
    np.testing.assert_array_equal(pic[top, right + s * (r - 1)], FREE.astype(np.uint8))
    np.testing.assert_array_equal(pic[bottom, right], UNSEEN.astype(np.uint8))
    with pytest.raises(ValueError, match=r"\[R, R, 2\]"):
        map_picture(truth, pred[:4])


@pytest.mark.slow
def test_train_writes_scalars_and_the_map_image_tensorboard_reads(tmp_path):
    out = tmp_path / "run"
    train(QUICK, out, episodes=2, max_steps=40, num_envs=1, map_image_every=2)
    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    episodes = [r for r in records if r["kind"] == "episode"]
    updates = [r for r in records if r["kind"] == "update"]
    acc = EventAccumulator(str(out / "tb"), size_guidance={"scalars": 0, "images": 0})
    acc.Reload()

    def points(tag):
        return [(e.step, e.value) for e in acc.Scalars(tag)]

    # coverage, the losses by term and the SLAM head's IoU and pose error, per episode
    for key in ("coverage_ratio", "coverage_m2", "loss", "value_loss", "map_loss",
                "pose_loss", "obstacle_iou", "explored_iou", "pose_error_m", "tree_depth"):
        expected = [(r["episode"], r[key]) for r in episodes if key in r]
        assert expected and expected[-1][0] == 2, key  # the first may precede any update
        assert [s for s, _ in points(f"episode/{key}")] == [s for s, _ in expected], key
        np.testing.assert_allclose([v for _, v in points(f"episode/{key}")],
                                   [v for _, v in expected], rtol=1e-6, err_msg=key)
    # update records at the update count, with the replay ratio and samples per minute
    assert updates
    for key in ("loss", "policy_loss", "replay_ratio", "samples_per_min"):
        assert [s for s, _ in points(f"update/{key}")] == [r["updates"] for r in updates], key
    last = updates[-1]
    assert last["replay_ratio"] == last["updates"] / last["decisions"]
    assert all(r["tree_depth"] >= 1 for r in episodes)  # the search's trees, per decision
    # the map image at episode 2 only (every 2 episodes): truth | gap | prediction
    (image,) = acc.Images(MAP_IMAGE_TAG)
    r = QUICK.get("map_size", 64)
    s = 256 // r
    assert (image.step, image.height, image.width) == (2, s * r, s * (2 * r + 1))
    pic = cv2.imdecode(np.frombuffer(image.encoded_image_string, np.uint8), cv2.IMREAD_COLOR)
    truth = pic[:, : s * r, ::-1]  # BGR -> RGB
    assert (truth == FREE.astype(np.uint8)).all(-1).any()  # the robot explored some floor


def test_train_refuses_a_bad_map_image_interval(tmp_path):
    with pytest.raises(ConfigError, match="map_image_every"):
        train(QUICK, tmp_path / "run", episodes=1, map_image_every=-1)
    assert not (tmp_path / "run").exists()
