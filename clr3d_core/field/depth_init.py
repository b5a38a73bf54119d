"""Depth-guided initialisation: fuse the depth frames into the density and colour grids.

Every grid node is projected into every depth map; the signed distance along the camera axis
``sdf = depth(pixel) - z(node)`` (positive in front of the surface) is truncated to
``[-truncation, truncation]`` and averaged over the frames that see the node in front of, or
just behind, the surface (a TSDF). Nodes within one voxel of the surface also average the colour
of the pixels they project to. The averaged signed distance is turned into a density that rises
smoothly across the surface, so the initial field already renders the depth frames well.
"""

from __future__ import annotations

import logging

import numpy as np

from ..jobs import CancelToken, Progress, check, report
from .frames import FrameData
from .grid import GridGeometry

log = logging.getLogger(__name__)

# Density (1 / voxel length) behind the surface, and the width of the density ramp in voxels.
SIGMA_SOLID = 10.0
RAMP_VOXELS = 0.25
# Densities below this (one-voxel alpha < 1 %) are set to free space, so they can be skipped.
FREE_SIGMA = 1e-2


def fuse_depth(geometry: GridGeometry, data: FrameData, truncation: float,
               max_frames: int = 200, device: str = "cpu", progress: Progress | None = None,
               cancel: CancelToken | None = None):
    """Average projected signed distances and colours of all nodes over the depth frames.

    Returns
    -------
    tsdf : (n_nodes,) float32 averaged signed distance, metres (0 where unobserved).
    weight : (n_nodes,) float32 number of frames that observed each node.
    colour : (n_nodes, 3) float32 mean colour in [0, 1] of near-surface nodes (0.5 elsewhere).
    colour_weight : (n_nodes,) float32 number of colour observations.
    """
    import torch

    pts = torch.as_tensor(geometry.node_points(), dtype=torch.float32, device=device)
    n = len(pts)
    tsdf = torch.zeros(n, device=device)
    weight = torch.zeros(n, device=device)
    col = torch.zeros(n, 3, device=device)
    col_w = torch.zeros(n, device=device)
    h, w = data.hw
    frames = np.linspace(0, data.n - 1, min(max_frames, data.n)).round().astype(int)
    near_band = geometry.voxel_size
    for k, i in enumerate(np.unique(frames)):
        check(cancel)
        depth = torch.as_tensor(data.depth[i], device=device)
        image = torch.as_tensor(data.images[i], device=device)
        R = torch.as_tensor(data.c2w[i, :3, :3], dtype=torch.float32, device=device)
        t = torch.as_tensor(data.c2w[i, :3, 3], dtype=torch.float32, device=device)
        pc = (pts - t) @ R
        z = pc[:, 2]
        front = z > 1e-3
        zs = torch.where(front, z, torch.ones_like(z))
        u = torch.round(pc[:, 0] / zs * float(data.K[i, 0, 0]) + float(data.K[i, 0, 2]))
        v = torch.round(pc[:, 1] / zs * float(data.K[i, 1, 1]) + float(data.K[i, 1, 2]))
        seen = front & (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
        idx = seen.nonzero().squeeze(1)
        pix = v[idx].long() * w + u[idx].long()
        d = depth.reshape(-1)[pix]
        sdf = d - z[idx]
        ok = (d > 0) & (sdf > -truncation)
        idx, sdf, pix = idx[ok], sdf[ok], pix[ok]
        tsdf.index_add_(0, idx, sdf.clamp(max=truncation))
        weight.index_add_(0, idx, torch.ones_like(sdf))
        near = sdf.abs() < near_band
        col.index_add_(0, idx[near], image.reshape(-1, 3)[pix[near]].float() / 255.0)
        col_w.index_add_(0, idx[near], torch.ones(int(near.sum()), device=device))
        report(progress, k + 1, len(np.unique(frames)), "fusing depth")
    tsdf = torch.where(weight > 0, tsdf / weight.clamp_min(1), torch.zeros_like(tsdf))
    col = torch.where(col_w[:, None] > 0, col / col_w.clamp_min(1)[:, None],
                      torch.full_like(col, 0.5))
    return tsdf, weight, col, col_w


def init_from_depth(field, data: FrameData, truncation: float, max_frames: int = 200,
                    progress: Progress | None = None, cancel: CancelToken | None = None) -> None:
    """Set ``field``'s density and colour grids from the fused depth frames (in place).

    Observed nodes get ``sigma = SIGMA_SOLID * sigmoid(-sdf / (RAMP_VOXELS * voxel))``; nodes
    never observed keep the ``alpha_init`` density. Colour logits are the fused colours.
    """
    import torch

    from .model import set_density_from_sigma

    geom = field.geometry
    tsdf, weight, col, col_w = fuse_depth(geom, data, truncation, max_frames,
                                          str(field.density.device), progress, cancel)
    ramp = RAMP_VOXELS * geom.voxel_size
    sigma_obs = SIGMA_SOLID * torch.sigmoid(-tsdf / ramp)
    sigma_obs = torch.where(sigma_obs < FREE_SIGMA, torch.full_like(sigma_obs, 1e-5), sigma_obs)
    sigma = torch.where(weight > 0, sigma_obs.clamp_min(1e-5), torch.full_like(tsdf, SIGMA_SOLID))
    set_density_from_sigma(field, sigma)
    with torch.no_grad():
        logits = torch.logit(col.clamp(0.02, 0.98))
        field.colour.zero_()
        field.colour[:, :3] = logits
    log.info("depth init: %.1f%% of nodes observed, %.1f%% near the surface",
             100 * float((weight > 0).float().mean()), 100 * float((col_w > 0).float().mean()))
