"""In-memory posed frames for fitting, their rays, and scene bounds.

The fitting code never reads files: it takes a :class:`FrameData` of arrays. A thin function,
:func:`frame_data_from_scene`, fills one from a loaded :class:`~clr3d_core.scene.SceneData`.

Rays follow the camera convention of :mod:`clr3d_core.scene.structures` (OpenCV: x right, y
down, z forward). A ray direction is **not** normalised: it is scaled so that its camera-z
component is 1, hence the ray parameter ``t`` of a point equals its depth along camera z — the
quantity the depth maps hold.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, SceneError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FrameData:
    """Posed frames of one size, as arrays.

    images : (N, H, W, 3) uint8 RGB.
    K : (N, 3, 3) float64 pinhole intrinsics (pixel centres at integer coordinates).
    c2w : (N, 4, 4) float64 OpenCV camera-to-world, world frame z up, metres.
    depth : (N, H, W) float32 metres along camera z, 0 where unknown; or None (RGB only).
    capture_point : (N,) int64 capture-point index per frame, -1 when unknown.
    names : frame names, for messages.
    """

    images: np.ndarray
    K: np.ndarray
    c2w: np.ndarray
    depth: np.ndarray | None = None
    capture_point: np.ndarray | None = None
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.images)
        if self.images.ndim != 4 or self.images.shape[-1] != 3 or self.images.dtype != np.uint8:
            raise InputError(f"images must be (N, H, W, 3) uint8, got {self.images.shape} "
                             f"{self.images.dtype}")
        if self.K.shape != (n, 3, 3) or self.c2w.shape != (n, 4, 4):
            raise InputError(f"K must be ({n}, 3, 3) and c2w ({n}, 4, 4); got {self.K.shape} "
                             f"and {self.c2w.shape}")
        if self.depth is not None and self.depth.shape != self.images.shape[:3]:
            raise InputError(f"depth must be {self.images.shape[:3]}, got {self.depth.shape}")
        if not np.isfinite(self.c2w).all():
            raise InputError("camera poses contain NaN or inf")

    @property
    def n(self) -> int:
        return len(self.images)

    @property
    def hw(self) -> tuple[int, int]:
        return int(self.images.shape[1]), int(self.images.shape[2])

    @property
    def has_depth(self) -> bool:
        return self.depth is not None

    def subset(self, indices) -> "FrameData":
        """The frames at ``indices`` (a sequence of ints)."""
        idx = np.asarray(indices, dtype=np.int64)
        return FrameData(self.images[idx], self.K[idx], self.c2w[idx],
                         None if self.depth is None else self.depth[idx],
                         None if self.capture_point is None else self.capture_point[idx],
                         tuple(self.names[i] for i in idx) if self.names else ())

    def without_depth(self) -> "FrameData":
        return FrameData(self.images, self.K, self.c2w, None, self.capture_point, self.names)


@dataclass(frozen=True)
class Split:
    """Which frames train and which are held out.

    train : frame indices used for fitting.
    heldout : every ``holdout``-th frame whose capture point has training frames too.
    novel : frames of capture points no training frame uses (see :func:`split_frames`).
    """

    train: tuple[int, ...]
    heldout: tuple[int, ...]
    novel: tuple[int, ...]


def split_frames(data: FrameData, holdout: int = 8, novel_every: int = 0) -> Split:
    """Hold out every ``holdout``-th frame (0: none) and every ``novel_every``-th capture point.

    Frames of a held-out capture point (``novel_every`` > 0: points ``p`` with
    ``p % novel_every == novel_every - 1``) are all removed from training; they, and any
    every-``holdout``-th frame whose capture point no training frame uses, are ``novel``.
    """
    if holdout < 0 or holdout == 1:
        raise InputError(f"--holdout must be 0 or >= 2 (1 would hold out every frame), "
                         f"got {holdout}")
    if novel_every < 0 or novel_every == 1:
        raise InputError(f"--novel-points must be 0 or >= 2, got {novel_every}")
    idx = np.arange(data.n)
    held = idx[idx % holdout == holdout - 1] if holdout > 1 else np.zeros(0, np.int64)
    cp = data.capture_point if data.capture_point is not None else np.full(data.n, -1)
    if novel_every and not (cp >= 0).any():
        raise InputError("--novel-points needs frames with capture points (transforms.json "
                         "'capture_point')")
    point_out = (cp >= 0) & (cp % novel_every == novel_every - 1) if novel_every else \
        np.zeros(data.n, bool)
    train = np.setdiff1d(idx, np.union1d(held, idx[point_out]))
    train_points = set(cp[train].tolist())
    novel = [int(i) for i in idx if (point_out[i] or i in held) and cp[i] >= 0
             and cp[i] not in train_points]
    heldout = [int(i) for i in held if i not in novel]
    return Split(tuple(int(i) for i in train), tuple(heldout), tuple(novel))


def camera_rays(K: np.ndarray, c2w: np.ndarray, h: int, w: int):
    """Rays of every pixel of one camera, as float32 torch tensors.

    Returns origins (h*w, 3) and directions (h*w, 3), world frame, row-major pixel order;
    directions have camera-z component 1 (``t`` is depth along camera z).
    """
    import torch

    v, u = np.meshgrid(np.arange(h, dtype=np.float64), np.arange(w, dtype=np.float64),
                       indexing="ij")
    x = (u.ravel() - K[0, 2]) / K[0, 0]
    y = (v.ravel() - K[1, 2]) / K[1, 1]
    d_cam = np.stack([x, y, np.ones_like(x)], axis=1)
    d = d_cam @ c2w[:3, :3].T
    o = np.broadcast_to(c2w[:3, 3], d.shape)
    return (torch.from_numpy(np.ascontiguousarray(o, dtype=np.float32)),
            torch.from_numpy(d.astype(np.float32)))


def depth_bounds(data: FrameData, margin: float, stride: int = 4) -> np.ndarray:
    """(2, 3) bounds of the back-projected depth points (every ``stride``-th pixel) and cameras.

    The 0.1 and 99.9 percentiles are used so that a few stray depth pixels do not inflate it.
    """
    h, w = data.hw
    pts = []
    for i in range(data.n):
        d = data.depth[i, ::stride, ::stride]
        v, u = np.nonzero(d > 0)
        z = d[v, u].astype(np.float64)
        x = (u * stride - data.K[i, 0, 2]) / data.K[i, 0, 0] * z
        y = (v * stride - data.K[i, 1, 2]) / data.K[i, 1, 1] * z
        pc = np.stack([x, y, z], 1)
        pts.append(pc @ data.c2w[i, :3, :3].T + data.c2w[i, :3, 3])
    pts = np.concatenate(pts + [data.c2w[:, :3, 3]])
    if len(pts) <= data.n:
        raise SceneError("no valid depth pixels in any frame")
    lo = np.percentile(pts, 0.1, axis=0) - margin
    hi = np.percentile(pts, 99.9, axis=0) + margin
    return np.stack([lo, hi])


def frustum_bounds(data: FrameData, far: float, margin: float) -> np.ndarray:
    """(2, 3) bounds of all camera frusta cut at depth ``far`` (RGB only: no depth known)."""
    h, w = data.hw
    corners_px = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], dtype=np.float64)
    pts = [data.c2w[:, :3, 3]]
    for i in range(data.n):
        x = (corners_px[:, 0] - data.K[i, 0, 2]) / data.K[i, 0, 0] * far
        y = (corners_px[:, 1] - data.K[i, 1, 2]) / data.K[i, 1, 1] * far
        pc = np.stack([x, y, np.full(4, far)], 1)
        pts.append(pc @ data.c2w[i, :3, :3].T + data.c2w[i, :3, 3])
    pts = np.concatenate(pts)
    return np.stack([pts.min(0) - margin, pts.max(0) + margin])


def frame_data_from_scene(scene, use_depth: bool = True) -> FrameData:
    """Load every posed frame of ``scene`` (a :class:`~clr3d_core.scene.SceneData`) into arrays.

    Distortion is not modelled by the field: frames with distortion are refused. All frames must
    share one image size.
    """
    from ..scene import images as scene_images

    if not scene.has_poses:
        raise SceneError("the scene has frames without poses; estimate poses first", scene.root)
    frames = scene.frames
    if not frames:
        raise SceneError("the scene has no frames", scene.root)
    sizes = {(f.intrinsics.height, f.intrinsics.width) for f in frames}
    if len(sizes) != 1:
        raise SceneError(f"frames have different image sizes {sorted(sizes)}", scene.root)
    if any(f.intrinsics.has_distortion for f in frames):
        raise SceneError("the field needs undistorted images; frames have lens distortion",
                         scene.root)
    imgs = np.stack([scene_images.load_image(f) for f in frames])
    depth = None
    if use_depth and scene.has_depth:
        depth = np.stack([scene_images.load_depth(f) for f in frames]).astype(np.float32)
    K = np.stack([f.intrinsics.K for f in frames])
    c2w = np.stack([np.asarray(f.c2w, dtype=np.float64) for f in frames])
    cp = np.array([f.capture_point for f in frames], dtype=np.int64)
    log.info("loaded %d frames %dx%d%s", len(frames), imgs.shape[2], imgs.shape[1],
             " with depth" if depth is not None else "")
    return FrameData(imgs, K, c2w, depth, cp, tuple(f.name for f in frames))
