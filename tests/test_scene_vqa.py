"""The 3DMV-VQA per-view layout and the images-only layout."""

from __future__ import annotations

import json

import numpy as np
import pytest

from clr3d_core.errors import SceneError
from clr3d_core.scene import load_scene
from clr3d_core.scene.images import load_depth


def habitat_pose(yaw: float, position) -> np.ndarray:
    """Habitat camera-to-world (OpenGL axes, y-up world) turned by ``yaw`` about +y."""
    c, s = np.cos(yaw), np.sin(yaw)
    m = np.eye(4)
    m[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    m[:3, 3] = position
    return m


def write_vqa(root, rgb_png, n=3, depth=True, quaternion_for=()):
    root.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        rgb_png(root / f"{i}.png", seed=i)
        pose = habitat_pose(np.pi / 2 * i, (1.0 + i, 1.5, -2.0))
        meta = {"pose": pose.tolist(),
                "rotation": [np.cos(np.pi / 4 * i), 0.0, np.sin(np.pi / 4 * i), 0.0],
                "translation": pose[:3, 3].tolist()}
        if i in quaternion_for:
            del meta["pose"]
        (root / f"{i}.json").write_text(json.dumps(meta))
        if depth:
            np.save(root / f"{i}_depth.npy", np.full((32, 32), 1.0 + i, np.float32))
    return root


def test_vqa_folder_converts_to_opencv_z_up(tmp_path, rgb_png):
    root = write_vqa(tmp_path / "vqa", rgb_png, n=12)
    scene = load_scene(root)
    assert scene.layout == "vqa" and scene.metric and scene.has_depth
    assert [f.image_path.name for f in scene.frames[:3]] == ["0.png", "1.png", "2.png"]
    assert scene.frames[10].image_path.name == "10.png"  # numeric, not lexical, order
    k = scene.frames[0].intrinsics
    assert (k.fx, k.fy, k.cx, k.cy) == (16.0, 16.0, 15.5, 15.5)  # 90 degrees: f = W / 2
    f0 = scene.frames[0]
    # Habitat (1, 1.5, -2) y-up -> (1, 2, 1.5) z-up; looking down GL -z -> world +y.
    assert f0.c2w[:3, 3] == pytest.approx([1.0, 2.0, 1.5])
    assert f0.c2w[:3, 2] == pytest.approx([0, 1, 0])
    assert f0.c2w[:3, 1] == pytest.approx([0, 0, -1])  # image down = world down
    # Turned 90 degrees left about the up axis: now looking along -x.
    assert scene.frames[1].c2w[:3, 2] == pytest.approx([-1, 0, 0])
    assert load_depth(scene.frames[2]) == pytest.approx(np.full((32, 32), 3.0))


def test_vqa_pose_from_quaternion_when_pose_is_absent(tmp_path, rgb_png):
    root = write_vqa(tmp_path / "vqa", rgb_png, n=3, quaternion_for=(1,))
    scene = load_scene(root)
    full = load_scene(write_vqa(tmp_path / "full", rgb_png, n=3))
    assert np.allclose(scene.frames[1].c2w, full.frames[1].c2w)


def test_vqa_intrinsics_and_up_axis_from_scene_json(tmp_path, rgb_png):
    root = write_vqa(tmp_path / "vqa", rgb_png, n=2, depth=False)
    (root / "scene.json").write_text(json.dumps(
        {"up_axis": "z", "intrinsics": {"fx": 20.0, "cx": 15.0}}))
    scene = load_scene(root)
    k = scene.frames[0].intrinsics
    assert (k.fx, k.fy, k.cx, k.cy, k.width) == (20.0, 20.0, 15.0, 15.5, 32)
    assert scene.frames[0].c2w[:3, 3] == pytest.approx([1.0, 1.5, -2.0])  # not rotated
    assert not scene.has_depth


def test_vqa_view_without_pose_file(tmp_path, rgb_png):
    root = write_vqa(tmp_path / "vqa", rgb_png, n=2)
    rgb_png(root / "5.png")
    with pytest.raises(SceneError, match="5.json"):
        load_scene(root)


def test_images_only_layout_guesses_intrinsics(tmp_path, rgb_png):
    root = tmp_path / "photos"
    for i in range(3):
        rgb_png(root / "images" / f"img{i}.jpg", width=40, height=30, seed=i)
    scene = load_scene(root)
    assert scene.layout == "images" and scene.pose_source == "none"
    assert not scene.has_poses and all(f.c2w is None for f in scene.frames)
    k = scene.frames[0].intrinsics
    assert (k.width, k.height, k.fx, k.cx, k.cy) == (40, 30, 48.0, 19.5, 14.5)
    assert any("guessed" in n for n in scene.notes)
