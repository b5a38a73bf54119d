"""Fusing per-pixel feature maps into a sparse voxel feature grid (paper §4.2, 3D-2D alignment).

The paper aligns voxel features to pixel features with ``L = sum_i w_i ||f_i - F(r)||`` over the
samples ``i`` of every ray ``r``, where ``F(r)`` is the pixel's feature, ``f_i`` the voxel feature
at sample ``i`` and ``w_i`` its rendering weight under the frozen density. Here a sample's
feature is that of its nearest grid node. With the squared L2 norm the loss separates per node
and its minimiser is closed-form — the rendering-weighted mean of the pixel features reaching
the node::

    f_k = sum_{(r, i) -> k} w_i F(r) / sum_{(r, i) -> k} w_i

:func:`fuse_features` computes it in one pass over the frames (scatter-add); :func:`refine_l1`
then optionally lowers the paper's L1 loss by gradient steps from that start.

Features are stored only on occupied nodes (``field.occupancy``) that some ray reached: a
:class:`FeatureGrid` holds their flat-table rows (grid conventions of
:mod:`clr3d_core.field.grid`) and an ``(M, D)`` table.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, SceneError
from ..field.frames import FrameData
from ..field.grid import GridGeometry
from ..jobs import CancelToken, Progress, check, report
from ..storage import write_npz

log = logging.getLogger(__name__)

FORMAT = "clr3d-feature-grid"
VERSION = 1


@dataclass
class FeatureGrid:
    """Voxel features on the occupied nodes of a field's grid.

    geometry : the grid (same as the field's).
    rows : (M,) int64 sorted flat-table rows of the nodes that hold a feature.
    features : (M, D) float32 features.
    weight : (M,) float32 total rendering weight that reached each node.
    """

    geometry: GridGeometry
    rows: np.ndarray
    features: np.ndarray
    weight: np.ndarray

    @property
    def dim(self) -> int:
        return int(self.features.shape[1])

    def points(self) -> np.ndarray:
        """(M, 3) float64 world positions of the nodes that hold a feature."""
        g = self.geometry
        return np.asarray(g.origin) + g.unflat_index(self.rows) * g.voxel_size

    def query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Features of the nearest node of each world point (n, 3).

        Returns (n, D) float32 features (0 where the nearest node holds none) and (n,) bool
        ``found``.
        """
        g = self.geometry
        ijk = np.round((np.asarray(points, np.float64) - np.asarray(g.origin)) / g.voxel_size)
        inside = ((ijk >= 0) & (ijk < np.asarray(g.shape))).all(1)
        rows = g.flat_index(np.where(inside[:, None], ijk, 0).astype(np.int64))
        pos = np.searchsorted(self.rows, rows).clip(0, max(len(self.rows) - 1, 0))
        found = inside & (len(self.rows) > 0) & (self.rows[pos] == rows) if len(self.rows) \
            else np.zeros(len(rows), bool)
        out = np.zeros((len(rows), self.dim), np.float32)
        out[found] = self.features[pos[found]]
        return out, found


def _feature_rays(K: np.ndarray, c2w: np.ndarray, img_hw, feat_hw):
    """Rays at feature-map resolution: intrinsics rescaled from the image to the map."""
    from ..field.frames import camera_rays

    (H, W), (h, w) = img_hw, feat_hw
    sx, sy = w / W, h / H
    Kf = np.array([[K[0, 0] * sx, 0, (K[0, 2] + 0.5) * sx - 0.5],
                   [0, K[1, 1] * sy, (K[1, 2] + 0.5) * sy - 0.5], [0, 0, 1.0]])
    return camera_rays(Kf, c2w, h, w)


def _resample_depth(depth: np.ndarray, feat_hw) -> np.ndarray:
    """Nearest-pixel resampling of a depth map (H, W) to the feature map size (h, w)."""
    H, W = depth.shape
    h, w = feat_hw
    v = np.minimum(((np.arange(h) + 0.5) * H / h).astype(int), H - 1)
    u = np.minimum(((np.arange(w) + 0.5) * W / w).astype(int), W - 1)
    return depth[v][:, u]


def _frame_samples(field, data: FrameData, i: int, feat_hw, slot_of, cfg, guide, chunk: int,
                   min_weight: float = 0.0):
    """Yield (ray index (n,), slot (n,), weight (n,)) per chunk of frame ``i``'s feature rays.

    Samples with the same ray and node are merged (weights summed); samples whose rendering
    weight is at most ``min_weight`` (and ``cfg.fast_alpha_threshold``) are dropped.
    """
    import torch

    from ..field.grid import corners
    from ..field.render import band_samples

    o, d = _feature_rays(data.K[i], data.c2w[i], data.hw, feat_hw)
    if data.depth is not None:
        centre = torch.from_numpy(_resample_depth(data.depth[i], feat_hw).reshape(-1).copy())
        centre = torch.where(centre > 0, centre, torch.full_like(centre, float("inf")))
    else:
        centre = torch.from_numpy(guide.hit_depth(o.numpy(), d.numpy()))
    g = field.geometry
    origin = torch.tensor(g.origin, dtype=torch.float32)
    shape = torch.tensor(g.shape)
    ny, nz = g.shape[1], g.shape[2]
    m = int(slot_of.max()) + 1
    hit = torch.isfinite(centre).nonzero().squeeze(1)
    for start in range(0, len(hit), chunk):
        rays = hit[start:start + chunk]
        oo, dd = o[rays], d[rays]
        t, steps = band_samples(centre[rays], dd.norm(dim=1), cfg.band, cfg.band_samples, False)
        r, s = t.shape
        pts = (oo[:, None] + dd[:, None] * t[..., None]).reshape(-1, 3)
        c = corners(g, pts)
        keep = (c.inside & field.occupied(c)).nonzero().squeeze(1)
        a = field.alpha(c.subset(keep), steps.reshape(-1)[keep] / g.voxel_size)
        alpha = torch.zeros(r * s).index_put((keep,), a).view(r, s)
        trans = torch.cumprod(torch.cat([torch.ones(r, 1), 1 - alpha + 1e-10], 1), 1)[:, :-1]
        w = (alpha * trans).reshape(-1)
        sel = (w > max(cfg.fast_alpha_threshold, min_weight)).nonzero().squeeze(1)
        ijk = torch.round((pts[sel] - origin) / g.voxel_size).long()
        ijk = torch.minimum(ijk.clamp_min(0), shape - 1)
        slot = slot_of[(ijk[:, 0] * ny + ijk[:, 1]) * nz + ijk[:, 2]]
        ok = slot >= 0
        ray = (sel // s)[ok] + start
        key = ray * m + slot[ok]
        uniq, inv = torch.unique(key, return_inverse=True)
        wsum = torch.zeros(len(uniq)).index_add_(0, inv, w[sel][ok])
        yield hit[uniq // m], uniq % m, wsum


def _slots(field):
    """Dense (n_nodes,) int64 map node row -> slot in the sparse table (-1: not stored)."""
    import torch

    occ = field.occupancy.cpu()
    rows = occ.nonzero().squeeze(1)
    slot_of = torch.full((len(occ),), -1, dtype=torch.int64)
    slot_of[rows] = torch.arange(len(rows))
    return rows, slot_of


def _check_maps(feature_maps, data: FrameData) -> tuple[int, int, int]:
    if len(feature_maps) != data.n:
        raise InputError(f"got {len(feature_maps)} feature maps for {data.n} frames")
    shapes = {tuple(np.shape(feature_maps[i])) for i in range(min(data.n, 4))}
    first = np.shape(feature_maps[0])
    if len(first) != 3 or len(shapes) != 1:
        raise InputError(f"feature maps must all be (h, w, D); got shapes {sorted(shapes)}")
    return int(first[0]), int(first[1]), int(first[2])


def fuse_features(field, data: FrameData, feature_maps, cfg, guide=None,
                  progress: Progress | None = None, cancel: CancelToken | None = None,
                  chunk: int = 8192, min_weight: float = 1e-2) -> FeatureGrid:
    """Closed-form fusion of per-pixel features into the field's occupied voxels.

    Parameters
    ----------
    field : a fitted :class:`~clr3d_core.field.model.RadianceField` (its density is frozen).
    data : the frames the maps belong to (poses, and depth to place samples when present).
    feature_maps : per frame an (h, w, D) float array (any h, w; e.g. a list or an (N, h, w, D)
        array, read one frame at a time so a memory map works).
    cfg : the :class:`~clr3d_core.field.FieldConfig` (band, band_samples, fast_alpha_threshold).
    guide : a :class:`~clr3d_core.field.views.SurfaceGuide`, used without depth (built if None).
    min_weight : samples with a rendering weight at most this are left out (they barely move
        the mean, and each kept sample costs a D-wide gather and scatter).

    Returns
    -------
    FeatureGrid with the rendering-weighted mean feature of every node some ray reached.
    """
    import torch

    h, w, dim = _check_maps(feature_maps, data)
    if data.depth is None and guide is None:
        from ..field.views import SurfaceGuide

        guide = SurfaceGuide(field)
    rows, slot_of = _slots(field)
    if len(rows) == 0:
        raise SceneError("the field has no occupied voxel to hold features")
    acc = torch.zeros(len(rows), dim)
    wsum = torch.zeros(len(rows))
    with torch.no_grad():
        for i in range(data.n):
            check(cancel)
            fmap = torch.as_tensor(np.asarray(feature_maps[i], dtype=np.float32)).reshape(-1, dim)
            for ray, slot, wt in _frame_samples(field, data, i, (h, w), slot_of, cfg, guide,
                                                chunk, min_weight):
                acc.index_add_(0, slot, fmap[ray] * wt[:, None])
                wsum.index_add_(0, slot, wt)
            report(progress, i + 1, data.n, "fusing features")
    reached = wsum > 0
    feats = acc[reached] / wsum[reached][:, None]
    log.info("fused %d-d features into %d of %d occupied voxels", dim, int(reached.sum()),
             len(rows))
    return FeatureGrid(field.geometry, rows[reached].numpy().astype(np.int64),
                       feats.numpy().astype(np.float32), wsum[reached].numpy())


def refine_l1(grid: FeatureGrid, field, data: FrameData, feature_maps, cfg, iterations: int = 20,
              lr: float = 1e-2, frames_per_step: int = 4, seed: int = 0, guide=None,
              cancel: CancelToken | None = None) -> FeatureGrid:
    """Lower the paper's L1 alignment loss ``sum_i w_i |f_i - F(r)|_1`` from ``grid`` (Adam).

    Each step uses ``frames_per_step`` random frames. Returns a new :class:`FeatureGrid` on the
    same nodes.
    """
    import torch

    h, w, dim = _check_maps(feature_maps, data)
    if dim != grid.dim:
        raise InputError(f"feature maps have {dim} channels, the grid {grid.dim}")
    if data.depth is None and guide is None:
        from ..field.views import SurfaceGuide

        guide = SurfaceGuide(field)
    slot_of = torch.full((field.geometry.n_nodes,), -1, dtype=torch.int64)
    slot_of[torch.from_numpy(grid.rows)] = torch.arange(len(grid.rows))
    feats = torch.nn.Parameter(torch.from_numpy(grid.features.copy()))
    opt = torch.optim.Adam([feats], lr=lr)
    rng = np.random.default_rng(seed)
    for _ in range(iterations):
        check(cancel)
        opt.zero_grad()
        total = 0.0
        for i in rng.choice(data.n, min(frames_per_step, data.n), replace=False):
            fmap = torch.as_tensor(np.asarray(feature_maps[i], dtype=np.float32)).reshape(-1, dim)
            for ray, slot, wt in _frame_samples(field, data, int(i), (h, w), slot_of, cfg, guide,
                                                8192):
                loss = (wt[:, None] * (feats[slot] - fmap[ray]).abs()).sum() / max(len(ray), 1)
                loss.backward()
                total += float(loss.detach())
        opt.step()
        log.debug("L1 alignment loss %.5f", total)
    return FeatureGrid(grid.geometry, grid.rows.copy(), feats.detach().numpy(), grid.weight.copy())


def save_feature_grid(path: str | Path, grid: FeatureGrid) -> None:
    """Write ``grid`` atomically as a ``.npz`` (format ``clr3d-feature-grid`` version 1)."""
    meta = {"format": FORMAT, "version": VERSION, "geometry": grid.geometry.to_dict()}
    write_npz(path, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8), rows=grid.rows,
              features=grid.features, weight=grid.weight)


def load_feature_grid(path: str | Path) -> FeatureGrid:
    """Read a grid written by :func:`save_feature_grid` (never unpickles)."""
    path = Path(path)
    if not path.is_file():
        raise SceneError("no feature grid here; fuse features first", path)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(z["meta"].tobytes().decode())
            rows, feats, weight = z["rows"], z["features"], z["weight"]
    except (OSError, ValueError, KeyError) as exc:
        raise SceneError(f"not a readable feature grid ({exc})", path) from exc
    if meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise SceneError(f"not a version-{VERSION} feature grid "
                         f"({meta.get('format')!r} v{meta.get('version')})", path)
    if feats.ndim != 2 or len(feats) != len(rows) or len(weight) != len(rows):
        raise SceneError("feature grid arrays have inconsistent lengths", path)
    return FeatureGrid(GridGeometry.from_dict(meta["geometry"]), rows.astype(np.int64),
                       feats.astype(np.float32), weight.astype(np.float32))
