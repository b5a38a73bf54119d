"""Reading colour, depth and semantic images, and the 16-bit PNG codecs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from PIL import Image

from clr3d_core import storage
from clr3d_core.errors import SceneError
from clr3d_core.scene import load_scene
from clr3d_core.scene.images import (depth_to_png16, ids_to_png16, load_depth, load_image,
                                     load_semantic, png16_to_depth)


def test_depth_codec_round_trip():
    d = np.array([[0.0, 1.2344], [np.nan, 70.0], [-1.0, 0.0002]], np.float32)
    mm = depth_to_png16(d)
    assert mm.dtype == np.uint16
    assert mm.tolist() == [[0, 1234], [0, 65535], [0, 1]]
    back = png16_to_depth(mm)
    assert back.dtype == np.float32 and back[0, 1] == pytest.approx(1.234)
    with pytest.raises(ValueError):
        depth_to_png16(np.zeros(3))


def test_ids_codec_checks_range():
    assert ids_to_png16(np.array([[0, 65535]])).dtype == np.uint16
    with pytest.raises(ValueError):
        ids_to_png16(np.array([[70000]]))
    with pytest.raises(ValueError):
        ids_to_png16(np.array([[0.5]]))


def test_loaders_read_the_fixture_scene(tiny_scene):
    scene = load_scene(tiny_scene(n=2))
    f = scene.frames[1]
    rgb = load_image(f)
    assert rgb.shape == (32, 32, 3) and rgb.dtype == np.uint8
    expected = np.random.default_rng(1).integers(0, 256, (32, 32, 3), dtype=np.uint8)
    assert np.array_equal(rgb, expected)
    depth = load_depth(f)
    assert depth.dtype == np.float32 and depth == pytest.approx(np.full((32, 32), 2.0))
    ids = load_semantic(f)
    assert ids.dtype == np.int32 and set(np.unique(ids)) == {0, 7}


def test_npy_depth_metres_and_invalid_values(tiny_scene):
    scene = load_scene(tiny_scene(n=1, semantic=False))
    d = np.full((32, 32), 1.5, np.float64)
    d[0, 0], d[0, 1] = np.nan, -3.0
    path = scene.root / "depth" / "d.npy"
    np.save(path, d)
    frame = dataclasses.replace(scene.frames[0], depth_path=path)
    out = load_depth(frame)
    assert out.dtype == np.float32 and out[0, 0] == 0 and out[0, 1] == 0 and out[5, 5] == 1.5


def test_pickled_npy_is_refused(tiny_scene):
    scene = load_scene(tiny_scene(n=1, semantic=False))
    path = scene.root / "depth" / "evil.npy"
    np.save(path, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    frame = dataclasses.replace(scene.frames[0], depth_path=path)
    with pytest.raises(SceneError, match="evil.npy"):
        load_depth(frame)


def test_wrong_sizes_and_corrupt_files_name_the_file(tiny_scene):
    scene = load_scene(tiny_scene(n=1))
    f = scene.frames[0]
    storage.write_png(f.depth_path, np.zeros((16, 32), np.uint16))
    with pytest.raises(SceneError, match=r"depth map is 32x16 .* 32x32") as err:
        load_depth(f)
    assert str(f.depth_path) in str(err.value)
    f.semantic_path.write_bytes(b"not a png at all")
    with pytest.raises(SceneError, match="semantic") as err:
        load_semantic(f)
    assert str(f.semantic_path) in str(err.value)
    Image.fromarray(np.zeros((32, 32, 3), np.uint8)).save(f.depth_path)
    with pytest.raises(SceneError, match="single-channel"):
        load_depth(f)
    no_depth = dataclasses.replace(f, depth_path=None)
    with pytest.raises(SceneError, match="no depth"):
        load_depth(no_depth)


def test_check_images_false_only_checks_existence(tiny_scene):
    root = tiny_scene(n=2, depth=False, semantic=False)
    (root / "images" / "0001.png").write_bytes(b"garbage")
    scene = load_scene(root, check_images=False)
    with pytest.raises(SceneError, match="not a readable image"):
        load_image(scene.frames[1])
    (root / "images" / "0001.png").unlink()
    with pytest.raises(SceneError, match="frame 1: image file not found"):
        load_scene(root, check_images=False)
