"""Distances between surfaces: Chamfer distance of two triangle meshes."""

from __future__ import annotations

import numpy as np


def sample_surface(vertices: np.ndarray, faces: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) points drawn uniformly (by area) on the triangles ``faces`` (m, 3) of
    ``vertices`` (k, 3)."""
    tri = np.asarray(vertices, np.float64)[np.asarray(faces, np.int64)]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if len(tri) == 0 or area.sum() <= 0:
        return np.zeros((0, 3))
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(tri), n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    a, b, c = tri[pick, 0], tri[pick, 1], tri[pick, 2]
    return ((1 - s)[:, None] * a + (s * (1 - r2))[:, None] * b + (s * r2)[:, None] * c)


def chamfer(pred: np.ndarray, gt: np.ndarray) -> dict[str, float]:
    """Chamfer distance between point sets ``pred`` (n, 3) and ``gt`` (m, 3), metres.

    Returns ``accuracy_m`` (mean distance pred -> gt), ``completeness_m`` (gt -> pred) and
    ``chamfer_m``, their mean.
    """
    from scipy.spatial import cKDTree

    if len(pred) == 0 or len(gt) == 0:
        return {"accuracy_m": float("inf"), "completeness_m": float("inf"),
                "chamfer_m": float("inf")}
    acc = float(cKDTree(gt).query(pred, workers=-1)[0].mean())
    comp = float(cKDTree(pred).query(gt, workers=-1)[0].mean())
    return {"accuracy_m": acc, "completeness_m": comp, "chamfer_m": 0.5 * (acc + comp)}


def mesh_chamfer(pred_vertices, pred_faces, gt_vertices, gt_faces, n: int = 200_000,
                 seed: int = 0) -> dict[str, float]:
    """:func:`chamfer` of ``n`` surface samples of each mesh."""
    return chamfer(sample_surface(pred_vertices, pred_faces, n, seed),
                   sample_surface(gt_vertices, gt_faces, n, seed + 1))
