"""Choosing a camera: the scene frame that sees most of a set of target points.

A target point counts as seen by a camera when it projects inside the image in front of the
camera and the ray from the camera towards it reaches it: the first surface hit is at least as far
as the point (less a tolerance), or the hit belongs to the instance the point stands for (an
instance's centre lies inside it, so the ray meets the instance's own surface first).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from .camera import Camera
from .renderer import MeshRenderer


def visible_counts(renderer: MeshRenderer, cameras: Sequence[Camera], points: np.ndarray,
                   instances: np.ndarray | None = None, tolerance_m: float = 0.05,
                   hidden=()) -> np.ndarray:
    """How many of ``points`` each camera sees (see the module docstring).

    points : (n, 3) world frame. instances : (n,) int instance id each point stands for, or
    -1 / None for a plain surface point. Returns (len(cameras),) int64.
    """
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    inst = np.full(len(pts), -1, np.int64) if instances is None else \
        np.asarray(instances, np.int64).reshape(-1)
    if inst.shape != (len(pts),):
        raise InputError(f"instances must hold one id per point ({len(pts)}), got {inst.shape}")
    counts = np.zeros(len(cameras), np.int64)
    if len(pts) == 0 or len(cameras) == 0:
        return counts
    origins, directions, cam_index, candidate = [], [], [], []
    for c, cam in enumerate(cameras):
        uv, z = cam.project(pts)
        inside = (z > 1e-6) & (uv[:, 0] >= -0.5) & (uv[:, 0] < cam.width - 0.5) & \
            (uv[:, 1] >= -0.5) & (uv[:, 1] < cam.height - 0.5)
        idx = np.flatnonzero(inside)
        origins.append(np.broadcast_to(cam.position, (len(idx), 3)))
        directions.append(pts[idx] - cam.position)
        cam_index.append(np.full(len(idx), c))
        candidate.append(idx)
    o, d = np.concatenate(origins), np.concatenate(directions)
    ci, pi = np.concatenate(cam_index), np.concatenate(candidate)
    if len(o) == 0:
        return counts
    t, vertex = renderer.cast(o, d, hidden)  # t in units of |d|: 1.0 is the point itself
    length = np.linalg.norm(d, axis=1)
    reached = t * length >= length - tolerance_m
    own = (inst[pi] >= 0) & (vertex >= 0)
    own[own] = renderer.mesh.instance[vertex[own]] == inst[pi][own]
    np.add.at(counts, ci[reached | own], 1)
    return counts


def best_view(renderer: MeshRenderer, cameras: Sequence[Camera], points: np.ndarray,
              instances: np.ndarray | None = None) -> int:
    """Index of the camera that sees most of ``points`` (the first such camera on ties; 0 when
    there are no points or no camera sees any)."""
    if len(cameras) == 0:
        raise InputError("there is no camera to choose from")
    counts = visible_counts(renderer, cameras, points, instances)
    return int(np.argmax(counts)) if counts.max(initial=0) > 0 else 0
