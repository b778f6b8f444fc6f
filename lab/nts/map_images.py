"""The SLAM head's map against the truth, as a TensorBoard image every N training episodes.

`map_picture(truth, pred)`: two ``[R, R, 2]`` (obstacle, explored) maps in [0, 1] -> one
``[s*R, s*(2R+1), 3] uint8`` picture, the truth on the left and the prediction on the right,
north up (the maps' row 0 is the lowest y), each cell an s x s block (s = 256 // R, at
least 1) so that a 64-cell map is not a thumbnail. Unexplored cells are dark, explored free
cells light, obstacles red; probabilities blend the three.

`MapImages(model, tb, every)`: at the end of every `every`-th episode, the episode just added
to the replay (`ReplayBuffer.latest`) is decoded from its final network input with the
current parameters (representation, then the SLAM head) and drawn against its final map
target. A failure here turns the images off with one logged warning; training goes on.
"""

from __future__ import annotations

import logging
from typing import Any

import jax
import numpy as np

from lab.agent.tensorboard import TensorBoardLog
from lab.nts.model import SLAM

log = logging.getLogger(__name__)

MAP_IMAGE_EVERY = 10  # episodes between two map images (300 episodes: 30 pictures)
MAP_IMAGE_TAG = "episode/map_truth_vs_predicted"
PICTURE_PX = 256  # about this many pixels per map side

UNSEEN = np.array([40.0, 40.0, 48.0])
FREE = np.array([235.0, 235.0, 230.0])
OBSTACLE = np.array([200.0, 40.0, 40.0])


def map_colours(m: np.ndarray) -> np.ndarray:
    """``[R, R, 2]`` (obstacle, explored) in [0, 1] -> ``[R, R, 3] float`` colours."""
    m = np.clip(np.asarray(m, np.float64), 0.0, 1.0)
    obstacle, explored = m[..., 0:1], m[..., 1:2]
    seen = (1.0 - obstacle) * FREE + obstacle * OBSTACLE
    return (1.0 - explored) * UNSEEN + explored * seen


def map_picture(truth: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """truth, pred ``[R, R, 2]`` in [0, 1] -> ``[s*R, s*(2R+1), 3] uint8`` (module docstring)."""
    truth, pred = np.asarray(truth), np.asarray(pred)
    if truth.shape != pred.shape or truth.ndim != 3 or truth.shape[-1] != 2:
        raise ValueError(f"maps must both be [R, R, 2], got {truth.shape} and {pred.shape}")
    r = truth.shape[0]
    gap = np.full((r, 1, 3), 128.0)
    both = np.concatenate([map_colours(truth), gap, map_colours(pred)], axis=1)[::-1]
    s = max(1, PICTURE_PX // r)
    both = np.repeat(np.repeat(both, s, axis=0), s, axis=1)
    return np.clip(np.rint(both), 0, 255).astype(np.uint8)


class MapImages:
    """Every `every`-th episode: the decoded final map against its target (module docstring)."""

    def __init__(self, model: Any, tb: TensorBoardLog, every: int = MAP_IMAGE_EVERY):
        self.tb, self.every = tb, int(every)
        self._decode = jax.jit(lambda p, o: model.apply_head(p, SLAM, model.represent(p, o)))
        self._on = self.every > 0

    def predicted(self, params: Any, obs: np.ndarray) -> np.ndarray:
        """One network input ``[S, S, C] uint8`` -> the head's ``[R, R, 2]`` probabilities."""
        map_logits = self._decode(params, np.asarray(obs)[None])[0]
        return np.asarray(jax.nn.sigmoid(map_logits[0]), np.float32)

    def __call__(self, loop: Any, episode: int) -> None:
        """After episode number `episode` (1-based, the run's count) ended."""
        if not self._on or episode % self.every or not self.tb.active:
            return
        ep = loop.replay.latest()
        if ep is None or "map" not in ep.extras:
            return
        try:
            truth = np.asarray(ep.extras["map"][-1], np.float32) / 255.0  # [R, R, 2]
            pred = self.predicted(loop.state.params, ep.obs[-1])
            self.tb.image(MAP_IMAGE_TAG, map_picture(truth, pred), episode)
        except Exception as e:  # noqa: BLE001 - a picture is never worth the run
            self._on = False
            log.warning("TensorBoard map images off for this run (%s); training goes on", e)
