"""Mesh extraction: marching cubes on the density grid, coloured from the colour grid."""

from __future__ import annotations

import logging

import numpy as np

from ..datagen.structures import PartMesh
from ..errors import SceneError

log = logging.getLogger(__name__)

# Default iso-level: activated density (1 / voxel length) where one voxel step has alpha 0.95.
DEFAULT_LEVEL = 3.0


def extract_mesh(field, level: float = DEFAULT_LEVEL, occupied_only: bool = True) -> PartMesh:
    """The iso-surface ``sigma = level`` of ``field`` as a vertex-coloured triangle mesh.

    Parameters
    ----------
    field : a :class:`~clr3d_core.field.model.RadianceField`.
    level : activated density (1 / voxel length) of the surface.
    occupied_only : unoccupied nodes count as empty (removes surfaces in skipped space).

    Returns
    -------
    PartMesh with vertices (n, 3) float64 world frame, faces (m, 3), colours (n, 3) float32.
    """
    import torch
    from skimage.measure import marching_cubes

    from .grid import corners

    geom = field.geometry
    sigma = field.node_sigma().cpu().numpy().astype(np.float32)
    if occupied_only:
        occ = field.occupancy.reshape(geom.shape).cpu().numpy()
        sigma = np.where(occ, sigma, 0.0).astype(np.float32)
    if not (sigma.max() > level > sigma.min()):
        raise SceneError(f"the field has no surface at density level {level} "
                         f"(density range {sigma.min():.3g}..{sigma.max():.3g}); fit it first")
    verts, faces, _, _ = marching_cubes(sigma, level=level)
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
    return PartMesh(verts, faces.astype(np.int64), colours.astype(np.float32))
