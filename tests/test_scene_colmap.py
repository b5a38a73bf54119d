"""COLMAP models (text and binary) built in code, read through pycolmap."""

from __future__ import annotations

import numpy as np
import pytest

from clr3d_core.errors import SceneError
from clr3d_core.scene import load_scene
from clr3d_core.scene.poses import quaternion_to_matrix

# cam_from_world of the two images: (qw, qx, qy, qz), (tx, ty, tz)
POSES = {
    "a.png": ((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 3.0)),
    "sub/b.png": ((np.cos(np.pi / 8), 0.0, np.sin(np.pi / 8), 0.0), (0.5, -0.2, 2.5)),
}


def write_text_model(root, rgb_png, cameras=None, extra_image_line=None):
    model = root / "sparse" / "0"
    model.mkdir(parents=True)
    cameras = cameras or ["1 PINHOLE 32 32 30 31 16.5 15.5",
                          "2 OPENCV 32 32 28 29 16 16.5 0.05 -0.01 0.002 -0.001"]
    (model / "cameras.txt").write_text("# Camera list\n" + "\n".join(cameras) + "\n")
    lines = ["# Image list"]
    for image_id, (name, (q, t)) in enumerate(POSES.items(), start=1):
        lines += [f"{image_id} {' '.join(f'{v:.17g}' for v in (*q, *t))} {image_id} {name}",
                  ""]
        rgb_png(root / "images" / name, seed=image_id)
    if extra_image_line:
        lines += [extra_image_line, ""]
    (model / "images.txt").write_text("\n".join(lines) + "\n")
    (model / "points3D.txt").write_text("# 3D point list\n")
    return model


def distort(x, y, k1, k2, p1, p2):
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 * r2
    return (x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
            y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)


def project(frame, point):
    k = frame.intrinsics
    R, t = frame.c2w[:3, :3], frame.c2w[:3, 3]
    x, y, z = R.T @ (np.asarray(point, dtype=float) - t)
    xd, yd = distort(x / z, y / z, *k.distortion)
    return np.array([k.fx * xd + k.cx, k.fy * yd + k.cy])


def test_text_model_poses_and_projection(tmp_path, rgb_png):
    import pycolmap

    root = tmp_path / "colmap"
    write_text_model(root, rgb_png)
    scene = load_scene(root)
    assert scene.layout == "colmap" and scene.pose_source == "COLMAP sparse/0"
    assert [f.name for f in scene.frames] == ["images/a.png", "images/sub/b.png"]
    assert not scene.metric
    a, b = scene.frames
    ka = a.intrinsics
    assert (ka.fx, ka.fy, ka.cx, ka.cy) == (30.0, 31.0, 16.0, 15.0)
    assert b.intrinsics.distortion == pytest.approx((0.05, -0.01, 0.002, -0.001))
    # Camera centres: c = -R^T t.
    for f, (q, t) in zip(scene.frames, POSES.values()):
        R = quaternion_to_matrix(q)
        assert f.c2w[:3, 3] == pytest.approx(-R.T @ np.asarray(t))
    # Image a: a point at the world origin is 3 m in front, on the optical axis.
    assert project(a, (0.2, 0.1, 0.0)) == pytest.approx([16.0 + 30 * 0.2 / 3, 15.0 + 31 * 0.1 / 3])
    # Image b (OPENCV): agrees with COLMAP's own projection, shifted by half a pixel.
    rec = pycolmap.Reconstruction(str(root / "sparse" / "0"))
    image = next(im for im in rec.images.values() if im.name == "sub/b.png")
    point = np.array([0.3, -0.2, 0.4])
    cam = image.cam_from_world() * point
    expected = np.asarray(rec.cameras[image.camera_id].img_from_cam(cam)) - 0.5
    assert project(b, point) == pytest.approx(expected, abs=1e-6)


def test_binary_model_loads_the_same(tmp_path, rgb_png):
    import pycolmap

    text_root = tmp_path / "text"
    model = write_text_model(text_root, rgb_png)
    bin_root = tmp_path / "bin"
    (bin_root / "sparse" / "0").mkdir(parents=True)
    pycolmap.Reconstruction(str(model)).write_binary(str(bin_root / "sparse" / "0"))
    for name in POSES:
        rgb_png(bin_root / "images" / name)
    a, b = load_scene(text_root), load_scene(bin_root)
    for fa, fb in zip(a.frames, b.frames):
        assert np.allclose(fa.c2w, fb.c2w) and fa.intrinsics == fb.intrinsics


def test_unsupported_camera_model_is_refused(tmp_path, rgb_png):
    root = tmp_path / "fisheye"
    write_text_model(root, rgb_png, cameras=["1 PINHOLE 32 32 30 31 16.5 15.5",
                                             "2 OPENCV_FISHEYE 32 32 28 29 16 16 0.1 0 0 0"])
    with pytest.raises(SceneError, match="OPENCV_FISHEYE is not supported") as err:
        load_scene(root)
    assert "cameras.txt" in str(err.value)


def test_image_name_leaving_the_folder_is_refused(tmp_path, rgb_png):
    root = tmp_path / "escape"
    model = write_text_model(root, rgb_png)
    text = (model / "images.txt").read_text().replace("sub/b.png", "../../b.png")
    (model / "images.txt").write_text(text)
    with pytest.raises(SceneError, match="leaves the scene folder") as err:
        load_scene(root)
    assert "images.txt" in str(err.value)


def test_incomplete_model_names_what_is_missing(tmp_path, rgb_png):
    root = tmp_path / "partial"
    model = write_text_model(root, rgb_png)
    (model / "points3D.txt").unlink()
    with pytest.raises(SceneError, match="incomplete COLMAP model"):
        load_scene(root)
