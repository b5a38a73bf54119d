"""Mesh extraction: marching cubes on the density grid, coloured from the colour grid.

The density is post-activated (:mod:`.model`): between nodes the *raw* grid is interpolated
trilinearly and the softplus comes after. Because softplus is monotonic, the iso-surface
``sigma = level`` of the field that is rendered is exactly the iso-surface
``raw = softplus^-1(level) - shift`` of the raw grid, so marching cubes runs on the raw values:
its linear interpolation along cell edges then places vertices where the rendered field crosses
the level. (Interpolating the activated node densities instead, a steep ramp across the
surface, moved vertices up to half a voxel off it.)
"""

from __future__ import annotations

import logging
import math

import numpy as np

from ..datagen.structures import PartMesh
from ..errors import InputError, SceneError

log = logging.getLogger(__name__)

# Default iso-level: activated density (1 / voxel length) where one voxel step has alpha 0.95.
DEFAULT_LEVEL = 3.0
# Activated density given to unoccupied nodes when ``occupied_only`` (free space).
_FREE_SIGMA = 1e-6


def _raw_of_sigma(sigma: float, shift: float) -> float:
    """The raw density value whose activation ``softplus(raw + shift)`` is ``sigma`` > 0."""
    return sigma + math.log(-math.expm1(-sigma)) - shift


def extract_mesh(field, level: float = DEFAULT_LEVEL, occupied_only: bool = True,
                 seen: np.ndarray | None = None) -> PartMesh:
    """The iso-surface ``sigma = level`` of ``field`` as a vertex-coloured triangle mesh.

    Parameters
    ----------
    field : a :class:`~clr3d_core.field.model.RadianceField`.
    level : activated density (1 / voxel length) of the surface, > 0.
    occupied_only : unoccupied nodes count as empty (removes surfaces in skipped space).
    seen : optional (nx, ny, nz) bool node mask (grid index order xyz) of where a surface was
        observed (:func:`~clr3d_core.field.seen.seen_surface_mask`); a triangle is kept only
        when the node nearest to each of its vertices is seen. None keeps every triangle.

    Returns
    -------
    PartMesh with vertices (n, 3) float64 world frame, faces (m, 3), colours (n, 3) float32.
    """
    import torch
    from skimage.measure import marching_cubes

    from .grid import corners

    geom = field.geometry
    if not level > 0:
        raise InputError(f"the density level must be > 0, got {level}")
    if seen is not None and tuple(np.shape(seen)) != tuple(geom.shape):
        raise InputError(f"the seen mask has shape {tuple(np.shape(seen))}, the grid "
                         f"{tuple(geom.shape)}")
    with torch.no_grad():
        raw = field.density[:, 0].detach().reshape(geom.shape).cpu().numpy().astype(np.float32)
    if occupied_only:
        occ = field.occupancy.reshape(geom.shape).cpu().numpy()
        raw = np.where(occ, raw, np.minimum(raw, _raw_of_sigma(_FREE_SIGMA, field.shift)))
        raw = raw.astype(np.float32)
    raw_level = _raw_of_sigma(level, field.shift)
    if not (raw.max() > raw_level > raw.min()):
        smin, smax = (float(field.sigma(torch.tensor(v))) for v in (raw.min(), raw.max()))
        raise SceneError(f"the field has no surface at density level {level} "
                         f"(density range {smin:.3g}..{smax:.3g}); fit it first")
    verts, faces, _, _ = marching_cubes(raw, level=raw_level)
    faces = faces.astype(np.int64)
    if seen is not None:
        verts, faces = _keep_seen(verts, faces, np.asarray(seen, bool))
    verts = np.asarray(geom.origin) + verts.astype(np.float64) * geom.voxel_size
    with torch.no_grad():
        dev = field.density.device
        pts = torch.as_tensor(verts, dtype=torch.float32, device=dev)
        colours = []
        for start in range(0, len(pts), 1 << 18):
            c = corners(geom, pts[start:start + (1 << 18)])
            colours.append(field.rgb(c).cpu().numpy())
    colours = np.concatenate(colours) if colours else np.zeros((0, 3), np.float32)
    log.debug("extracted %d vertices, %d faces at level %g", len(verts), len(faces), level)
    return PartMesh(verts, faces, colours.astype(np.float32))


def _keep_seen(verts: np.ndarray, faces: np.ndarray, seen: np.ndarray):
    """The triangles whose three vertices (grid index units, (n, 3)) round to seen nodes, with
    unreferenced vertices dropped: (vertices (k, 3), faces (m, 3) reindexed)."""
    ijk = np.clip(np.round(verts).astype(np.int64), 0, np.asarray(seen.shape) - 1)
    vert_seen = seen[ijk[:, 0], ijk[:, 1], ijk[:, 2]]
    faces = faces[vert_seen[faces].all(axis=1)]
    used = np.zeros(len(verts), bool)
    used[faces.ravel()] = True
    new_index = np.cumsum(used) - 1
    return verts[used], new_index[faces]
