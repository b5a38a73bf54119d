"""transforms.json: round trip through the writer, and files written by other tools."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from clr3d_core.errors import OutputExistsError, SceneError
from clr3d_core.scene import load_scene
from clr3d_core.scene.poses import GL_TO_CV
from clr3d_core.scene.transforms import write_transforms_json


def project(frame, point):
    """Pixel (u, v) of world ``point`` in ``frame`` (no distortion)."""
    R, t = frame.c2w[:3, :3], frame.c2w[:3, 3]
    p = frame.intrinsics.K @ (R.T @ (np.asarray(point) - t))
    return p[:2] / p[2]


def test_round_trip_write_then_load(tiny_scene):
    root = tiny_scene(n=5)
    scene = load_scene(root)
    assert scene.layout == "transforms"
    assert scene.pose_source == "transforms.json"
    assert len(scene.frames) == 5
    assert scene.has_depth and scene.has_semantic and scene.has_poses
    assert [f.capture_point for f in scene.frames] == [0, 0, 1, 1, 2]
    k = scene.frames[0].intrinsics
    assert (k.width, k.height) == (32, 32)
    assert k.fx == pytest.approx(25.6) and k.cx == pytest.approx(15.5)
    # Every camera looks at (0, 0, 1): it projects onto the principal point.
    for f in scene.frames:
        assert project(f, (0, 0, 1)) == pytest.approx([k.cx, k.cy], abs=1e-9)
        assert f.c2w[2, 3] == pytest.approx(1.5)
    # Writing the loaded frames again gives the same file content.
    data = json.loads((root / "transforms.json").read_text())
    assert data["fl_x"] == pytest.approx(25.6) and data["cx"] == pytest.approx(16.0)
    assert data["frames"][0]["file_path"] == "images/0000.png"
    write_transforms_json(root / "again.json", scene.frames, root)
    again = json.loads((root / "again.json").read_text())
    for a, b in zip(data["frames"], again["frames"]):
        assert a["file_path"] == b["file_path"]
        assert np.allclose(a["transform_matrix"], b["transform_matrix"], atol=1e-12)


def test_writer_refuses_to_overwrite(tiny_scene):
    root = tiny_scene(n=2, depth=False, semantic=False)
    scene = load_scene(root)
    with pytest.raises(OutputExistsError):
        write_transforms_json(root / "transforms.json", scene.frames, root)
    write_transforms_json(root / "transforms.json", scene.frames, root, overwrite=True)


def test_per_frame_intrinsics_are_written_per_frame(tiny_scene):
    import dataclasses

    root = tiny_scene(n=2, depth=False, semantic=False)
    scene = load_scene(root)
    f1 = scene.frames[1]
    k1 = dataclasses.replace(f1.intrinsics, fx=30.0, distortion=(0.1, 0.0, 0.0, 0.0))
    frames = [scene.frames[0], dataclasses.replace(f1, intrinsics=k1)]
    write_transforms_json(root / "transforms.json", frames, root, overwrite=True)
    assert "fl_x" not in json.loads((root / "transforms.json").read_text())
    back = load_scene(root)
    assert back.frames[0].intrinsics == scene.frames[0].intrinsics
    assert back.frames[1].intrinsics.fx == pytest.approx(30.0)
    assert back.frames[1].intrinsics.distortion == (0.1, 0.0, 0.0, 0.0)


def _instant_ngp_scene(tmp_path, rgb_png):
    """A transforms.json as instant-ngp / nerf-synthetic writes it."""
    root = tmp_path / "ngp"
    rgb_png(root / "images" / "0001.png")
    rgb_png(root / "images" / "0002.jpg", seed=1)
    # OpenGL camera at (0, -3, 0) looking along +y (towards the origin) with +z up: its columns
    # are x right = +x, y up = +z, z backwards = -y.
    gl = np.eye(4)
    gl[:3, 0], gl[:3, 1], gl[:3, 2], gl[:3, 3] = (1, 0, 0), (0, 0, 1), (0, -1, 0), (0, -3, 0)
    data = {
        "camera_angle_x": 2 * math.atan(16 / 20.0),
        "k1": 0.01, "k2": -0.002, "p1": 0.0005, "p2": 0.0,
        "aabb_scale": 16, "scale": 0.33, "offset": [0.5, 0.5, 0.5],
        "frames": [
            {"file_path": "./images/0001", "sharpness": 30.0, "transform_matrix": gl.tolist()},
            {"file_path": "./images/0002", "transform_matrix": gl.tolist(),
             "fl_x": 22.0, "cx": 15.0},
        ],
    }
    (root / "transforms.json").write_text(json.dumps(data))
    return root, gl


def test_instant_ngp_style_file(tmp_path, rgb_png):
    root, gl = _instant_ngp_scene(tmp_path, rgb_png)
    scene = load_scene(root)
    f0, f1 = scene.frames
    assert f0.image_path.name == "0001.png" and f1.image_path.name == "0002.jpg"
    k0 = f0.intrinsics
    assert (k0.width, k0.height) == (32, 32)  # read from the image header
    assert k0.fx == pytest.approx(20.0) and k0.fy == pytest.approx(20.0)
    assert (k0.cx, k0.cy) == (pytest.approx(15.5), pytest.approx(15.5))
    assert k0.distortion == pytest.approx((0.01, -0.002, 0.0005, 0.0))
    assert f1.intrinsics.fx == pytest.approx(22.0) and f1.intrinsics.cx == pytest.approx(14.5)
    assert np.allclose(f0.c2w, gl @ GL_TO_CV)
    # OpenCV forward is +y (towards the origin), OpenCV down is -z.
    assert np.allclose(f0.c2w[:3, 2], [0, 1, 0]) and np.allclose(f0.c2w[:3, 1], [0, 0, -1])
    assert not scene.metric
    # A point 1 m above the origin lands above the image centre.
    u, v = project(f0, (0, 0, 1))
    assert u == pytest.approx(15.5) and v == pytest.approx(15.5 - 20.0 / 3.0)


def test_y_up_world_is_rotated_to_z_up(tmp_path, rgb_png):
    root, gl = _instant_ngp_scene(tmp_path, rgb_png)
    (root / "scene.json").write_text(json.dumps({"up_axis": "y", "metric_scale": 2.0}))
    scene = load_scene(root)
    c2w = scene.frames[0].c2w
    # y-up (x, y, z) -> z-up (x, -z, y); positions are then scaled to metres.
    assert np.allclose(c2w[:3, 3], [0, 0, -6])
    assert np.allclose(c2w[:3, 2], [0, 0, 1])
    assert scene.metric
    assert any("y-up" in n for n in scene.notes)


def test_unsupported_camera_model_and_k3(tmp_path, rgb_png):
    root, gl = _instant_ngp_scene(tmp_path, rgb_png)
    data = json.loads((root / "transforms.json").read_text())
    data["camera_model"] = "OPENCV_FISHEYE"
    (root / "transforms.json").write_text(json.dumps(data))
    with pytest.raises(SceneError, match="OPENCV_FISHEYE"):
        load_scene(root)
    data["camera_model"] = "OPENCV"
    data["k3"] = 0.1
    (root / "transforms.json").write_text(json.dumps(data))
    with pytest.raises(SceneError, match="k3"):
        load_scene(root)


def test_missing_focal_and_missing_frames(tmp_path, rgb_png):
    root, gl = _instant_ngp_scene(tmp_path, rgb_png)
    data = json.loads((root / "transforms.json").read_text())
    del data["camera_angle_x"]
    (root / "transforms.json").write_text(json.dumps(data))
    with pytest.raises(SceneError, match=r"frames\[0\]: no focal length"):
        load_scene(root)
    (root / "transforms.json").write_text(json.dumps({"fl_x": 20, "frames": []}))
    with pytest.raises(SceneError, match="frames is empty"):
        load_scene(root)
