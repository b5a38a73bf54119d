"""Metric scale of a reconstruction: from depth maps, from the camera height, or stated.

A reconstruction from images alone has an arbitrary unit. Its scale in metres per unit comes
from (in the order :func:`choose_scale` tries them with ``scale_source="auto"``):

* **depth**: every sparse point seen in an image with a depth map gives the ratio of the
  metric depth at its keypoint to its depth in the reconstruction (both along the camera z
  axis); the scale is the median ratio, robust to keypoints on depth edges.
* **camera height**: a stated height of the cameras above the floor over their median height
  above the floor plane found in the sparse points (needs that floor).
* **scale**: metres per unit, stated by the user.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .align import Floor
from .config import PosesConfig


@dataclass(frozen=True)
class MetricScale:
    """metres_per_unit : the scale (1.0 when ``source`` is "none");
    source : "depth", "camera-height", "scale" or "none";
    samples : how many measurements it rests on (depth ratios, cameras);
    spread : median absolute deviation of the ratios over their median (0 for stated scales)."""

    metres_per_unit: float
    source: str
    samples: int = 0
    spread: float = 0.0

    @property
    def metric(self) -> bool:
        return self.source != "none"


def depth_ratios(c2w: np.ndarray, points: np.ndarray, xy: np.ndarray, idx: np.ndarray,
                 depth: np.ndarray) -> np.ndarray:
    """Metric over reconstruction depth for one image's observed points.

    c2w : (4, 4) camera-to-world (reconstruction frame); points : (m, 3) sparse points;
    xy : (k, 2) COLMAP pixel coordinates of the observations (top-left pixel centre at 0.5);
    idx : (k,) rows of ``points``; depth : (H, W) metres along the camera z axis, 0 = unknown.
    Returns (j,) float64 ratios for observations with valid depth in front of the camera.
    """
    if len(idx) == 0:
        return np.zeros(0)
    w2c = np.linalg.inv(np.asarray(c2w, dtype=np.float64))
    cam = points[idx] @ w2c[:3, :3].T + w2c[:3, 3]
    z = cam[:, 2]
    h, w = depth.shape
    col = np.floor(xy[:, 0]).astype(np.int64)
    row = np.floor(xy[:, 1]).astype(np.int64)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h) & (z > 1e-9)
    d = np.zeros(len(z))
    d[inside] = depth[row[inside], col[inside]]
    ok = inside & (d > 0)
    return d[ok] / z[ok]


def scale_from_depth(c2w: np.ndarray, points: np.ndarray,
                     observations: Sequence[tuple[np.ndarray, np.ndarray]],
                     depth_of: Callable[[int], np.ndarray | None],
                     min_samples: int = 20) -> MetricScale | None:
    """The median metric/reconstruction depth ratio over all images that have depth.

    c2w : (n, 4, 4); observations : per image ``(xy, idx)`` (see :func:`depth_ratios`);
    depth_of : image index -> (H, W) depth in metres, or None when that image has none.
    Returns None when fewer than ``min_samples`` ratios were found.
    """
    ratios = []
    for i, (xy, idx) in enumerate(observations):
        depth = depth_of(i)
        if depth is not None:
            ratios.append(depth_ratios(c2w[i], points, xy, idx, depth))
    r = np.concatenate(ratios) if ratios else np.zeros(0)
    r = r[np.isfinite(r) & (r > 0)]
    if len(r) < min_samples:
        return None
    median = float(np.median(r))
    spread = float(np.median(np.abs(r - median)) / median)
    return MetricScale(median, "depth", samples=int(len(r)), spread=spread)


def scale_from_camera_height(centres: np.ndarray, floor: Floor | None,
                             camera_height: float) -> MetricScale | None:
    """``camera_height`` (metres) over the cameras' median height above ``floor`` (units).

    centres : (n, 3) camera centres, reconstruction frame. None when there is no floor or the
    cameras are not above it.
    """
    if floor is None or len(centres) == 0:
        return None
    heights = np.asarray(centres, dtype=np.float64).reshape(-1, 3) @ floor.normal - floor.offset
    median = float(np.median(heights))
    if median <= 0:
        return None
    spread = float(np.median(np.abs(heights - median)) / median)
    return MetricScale(camera_height / median, "camera-height", samples=len(heights),
                       spread=spread)


def choose_scale(cfg: PosesConfig, from_depth: Callable[[], MetricScale | None],
                 from_height: Callable[[], MetricScale | None]) -> MetricScale:
    """The scale ``cfg.scale_source`` asks for (see the module docstring for "auto").

    from_depth, from_height : compute the depth and camera-height scales on demand (None when
    they cannot). Raises InputError when an explicitly requested source is not available.
    """
    source = cfg.scale_source
    if source == "none":
        return MetricScale(1.0, "none")
    if source in ("auto", "depth"):
        got = from_depth()
        if got is not None:
            return got
        if source == "depth":
            raise InputError("no metric scale from depth: the folder has no depth maps for the "
                             "registered images, or too few sparse points fall on valid depth")
    if source in ("auto", "camera-height") and cfg.camera_height is not None:
        got = from_height()
        if got is not None:
            return got
        if source == "camera-height":
            raise InputError("no metric scale from the camera height: no floor plane was found "
                             "in the sparse points (give --scale instead)")
    if cfg.scale is not None:
        return MetricScale(float(cfg.scale), "scale")
    return MetricScale(1.0, "none")
