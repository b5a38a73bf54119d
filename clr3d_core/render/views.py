"""Choosing a camera: the scene frame that sees most of a set of target points.

A target point counts as seen by a camera when it projects inside the image in front of the
camera and the ray from the camera towards it reaches it: the first surface hit is at least as far
as the point (less a tolerance), or the hit belongs to the instance the point stands for (an
instance's centre lies inside it, so the ray meets the instance's own surface first).

When the points stand for instances (:func:`instance_targets`), :func:`best_view` counts every
instance alike, whatever its size: a camera scores the sum over the instances of the share of
each one's points it sees, so that an answer about a dresser and three books is shown from where
the books are seen too, not from where the dresser fills the most pixels.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from .camera import Camera
from .renderer import MeshRenderer

TOLERANCE_M = 0.05
"""A point counts as reached when the first surface hit is at most this much nearer (metres)."""


def instance_targets(instances: Sequence, per_instance: int = 200
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Target points for a set of instances (:class:`~clr3d_core.reason.sceneview.Instance`):
    up to ``per_instance`` of each one's voxel points (evenly strided), or its box centre when
    it has none. Returns (n, 3) float64 world-frame points and (n,) int64 the id each point
    stands for (the ``instances`` argument of :func:`visible_counts` and :func:`best_view`)."""
    points, owners = [np.zeros((0, 3))], [np.zeros(0, np.int64)]
    for inst in instances:
        pts = np.asarray(inst.points if inst.points is not None and len(inst.points)
                         else inst.center[None], np.float64).reshape(-1, 3)
        pts = pts[::max(len(pts) // max(per_instance, 1), 1)]
        points.append(pts)
        owners.append(np.full(len(pts), inst.id, np.int64))
    return np.concatenate(points), np.concatenate(owners)


def _owners(points: np.ndarray, instances: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """``points`` as (n, 3) float64 and ``instances`` as (n,) int64 (-1 for every point when
    None); InputError when the two lengths differ."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    inst = np.full(len(pts), -1, np.int64) if instances is None else \
        np.asarray(instances, np.int64).reshape(-1)
    if inst.shape != (len(pts),):
        raise InputError(f"instances must hold one id per point ({len(pts)}), got {inst.shape}")
    return pts, inst


def _seen(renderer: MeshRenderer, cameras: Sequence[Camera], pts: np.ndarray, inst: np.ndarray,
          tolerance_m: float, hidden) -> tuple[np.ndarray, np.ndarray]:
    """(camera index, point index) of every (camera, point) pair where the camera sees the
    point (see the module docstring); two (m,) int arrays."""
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
        return ci, pi
    t, vertex = renderer.cast(o, d, hidden)  # t in units of |d|: 1.0 is the point itself
    length = np.linalg.norm(d, axis=1)
    reached = t * length >= length - tolerance_m
    own = (inst[pi] >= 0) & (vertex >= 0)
    own[own] = renderer.mesh.instance[vertex[own]] == inst[pi][own]
    keep = reached | own
    return ci[keep], pi[keep]


def visible_counts(renderer: MeshRenderer, cameras: Sequence[Camera], points: np.ndarray,
                   instances: np.ndarray | None = None, tolerance_m: float = TOLERANCE_M,
                   hidden=()) -> np.ndarray:
    """How many of ``points`` each camera sees (see the module docstring).

    points : (n, 3) world frame. instances : (n,) int instance id each point stands for, or
    -1 / None for a plain surface point. Returns (len(cameras),) int64.
    """
    pts, inst = _owners(points, instances)
    if len(pts) == 0 or len(cameras) == 0:
        return np.zeros(len(cameras), np.int64)
    ci, _ = _seen(renderer, cameras, pts, inst, tolerance_m, hidden)
    return np.bincount(ci, minlength=len(cameras)).astype(np.int64)


def best_view(renderer: MeshRenderer, cameras: Sequence[Camera], points: np.ndarray,
              instances: np.ndarray | None = None) -> int:
    """Index of the camera that sees most of ``points`` (the first such camera on ties; 0 when
    there are no points or no camera sees any). With ``instances`` (see
    :func:`visible_counts`), each instance weighs alike: a point counts 1 / the number of points
    standing for its instance (plain surface points, id -1, count 1 each)."""
    if len(cameras) == 0:
        raise InputError("there is no camera to choose from")
    pts, inst = _owners(points, instances)
    if len(pts) == 0:
        return 0
    _, which, size = np.unique(inst, return_inverse=True, return_counts=True)
    weight = np.where(inst >= 0, 1.0 / size[which.reshape(-1)], 1.0)
    ci, pi = _seen(renderer, cameras, pts, inst, TOLERANCE_M, ())
    score = np.bincount(ci, weights=weight[pi], minlength=len(cameras))
    return int(np.argmax(score)) if score.max(initial=0.0) > 0 else 0


def overview_view(renderer: MeshRenderer, cameras: Sequence[Camera], instances: Sequence) -> int:
    """Index of the camera that sees the most of ``instances``
    (:class:`~clr3d_core.reason.sceneview.Instance`, by their box centres; each alike): the
    picture of the scene when nothing in particular is to be looked at. 0 when there is none."""
    centres = np.array([i.center for i in instances], np.float64).reshape(-1, 3)
    return best_view(renderer, cameras, centres, np.array([i.id for i in instances], np.int64))
