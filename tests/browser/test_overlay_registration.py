"""In a real Chromium: the floor overlay lies registered under the 3D scene.

From a camera high above cosy-flat (not symmetric), the ground-truth overlay's robot dot
(drawn by the 2-D panel's converter) and the 3D robot ball are found in two screenshots, and
they are the same point on the screen within a few pixels. A flipped overlay puts the dot
in the other half of the flat.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tests.browser.helpers import browser_page, canvas_pixels, changed, serve, wait_for

pytestmark = [pytest.mark.browser, pytest.mark.slow]
TOLERANCE_PX = 4.0
GIZMO_PX = 100


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    from lab.baselines import FrontierAgent

    with serve(tmp_path_factory.mktemp("lab_home"), "cosy-flat", agent=FrontierAgent(10), seed=0,
               env_kwargs={"max_steps": 100}, server_kw={"image_hz": 50.0}) as lab:
        yield lab


@pytest.fixture(scope="module")
def page(served):
    with browser_page(served) as pg:
        yield pg


def _settled_red(page, what: str, since: np.ndarray | None = None):
    """The canvas, and its red disc's centre and size, once two polls in a row agree on the
    centre (and, with ``since``, the picture differs from that one)."""
    last = None
    found: list = []

    def steady() -> bool:
        nonlocal last
        shot = canvas_pixels(page)
        if since is not None and changed(shot, since) <= 20:
            return False
        try:
            centre, size = _red_centre(shot)
        except AssertionError:
            return False
        ok = last is not None and size >= 12 and float(np.hypot(*(centre - last))) < 0.5
        last = centre
        found[:] = [shot, centre, size]
        return ok

    wait_for(steady, 90, what)
    return found


def _red_centre(bgr: np.ndarray) -> tuple[np.ndarray, int]:
    """Centre ``(x, y)`` of the largest red disc in a canvas picture, and its pixel count.

    The centre is where the distance to the disc's edge peaks, so a thin heading tick
    (the 2-D marker's) does not pull it aside."""
    b, g, r = bgr[..., 0], bgr[..., 1], bgr[..., 2]
    mask = ((r > 150) & (r > 1.6 * g) & (r > 1.6 * b)).astype(np.uint8)  # a lit ball is paler
    mask[-GIZMO_PX:, :GIZMO_PX] = 0  # viser's axes gizmo has a red arm
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask)
    assert count > 1, "no red marker on the screen"
    biggest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    blob = (labels == biggest).astype(np.uint8)
    dist = cv2.distanceTransform(blob, cv2.DIST_L2, 3)
    ys, xs = np.nonzero(dist >= 0.8 * dist.max())
    return np.array([xs.mean(), ys.mean()]), int(blob.sum())


def test_overlay_robot_cell_is_under_the_3d_robot(served, page, tmp_path):
    app, session = served.app, served.session
    session.step()
    snap = app.refresh(images=True)
    x0, y0, side = snap["map_frame"]
    # the robot is off the frame's middle row and column, so a flip either way would show
    assert abs(snap["pose"][1] - (y0 + side / 2)) > 2.0
    assert abs(snap["pose"][0] - (x0 + side / 2)) > 0.3
    client = next(iter(served.server.get_clients().values()))
    cx, cy = x0 + side / 2, y0 + side / 2
    layer = app.layer
    before = canvas_pixels(page)
    with served.server.atomic():
        client.camera.position = (cx, cy - 0.02 * side, 1.5 * side)
        client.camera.look_at = (cx, cy, 0.0)
        app.mesh_cb.value = False
        app.heat_cb.value = False
        for node in (layer.pin, layer.frustum, layer.trajectory, layer.path, layer.goal):
            node.visible = False
        layer.robot.visible = False
        app.overlay_dd.value = "ground truth"
    overlay, dot, _ = _settled_red(page, "the overlay's robot dot from above", before)
    cv2.imwrite(str(tmp_path / "overlay.png"), overlay.astype(np.uint8))
    with served.server.atomic():
        app.overlay_dd.value = "none"
        layer.robot.visible = True
    robot, ball, _ = _settled_red(page, "the 3D robot from above", since=overlay)
    cv2.imwrite(str(tmp_path / "robot.png"), robot.astype(np.uint8))
    gap = float(np.hypot(*(dot - ball)))
    assert gap <= TOLERANCE_PX, f"overlay robot at {dot}, 3D robot at {ball}: {gap:.1f} px apart"
    assert not page.errors, page.errors
