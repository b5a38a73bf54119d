"""Scene bounds from cameras and depth."""

from __future__ import annotations

import numpy as np
import pytest

from clr3d_core.errors import SceneError
from clr3d_core.scene import load_scene
from clr3d_core.scene.bounds import backproject_depth, scene_bounds
from clr3d_core.scene.images import load_depth


def test_bounds_hold_cameras_and_depth(tiny_scene):
    scene = load_scene(tiny_scene(n=4, semantic=False))
    cams = scene.camera_positions()
    only_cams = scene_bounds(scene, use_depth=False)
    assert only_cams.shape == (2, 3) and only_cams.dtype == np.float64
    assert np.all(only_cams[0] < cams.min(0)) and np.all(only_cams[1] > cams.max(0))
    box = scene_bounds(scene)
    pts = np.concatenate([backproject_depth(f, load_depth(f)) for f in scene.frames])
    assert np.all(box[0] <= pts.min(0)) and np.all(box[1] >= pts.max(0))
    assert np.all(box[0] <= only_cams[0]) and np.all(box[1] >= only_cams[1])
    # Back-projected points sit at depth 2 m along the camera z axis and reproject to their pixel.
    f = scene.frames[0]
    cam = (backproject_depth(f, load_depth(f), stride=4) - f.c2w[:3, 3]) @ f.c2w[:3, :3]
    assert cam[:, 2] == pytest.approx(np.full(len(cam), 2.0))
    uv = (cam @ f.intrinsics.K.T)[:, :2] / 2.0
    v, u = np.mgrid[0:32:4, 0:32:4]
    assert uv == pytest.approx(np.stack([u.ravel(), v.ravel()], axis=1))


def test_unposed_scene_has_no_bounds(tmp_path, rgb_png):
    rgb_png(tmp_path / "s" / "images" / "a.png")
    with pytest.raises(SceneError, match="no camera poses"):
        scene_bounds(load_scene(tmp_path / "s"))
