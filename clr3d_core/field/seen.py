"""Where the frames saw a surface: a node mask from back-projected depth pixels.

A depth-guided field stays opaque where no frame looked (nodes never observed keep a solid
density, see :mod:`.depth_init`): that is right for rendering, but the boundary between observed
free space and such unseen space (the "shadow" behind furniture, seen from no training camera)
is an iso-surface that no frame saw. :func:`seen_surface_mask` marks the grid nodes near a
back-projected depth pixel, so :func:`~clr3d_core.field.mesh.extract_mesh` keeps only surfaces
that were seen (as TSDF fusion extracts only where its integration weight says so).
"""

from __future__ import annotations

import logging

import numpy as np

from ..errors import InputError
from .frames import FrameData, camera_rays
from .grid import GridGeometry

log = logging.getLogger(__name__)


def seen_surface_mask(geometry: GridGeometry, data: FrameData, dilate: int = 1) -> np.ndarray:
    """(nx, ny, nz) bool: nodes within ``dilate`` face-neighbour steps of the node
    nearest to some back-projected depth pixel of ``data``.

    Parameters
    ----------
    geometry : the grid (index order xyz, nodes at ``origin + i * voxel_size``).
    data : frames with depth (metres along camera z; 0 = no depth); every frame is used.
    dilate : grow the mask by this many nodes (>= 0); one node covers marching-cubes vertices
        that lie on an edge between a seen node and its neighbour.
    """
    from scipy.ndimage import binary_dilation

    if data.depth is None:
        raise InputError("a seen-surface mask needs depth frames")
    if dilate < 0:
        raise InputError(f"dilate must be >= 0, got {dilate}")
    shape = np.asarray(geometry.shape)
    origin = np.asarray(geometry.origin)
    seen = np.zeros(geometry.n_nodes, bool)
    h, w = data.hw
    for i in range(data.n):
        z = data.depth[i].reshape(-1)
        ok = z > 0
        if not ok.any():
            continue
        o, d = camera_rays(data.K[i], data.c2w[i], h, w)
        pts = o.numpy()[ok] + d.numpy()[ok] * z[ok, None]  # world frame (dirs have camera z 1)
        ijk = np.round((pts - origin) / geometry.voxel_size).astype(np.int64)
        inside = ((ijk >= 0) & (ijk < shape)).all(1)
        seen[geometry.flat_index(ijk[inside])] = True
    mask = seen.reshape(geometry.shape)
    if dilate > 0:
        mask = binary_dilation(mask, iterations=dilate)  # 6-neighbourhood steps
    log.debug("seen-surface mask: %.2f%% of nodes", 100.0 * mask.mean())
    return mask
