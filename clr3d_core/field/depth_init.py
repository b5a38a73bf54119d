"""Depth-guided initialisation: fuse the depth frames into the density and colour grids.

Every grid node in a frame's frustum is projected into its depth map; the signed distance along
the camera axis ``sdf = depth(pixel) - z(node)`` (positive in front of the surface) is
truncated to ``[-truncation, truncation]`` and averaged over the frames that see the node in
front of, or just behind, the surface (a TSDF). Nodes within one voxel of the surface also
average the colour of the pixels they project to. The averaged signed distance is turned into a
density that rises smoothly across the surface, so the initial field already renders the depth
frames well. Nodes no fused frame observed start solid (the inside of walls and furniture),
which is why every training frame is fused by default: in a house, a subset leaves free space
in front of surfaces unobserved, and the short photometric refinement does not carve all of it.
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


def frustum_box(geometry: GridGeometry, K: np.ndarray, c2w: np.ndarray, hw: tuple[int, int],
                far: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Node index range ``[lo, hi)`` (each (3,) int64) of the box around a camera's frustum.

    The frustum runs from the camera centre to depth ``far`` (camera z, metres) through the
    image's outer pixel edges; ``K`` (3, 3), ``c2w`` (4, 4) camera-to-world (x right, y down,
    z forward). Returns ``None`` when the box misses the grid.
    """
    h, w = hw
    corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]])
    rays = np.stack([(corners[:, 0] - K[0, 2]) / K[0, 0], (corners[:, 1] - K[1, 2]) / K[1, 1],
                     np.ones(4)], axis=1) * far
    pts = np.vstack([np.zeros(3), rays]) @ c2w[:3, :3].T + c2w[:3, 3]
    origin = np.asarray(geometry.origin)
    lo = np.floor((pts.min(0) - origin) / geometry.voxel_size).astype(np.int64)
    hi = np.ceil((pts.max(0) - origin) / geometry.voxel_size).astype(np.int64) + 1
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, np.asarray(geometry.shape))
    return (lo, hi) if np.all(hi > lo) else None


def fuse_depth(geometry: GridGeometry, data: FrameData, truncation: float,
               max_frames: int = 0, device: str = "cpu", progress: Progress | None = None,
               cancel: CancelToken | None = None):
    """Average projected signed distances and colours of all nodes over the depth frames.

    ``max_frames`` > 0 fuses at most that many frames, evenly spread; 0 fuses every frame.
    Each frame projects only the nodes in the box around its frustum (out to its farthest
    depth plus ``truncation``): no other node can be in front of, or just behind, its surface.

    Returns
    -------
    tsdf : (n_nodes,) float32 averaged signed distance, metres (0 where unobserved).
    weight : (n_nodes,) float32 number of frames that observed each node.
    colour : (n_nodes, 3) float32 mean colour in [0, 1] of near-surface nodes (0.5 elsewhere).
    colour_weight : (n_nodes,) float32 number of colour observations.
    """
    import torch

    n = int(np.prod(geometry.shape))
    _, ny, nz = geometry.shape
    origin = torch.as_tensor(geometry.origin, dtype=torch.float32, device=device)
    tsdf = torch.zeros(n, device=device)
    weight = torch.zeros(n, device=device)
    col = torch.zeros(n, 3, device=device)
    col_w = torch.zeros(n, device=device)
    h, w = data.hw
    count = data.n if max_frames <= 0 else min(max_frames, data.n)
    frames = np.unique(np.linspace(0, data.n - 1, count).round().astype(int))
    near_band = geometry.voxel_size
    for k, i in enumerate(frames):
        check(cancel)
        report(progress, k + 1, len(frames), "fusing depth")
        valid = data.depth[i][data.depth[i] > 0]
        box = frustum_box(geometry, data.K[i], data.c2w[i], (h, w),
                          float(valid.max()) + truncation) if valid.size else None
        if box is None:
            continue
        axes = [torch.arange(int(a), int(b), device=device) for a, b in zip(*box)]
        gi, gj, gk = torch.meshgrid(*axes, indexing="ij")
        rows = ((gi * ny + gj) * nz + gk).reshape(-1)
        pts = origin + torch.stack([gi, gj, gk], -1).reshape(-1, 3).float() * geometry.voxel_size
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
        local = seen.nonzero().squeeze(1)
        pix = v[local].long() * w + u[local].long()
        d = depth.reshape(-1)[pix]
        sdf = d - z[local]
        ok = (d > 0) & (sdf > -truncation)
        local, sdf, pix = local[ok], sdf[ok], pix[ok]
        idx = rows[local]
        tsdf.index_add_(0, idx, sdf.clamp(max=truncation))
        weight.index_add_(0, idx, torch.ones_like(sdf))
        near = sdf.abs() < near_band
        col.index_add_(0, idx[near], image.reshape(-1, 3)[pix[near]].float() / 255.0)
        col_w.index_add_(0, idx[near], torch.ones(int(near.sum()), device=device))
    tsdf = torch.where(weight > 0, tsdf / weight.clamp_min(1), torch.zeros_like(tsdf))
    col = torch.where(col_w[:, None] > 0, col / col_w.clamp_min(1)[:, None],
                      torch.full_like(col, 0.5))
    return tsdf, weight, col, col_w


def init_from_depth(field, data: FrameData, truncation: float, max_frames: int = 0,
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
