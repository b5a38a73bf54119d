"""A tiny textured box room rendered in numpy, for the poses tests.

The room is the box [-2, 2] x [-2, 2] x [0, 2.5] metres (z up, floor at z = 0); every face is
covered with a smooth random colour texture (blurred noise) so that SIFT finds features even in
64 px images. Cameras stand on a circle at 1.2 m height, each looking outwards-and-around, and
the renders are exact: colour, and depth along the camera z axis.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from conftest import look_at

ROOM_MIN = np.array([-2.0, -2.0, 0.0])
ROOM_MAX = np.array([2.0, 2.0, 2.5])
TEXTURE_PX = 128


def _textures(seed: int) -> list[np.ndarray]:
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(seed)
    out = []
    for _ in range(6):
        noise = rng.random((TEXTURE_PX, TEXTURE_PX, 3))
        tex = gaussian_filter(noise, sigma=(2.0, 2.0, 0))
        tex = (tex - tex.min()) / (tex.max() - tex.min())
        out.append(tex)
    return out


def render(c2w: np.ndarray, f: float, size: int, textures: list[np.ndarray]):
    """(colour (size, size, 3) uint8, depth (size, size) float32 metres) seen from ``c2w``."""
    c = (size - 1) / 2.0
    v, u = np.mgrid[0:size, 0:size].astype(np.float64)
    dirs_cam = np.stack([(u - c) / f, (v - c) / f, np.ones_like(u)], axis=-1).reshape(-1, 3)
    dirs = dirs_cam @ c2w[:3, :3].T
    origin = c2w[:3, 3]
    best_t = np.full(len(dirs), np.inf)
    colour = np.zeros((len(dirs), 3))
    for axis in range(3):
        for side, bound in enumerate((ROOM_MIN[axis], ROOM_MAX[axis])):
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (bound - origin[axis]) / dirs[:, axis]
            hit = origin + t[:, None] * dirs
            others = [a for a in range(3) if a != axis]
            inside = (t > 1e-6) & np.all(
                (hit[:, others] >= ROOM_MIN[others] - 1e-9)
                & (hit[:, others] <= ROOM_MAX[others] + 1e-9), axis=1)
            closer = inside & (t < best_t)
            if not closer.any():
                continue
            uv = (hit[closer][:, others] - ROOM_MIN[others]) / (ROOM_MAX[others] - ROOM_MIN[others])
            tex = textures[2 * axis + side]
            px = np.clip(uv * (TEXTURE_PX - 1), 0, TEXTURE_PX - 1)
            i0 = np.floor(px).astype(int)
            i1 = np.minimum(i0 + 1, TEXTURE_PX - 1)
            w = px - i0
            a = tex[i0[:, 0], i0[:, 1]] * (1 - w[:, 1:2]) + tex[i0[:, 0], i1[:, 1]] * w[:, 1:2]
            b = tex[i1[:, 0], i0[:, 1]] * (1 - w[:, 1:2]) + tex[i1[:, 0], i1[:, 1]] * w[:, 1:2]
            colour[closer] = a * (1 - w[:, 0:1]) + b * w[:, 0:1]
            best_t[closer] = t[closer]
    depth = (best_t * dirs_cam[:, 2]).reshape(size, size).astype(np.float32)
    rgb = np.clip(np.rint(colour * 255), 0, 255).astype(np.uint8).reshape(size, size, 3)
    return rgb, depth


def camera_path(n: int) -> list[np.ndarray]:
    """``n`` poses on a 0.6 m circle at 1.2 m height, each looking along the circle (so that
    neighbours overlap and have a baseline), with a little pitch."""
    poses = []
    for i in range(n):
        a = 2 * np.pi * i / n
        pos = np.array([0.6 * np.cos(a), 0.6 * np.sin(a), 1.2])
        fwd = np.array([-np.sin(a), np.cos(a), -0.1 * np.sin(3 * a)])
        poses.append(look_at(pos, pos + fwd))
    return poses


def write_room(root: Path, n: int = 12, size: int = 64, seed: int = 0, *, depth: bool = True,
               posed: bool = False) -> list[np.ndarray]:
    """Write an images-only scene folder (``images/``, optionally ``depth/`` as millimetre PNGs;
    with ``posed`` a ``transforms.json`` too). Returns the true c2w poses in image order."""
    from clr3d_core.scene.images import depth_to_png16
    from clr3d_core.scene.structures import Frame, Intrinsics
    from clr3d_core.scene.transforms import write_transforms_json
    from clr3d_core.storage import write_png

    textures = _textures(seed)
    f = size / 2.0  # 90 degree field of view
    k = Intrinsics(fx=f, fy=f, cx=(size - 1) / 2, cy=(size - 1) / 2, width=size, height=size)
    poses = camera_path(n)
    frames = []
    for i, c2w in enumerate(poses):
        rgb, d = render(c2w, f, size, textures)
        image = root / "images" / f"{i:05d}.png"
        write_png(image, rgb)
        dpath = None
        if depth:
            dpath = root / "depth" / f"{i:05d}.png"
            write_png(dpath, depth_to_png16(d))
        frames.append(Frame(index=i, name=f"images/{i:05d}.png", image_path=image, intrinsics=k,
                            c2w=c2w, depth_path=dpath))
    if posed:
        write_transforms_json(root / "transforms.json", frames, root)
    return poses
