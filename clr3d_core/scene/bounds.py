"""The world-frame box that a scene occupies."""

from __future__ import annotations

import numpy as np

from ..errors import SceneError
from .images import load_depth
from .structures import Frame, SceneData

MAX_DEPTH_FRAMES = 24
"""Depth maps read at most (evenly spaced over the frames)."""

PIXELS_PER_FRAME = 2048
"""Depth pixels back-projected per frame at most (a regular subsampling grid)."""

MARGIN = 0.02
"""Margin added on every side, as a fraction of the box's largest side."""

MIN_MARGIN = 0.05
"""Smallest margin in world units (so a single camera still gets a box)."""


def backproject_depth(frame: Frame, depth: np.ndarray, stride: int = 1) -> np.ndarray:
    """World points of the valid pixels of ``depth`` (every ``stride``-th row and column).

    frame : a posed frame; distortion is ignored (these points only bound the scene).
    depth : (H, W) float32 metres along the camera z axis, 0 where unknown.

    Returns
    -------
    (n, 3) float64 : points in the world frame.
    """
    if frame.c2w is None:
        raise ValueError(f"frame {frame.index} has no pose")
    k = frame.intrinsics
    v, u = np.mgrid[0:depth.shape[0]:stride, 0:depth.shape[1]:stride]
    z = depth[::stride, ::stride].astype(np.float64)
    ok = z > 0
    z, u, v = z[ok], u[ok], v[ok]
    cam = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], axis=1)
    return cam @ frame.c2w[:3, :3].T + frame.c2w[:3, 3]


def scene_bounds(scene: SceneData, *, use_depth: bool = True) -> np.ndarray:
    """(2, 3) float64 world box ``[min xyz, max xyz]`` holding the cameras and, when the scene
    has depth and ``use_depth``, the back-projected depth of a subsample of frames and pixels,
    enlarged by a small margin (:data:`MARGIN`, at least :data:`MIN_MARGIN`).

    Raises SceneError when the scene has no posed frames.
    """
    posed = [f for f in scene.frames if f.c2w is not None]
    if not posed:
        raise SceneError("the scene has no camera poses yet, so it has no bounds", scene.root)
    points = [scene.camera_positions()]
    if use_depth and scene.has_depth:
        pick = np.unique(np.linspace(0, len(posed) - 1, min(MAX_DEPTH_FRAMES, len(posed)))
                         .round().astype(int))
        for i in pick:
            f = posed[i]
            k = f.intrinsics
            stride = max(1, int(np.ceil(np.sqrt(k.width * k.height / PIXELS_PER_FRAME))))
            points.append(backproject_depth(f, load_depth(f), stride))
    pts = np.concatenate(points, axis=0)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    margin = max(MIN_MARGIN, MARGIN * float((hi - lo).max()))
    return np.stack([lo - margin, hi + margin]).astype(np.float64)
