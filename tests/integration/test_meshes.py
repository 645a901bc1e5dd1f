"""Every arm drawn whole: DAE visuals rendered in headless Chromium against a reference
silhouette from the same arm's collision shapes, in the same pose and camera.

meshcat's own COLLADA loader scattered parts of these arms (ur5's base plate and end
caps floated apart, meshcat-python #84); pathtrack sends DAE meshes as coloured
triangles (:mod:`pathtrack.viewer.meshes`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy import ndimage

from pathtrack.robot import load_robot
from pathtrack.viewer import Viewer
from pathtrack.viewer._common import _ROBOT
from pathtrack.viewer.meshes import load_dae
from tests.integration.test_play import CHROMIUM, _http_server, _screenshot

POSES = {  # a bent pose of each arm (joint angles from the neutral), every link in view
    "ur5": [0.3, -1.2, 1.4, -0.6, 1.2, 0.4],
    "panda": [0.0, -0.4, 0.0, -2.0, 0.0, 1.8, 0.8],
    "kinova": [0.0, 2.9, 1.3, -2.1, 1.4, 0.0],
}


#: The pages' background: a colour no lit robot surface has (panda is white).
BACKGROUND = (1.0, 0.0, 1.0)


def _silhouette(pixels: np.ndarray) -> np.ndarray:
    """The robot's pixels: whatever is not the background's magenta."""
    mask = np.abs(pixels - 255 * np.array(BACKGROUND)).max(axis=2) > 40
    mask[:24, -260:] = False  # meshcat's "Open Controls" bar
    return mask


def _pages(robot, q, folder):
    """Two still pages of ``robot`` at ``q``: its visual shapes, and its collision shapes."""
    with Viewer(robot, open=False) as viewer:
        viewer.show(q)
        pin.forwardKinematics(robot.model, robot.data, np.asarray(q))
        joints = np.array([m.translation for m in robot.data.oMi[1:]])
        target = 0.5 * (joints.min(axis=0) + joints.max(axis=0))
        reach = max(float(np.ptp(joints, axis=0).max()), 0.3)
        viewer.set_camera(target, target + 2.2 * reach * np.array([0.8, -1.0, 0.5]))
        viewer.vis["/Grid"].set_property("visible", False)
        for side in ("top_color", "bottom_color"):
            viewer.vis["/Background"].set_property(side, list(BACKGROUND))
        viewer.export_html(folder / "visual.html")
        viewer._robot = viewer._load_layer(viewer.geometry.light, _ROBOT, (0.2, 0.2, 0.2, 1.0))
        viewer.show(q)
        viewer.export_html(folder / "collision.html")


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed")
@pytest.mark.parametrize("name", sorted(POSES))
def test_dae_arms_render_whole(tmp_path, name):
    robot = load_robot(name)
    site = tmp_path / "site"
    site.mkdir()
    q = pin.integrate(robot.model, robot.neutral(), np.array(POSES[name], dtype=float))
    _pages(robot, q, site)
    with _http_server(site) as base:
        visual = _silhouette(_screenshot(f"{base}/visual.html", tmp_path / "v.png",
                                         tmp_path / "pv"))
        reference = _silhouette(_screenshot(f"{base}/collision.html", tmp_path / "c.png",
                                            tmp_path / "pc"))
    assert reference.sum() > 5000, "the reference silhouette is empty: camera or page broken"
    # One connected silhouette: no part floats apart (a few stray pixels at most).
    labels, count = ndimage.label(visual)
    sizes = np.sort(np.bincount(labels.ravel())[1:])[::-1]
    assert sizes[0] >= 0.995 * visual.sum(), (name, sizes[:5])
    # And where the collision shapes are: the visual meshes cover them, and little else.
    overlap = (visual & reference).sum()
    assert overlap / reference.sum() > 0.85, (name, overlap / reference.sum())
    assert overlap / visual.sum() > 0.75, (name, overlap / visual.sum())


def test_dae_conversion_is_cached_by_file_hash(tmp_path, monkeypatch):
    from pathtrack.robot.loading import example_robot_data_dir

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    source = (example_robot_data_dir() / "example-robot-data" / "robots" / "ur_description"
              / "meshes" / "ur5" / "visual" / "base.dae")
    first = load_dae(source)
    (entry,) = (tmp_path / "pathtrack" / "meshes").glob("*.npz")
    again = load_dae(source)  # from the cache
    np.testing.assert_array_equal(again.vertices, first.vertices)
    np.testing.assert_array_equal(again.faces, first.faces)
    assert first.faces.max() < len(first.vertices) and first.colors.shape == (
        len(first.vertices), 3)
    assert 0.0 <= first.colors.min() and first.colors.max() <= 1.0
    entry.write_bytes(b"damaged")  # a damaged entry is converted again, not an error
    np.testing.assert_array_equal(load_dae(source).vertices, first.vertices)
