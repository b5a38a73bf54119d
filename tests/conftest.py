"""Shared fixtures: tiny scenes built in code (32 px images, a few cameras)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) OpenCV camera-to-world of a camera at ``eye`` looking at ``target`` (z-up world)."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c2w = np.eye(4)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = x, y, z, eye
    return c2w


@pytest.fixture
def rgb_png():
    """``rgb_png(path, width=32, height=32, seed=0)`` writes a random RGB PNG and returns it."""
    from PIL import Image

    def write(path: Path, width: int = 32, height: int = 32, seed: int = 0) -> Path:
        rng = np.random.default_rng(seed)
        path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(rng.integers(0, 256, (height, width, 3), dtype=np.uint8)).save(path)
        return path

    return write


@pytest.fixture
def tiny_scene(tmp_path, rgb_png):
    """``tiny_scene(n=4, size=32, depth=True, semantic=True, name="scene")``: a transforms.json
    scene folder written through the project's own writer, returned as its path.

    Cameras sit on a circle of radius 2 m at 1.5 m height looking at (0, 0, 1); depth maps are a
    constant 2 m (16-bit millimetre PNGs); semantic maps hold ids 0 and 7.
    """
    from clr3d_core import storage
    from clr3d_core.scene.images import depth_to_png16
    from clr3d_core.scene.structures import Frame, Intrinsics
    from clr3d_core.scene.transforms import write_transforms_json

    def build(n: int = 4, size: int = 32, depth: bool = True, semantic: bool = True,
              name: str = "scene") -> Path:
        root = tmp_path / name
        k = Intrinsics(fx=size * 0.8, fy=size * 0.8, cx=(size - 1) / 2, cy=(size - 1) / 2,
                       width=size, height=size)
        frames = []
        for i in range(n):
            a = 2 * np.pi * i / n
            image = rgb_png(root / "images" / f"{i:04d}.png", size, size, seed=i)
            d_path = s_path = None
            if depth:
                d_path = root / "depth" / f"{i:04d}.png"
                storage.write_png(d_path, depth_to_png16(np.full((size, size), 2.0)))
            if semantic:
                s_path = root / "semantic" / f"{i:04d}.png"
                ids = np.zeros((size, size), np.uint16)
                ids[size // 4:size // 2, size // 4:size // 2] = 7
                storage.write_png(s_path, ids)
            frames.append(Frame(index=i, name=f"{i:04d}", image_path=image, intrinsics=k,
                                c2w=look_at((2 * np.cos(a), 2 * np.sin(a), 1.5), (0, 0, 1)),
                                depth_path=d_path, semantic_path=s_path, capture_point=i // 2))
        write_transforms_json(root / "transforms.json", frames, root)
        return root

    return build


@pytest.fixture
def sample_ground_truth():
    """A one-room GroundTruth: a bed (id 5) with a pillow on it (id 6) and a wall (id 1)."""
    from clr3d_core.scene.structures import GroundTruth, ObjectRecord, RoomRecord

    room = RoomRecord(id=0, type="bedroom", floor_polygon=((0, 0), (4, 0), (4, 3), (0, 3)))
    bed = ObjectRecord(id=5, label="bed", room=0, box_min=(0.5, 0.5, 0.0),
                       box_max=(2.5, 2.0, 0.6), color=(0.8, 0.1, 0.1), mesh_faces=(12, 40))
    pillow = ObjectRecord(id=6, label="pillow", room=0, box_min=(0.6, 0.6, 0.6),
                          box_max=(1.0, 1.0, 0.75), support=5)
    wall = ObjectRecord(id=1, label="wall", room=0, box_min=(0, 0, 0), box_max=(4, 0.1, 2.7))
    return GroundTruth(scene_id="house_0001", level="easy", rooms=(room,),
                       objects=(bed, pillow), structures=(wall,),
                       mesh_path=Path("gt/mesh.ply"), seed=7)


def snapshot(root: Path) -> dict[str, tuple[int, int]]:
    """Every file under ``root`` with its size and mtime (to prove nothing was written)."""
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted(root.rglob("*"))}


@pytest.fixture
def folder_snapshot():
    """``folder_snapshot(root)`` -> a dict of every file under ``root`` (size, mtime)."""
    return snapshot


@pytest.fixture(scope="module")
def fused_scene():
    """The fusion tests' box room (:func:`field_scene.fused_room`), built once per module on
    one torch thread."""
    from field_scene import fused_room, one_torch_thread

    with one_torch_thread():
        return fused_room()
