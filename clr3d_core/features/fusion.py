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

:class:`FusionConfig` chooses the weights ``w'`` of that mean (always a weighted L2 minimiser):
the rendering weights of all samples, of the samples within a band around each ray's surface
depth (``surface_band``, in voxels; one voxel by default), or each ray's whole weight in the one
node that holds its surface point (``deposit="surface"``). The rendering weights of a
fast field spread a pixel over ~3 nodes along its ray, centred a little in front of the surface;
a node that holds the edge of a small object (a cup on a table, a clock on a wall) then takes in
the pixels of the larger surface behind or beside it; the band keeps each pixel on the surface it
sees. Nodes that a ray reaches but whose ``w'`` are all 0 copy the nearest weighted node
(``fill``; up to ``fill_radius`` voxels away when set, farther ones keep their rendering-weighted
mean), so every choice stores the nodes the rendering weights reach (the surface deposit adds the
few nodes that hold a surface point with too little rendering weight). Measured on 3
held-out generated rooms (``clr3d bench ground``, 3D mIoU, all samples -> one-voxel band ->
surface deposit): semantic 0.880 -> 0.899 -> 0.918, lseg 0.620 -> 0.637 -> 0.606 (pooled
features without the context head).

With the nearest fill alone the band cost instance counts on multi-room scenes and houses
(``clr3d bench segment --features semantic``, test splits: generated houses at 96x72 px 0.82 ->
0.56), while single rooms gained (0.91 -> 0.97). The cause is the fill: the fields of houses
have thick surfaces, so a third of their dense nodes (density > 0.5; 62.6k of 185k in
house-04303, against 1.7k of 84k in a single room) lie 6-14 cm in front of every observed
surface and get no band weight — half of all floor, ceiling and door nodes, whole patches
where the band weight lands on nodes the occupancy does not hold. The nearest fill then copies
labels from a median 5.5 voxels (99th percentile 28) away: a 157-node patch of floor labelled
bookshelf, floor patches labelled plant and vase, each an extra instance. ``fill_radius``
limits the copy to nodes next to a band-weighted one (one voxel behind a cup's surface, where
the nearest fill is what gives the band its grounding gain) and gives the others their own
rendering-weighted mean, what all samples' weights give them (``fill='rendering'`` does that
for all of them).

The default, a one-voxel band with the nearest fill limited to 1.5 voxels, against all samples'
rendering weights (the default until then), on the test splits of generated datasets:
semantic instance counts (``clr3d bench segment --features semantic``) single rooms 0.909 ->
0.970 and 0.88 -> 0.92, multi-room 0.926 -> 0.958 and 0.889 -> 0.889, houses 0.931 -> 0.948,
0.909 -> 0.864 and 0.82 -> 0.80; grounding 3D mIoU (``clr3d bench ground``) semantic 0.880 ->
0.899, lseg with the context head 0.641 -> 0.651; ``clr3d eval`` row "CLR3D w/ semantic" single
rooms 87.6 -> 96.1, multi-room 91.6 -> 93.5, house 91.2 -> 92.3, and row "CLR3D" (lseg) 71.9 ->
67.3, 42.6 -> 43.9 and 44.0 -> 44.0 (211 instead of 216 of 399 questions).

Weighting each pixel further was measured and not kept (twentieth session; a scratch copy of
the fusion, ``lseg`` features of the shipped encoder, ``clr3d bench ground`` on the eleven
training rooms of the ``t_sr`` benchmark dataset, ``--iterations 200``, with pooling and the
context head): 3D mIoU 0.703 with the rendering weights alone, 0.698 with each pixel's weight
times its top softmax probability over the default vocabulary (T = 0.07; a confident pixel
counts more), 0.696 times 1 / depth (a near view, which shows a small object over more
pixels, counts more). The voxels already take the mean of many views. Nor does weighting each
(pixel, node) pair by how near the pixel's surface point lies to the node's centre
(``exp(-d^2 / 2 s^2)``, twenty-first session; same rooms): semantic 0.894 -> 0.899 / 0.898 /
0.896 at s = 0.35 / 0.5 / 0.7 voxels, lseg 0.708 -> 0.708 / 0.706 at 0.35 / 0.5.

Features are stored only on occupied nodes (``field.occupancy``) that some ray reached: a
:class:`FeatureGrid` holds their flat-table rows (grid conventions of
:mod:`clr3d_core.field.grid`) and an ``(M, D)`` table.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import InputError, SceneError
from ..field.frames import FrameData
from ..field.grid import GridGeometry
from ..jobs import CancelToken, Progress, check, report
from ..options import config_key, option
from ..storage import array_json, json_array, write_npz

log = logging.getLogger(__name__)

FORMAT = "clr3d-feature-grid"
VERSION = 1


@dataclass
class FeatureGrid:
    """Voxel features on the occupied nodes of a field's grid.

    geometry : the grid (same as the field's).
    rows : (M,) int64 sorted flat-table rows of the nodes that hold a feature.
    features : (M, D) float32 features.
    weight : (M,) float32 total alignment weight ``w'`` that reached each node (the rendering
        weight with the default :class:`FusionConfig`; 0 for nodes filled from a neighbour;
        the rendering weight of nodes that fall back to it, :attr:`FusionConfig.fill`).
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


DEPOSITS = ("samples", "surface")
FILLS = ("nearest", "rendering", "none")


@dataclass(frozen=True)
class FusionConfig:
    """Which alignment weights ``w'`` the closed-form fusion uses.

    The fused feature of node ``k`` is always the minimiser of the weighted L2 alignment loss
    ``sum_(r, i -> k) w'_(r,i) ||f_k - F(r)||^2`` (the rendering-weighted mean of the pixel
    features reaching it, with ``w'`` for the weights). A ray's *surface depth* ``t_s`` is the
    depth its band of samples is centred on: the observed depth where the frame has depth, else
    the field's ray-cast iso-surface.
    """

    deposit: str = option("samples", "samples: every sample i of a ray r gives its rendering "
                                     "weight w_i to the node that holds it (w' = w_i, limited "
                                     "by surface_band); surface: the ray's whole weight "
                                     "W_r = sum_i w_i goes to the one node that holds its "
                                     "surface point o + t_s d")
    surface_band: float = option(1.0, "with deposit 'samples': keep w' = w_i only for samples "
                                      "within this many voxels of the ray's surface depth "
                                      "(w' = 0 beyond), so a pixel's feature goes to the "
                                      "surface it sees and not to the voxels its ray crosses "
                                      "in front of or behind it; 0: no limit, w' = w_i")
    fill: str = option("nearest", "nodes that some rendering weight reaches but whose w' are "
                                  "all 0 (possible with surface_band or deposit 'surface') "
                                  "have no loss, so any feature minimises it: 'nearest' gives "
                                  "them the feature of the nearest node with weight (the "
                                  "node's mean surface point, with deposit 'surface'), so the "
                                  "grid keeps every node a ray reached; 'rendering' gives "
                                  "them the mean with their own rendering weights w_i (what "
                                  "the default weights give them: no pixel's surface is near "
                                  "the node, so the band has nothing to choose between); "
                                  "'none' leaves them out")
    fill_radius: float = option(1.5, "with fill 'nearest': only nodes within this many voxels "
                                     "of a node with weight copy it; farther ones keep their "
                                     "rendering-weighted mean as with fill 'rendering' (a "
                                     "surface that no pixel's band reaches, a metre from the "
                                     "nearest one that some band does); 0: no limit")

    def __post_init__(self) -> None:
        if self.deposit not in DEPOSITS:
            raise InputError(f"fusion deposit must be one of {DEPOSITS}, got {self.deposit!r}")
        if not self.surface_band >= 0:
            raise InputError(f"fusion surface_band must be non-negative (voxels), got "
                             f"{self.surface_band}")
        if self.fill not in FILLS:
            raise InputError(f"fusion fill must be one of {FILLS}, got {self.fill!r}")
        if not self.fill_radius >= 0:
            raise InputError(f"fusion fill_radius must be non-negative (voxels), got "
                             f"{self.fill_radius}")

    def key(self) -> dict:
        """JSON-serialisable identity, for the keys of caches that hold fused features."""
        return config_key(self)

    def falls_back(self) -> bool:
        """Whether some nodes without alignment weight take their rendering-weighted mean (never
        with every sample's rendering weight, deposit 'samples' and no band: then every node a
        ray reaches has alignment weight)."""
        if self.deposit == "samples" and self.surface_band == 0:
            return False
        return self.fill == "rendering" or (self.fill == "nearest" and self.fill_radius > 0)


def _band_weights(w, t, dir_norm, surface_t, band_m: float):
    """The rendering weights ``w`` (R, S) of samples ``t`` (R, S), 0 where a sample lies more
    than ``band_m`` metres from its ray's surface depth ``surface_t`` (R,); ``dir_norm`` (R,)
    ray direction lengths (``t`` is in their units)."""
    near = ((t - surface_t[:, None]) * dir_norm[:, None]).abs() <= band_m
    return w * near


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


def _frame_samples(volume, data: FrameData, i: int, feat_hw, slot_of, cfg, guide, chunk: int,
                   min_weight: float = 0.0, fusion: FusionConfig | None = None,
                   centroids=None, rendering: bool = False):
    """Yield (ray index (n,), slot (n,), weight (n,)) per chunk of frame ``i``'s feature rays.

    volume : the field's :class:`~clr3d_core.field.density_volume.DensityVolume` (CPU).
    slot_of : (n_nodes,) int64 node row -> slot (-1: not stored).
    fusion : the alignment weights ``w'`` (:class:`FusionConfig`; None: the defaults).
    centroids : with deposit 'surface', an (n_slots, 4) float32 tensor into which each
        deposit adds (W_r * surface point, W_r), world frame; else unused.
    Samples with the same ray and node are merged (weights summed; a ray meets each node's
    nearest-node cell once, so such samples are consecutive); samples whose rendering weight is
    at most ``min_weight`` (and ``cfg.fast_alpha_threshold``) are dropped. Every node a kept
    sample reaches is yielded, with weight 0 where ``w'`` is 0 (so callers see which nodes the
    rendering weights reach); deposit 'surface' yields those pairs, then one pair per ray.
    rendering : also yield, as a fourth (n,) array, each pair's rendering weight ``w_i`` (0 for
        the surface deposit's one pair per ray).
    """
    import torch

    from ..field.render import band_samples

    fusion = fusion or FusionConfig()
    o, d = _feature_rays(data.K[i], data.c2w[i], data.hw, feat_hw)
    if data.depth is not None:
        centre = torch.from_numpy(_resample_depth(data.depth[i], feat_hw).reshape(-1).copy())
        centre = torch.where(centre > 0, centre, torch.full_like(centre, float("inf")))
    else:
        centre = torch.from_numpy(guide.hit_depth(o.numpy(), d.numpy()))
    hit = torch.isfinite(centre).nonzero().squeeze(1)
    m = int(slot_of.max()) + 1
    threshold = max(cfg.fast_alpha_threshold, min_weight)
    band_m = fusion.surface_band * volume.geometry.voxel_size
    for start in range(0, len(hit), chunk):
        rays = hit[start:start + chunk]
        oo, dd = o[rays], d[rays]
        t, steps = band_samples(centre[rays], dd.norm(dim=1), cfg.band, cfg.band_samples, False)
        s = t.shape[1]
        w = volume.weights(oo, dd, t, steps)
        if fusion.deposit == "surface":
            aligned = torch.zeros_like(w)
        elif band_m > 0:
            aligned = _band_weights(w, t, dd.norm(dim=1), centre[rays], band_m)
        else:
            aligned = w
        total = w.sum(1)
        w, aligned = w.reshape(-1), aligned.reshape(-1)
        sel = (w > threshold).nonzero().squeeze(1)
        ray = sel // s
        pts = oo[ray] + dd[ray] * t.reshape(-1)[sel][:, None]
        slot = slot_of[volume.nearest_rows(pts)]
        ok = (slot >= 0).nonzero().squeeze(1)
        ray, slot, wk = ray[ok], slot[ok], aligned[sel[ok]]
        if len(ray):
            uniq, inv = torch.unique_consecutive(ray * m + slot, return_inverse=True)
            wsum = torch.zeros(len(uniq)).index_add_(0, inv, wk)
            if rendering:
                rsum = torch.zeros(len(uniq)).index_add_(0, inv, w[sel[ok]])
                yield rays[uniq // m], uniq % m, wsum, rsum
            else:
                yield rays[uniq // m], uniq % m, wsum
        if fusion.deposit == "surface":
            pts = oo + dd * centre[rays][:, None]
            slot = slot_of[volume.nearest_rows(pts)]
            ok = ((slot >= 0) & (total > threshold)).nonzero().squeeze(1)
            if len(ok):
                if centroids is not None:
                    centroids.index_add_(0, slot[ok], torch.cat(
                        [pts[ok] * total[ok, None], total[ok, None]], 1))
                yield ((rays[ok], slot[ok], total[ok], torch.zeros(len(ok))) if rendering
                       else (rays[ok], slot[ok], total[ok]))


def _slots(field):
    """Dense (n_nodes,) int64 map node row -> slot in the sparse table (-1: not stored)."""
    import torch

    occ = field.occupancy.cpu()
    rows = occ.nonzero().squeeze(1)
    slot_of = torch.full((len(occ),), -1, dtype=torch.int64)
    slot_of[rows] = torch.arange(len(rows))
    return rows, slot_of


def _check_maps(feature_maps, data: FrameData):
    """(h, w, D) of the first map and the map itself (read once: a lazy extractor computes a
    map on every access); the others are checked as they are read (:func:`_feature_map`)."""
    if len(feature_maps) != data.n or data.n == 0:
        raise InputError(f"got {len(feature_maps)} feature maps for {data.n} frames")
    first = np.asarray(feature_maps[0], dtype=np.float32)
    if first.ndim != 3:
        raise InputError(f"feature maps must all be (h, w, D); got shape {first.shape}")
    return (int(first.shape[0]), int(first.shape[1]), int(first.shape[2])), first


def _feature_map(feature_maps, i: int, shape, first=None):
    """Frame ``i``'s map as an (h * w, D) float32 tensor, checked against the first map's
    ``shape``; ``first`` is map 0 when it was read already."""
    import torch

    fmap = first if i == 0 and first is not None else np.asarray(feature_maps[i],
                                                                  dtype=np.float32)
    if fmap.shape != tuple(shape):
        raise InputError(f"feature maps must all be (h, w, D) of one size: map {i} is "
                         f"{fmap.shape}, map 0 {tuple(shape)}")
    return torch.from_numpy(np.ascontiguousarray(fmap)).reshape(-1, shape[2])


class _SampleWeights:
    """The sparse (pixel -> voxel slot) alignment weights of every frame, computed once.

    Frame ``i``'s weights are three (n_i,) arrays: pixel index (int32, row-major in the feature
    map), slot (int32, in the table of occupied nodes) and weight (float32, > 0). Their memory
    is 12 bytes per (pixel, voxel) pair, far less than a D-wide accumulator over all occupied
    voxels, and it tells which voxels any ray reached before any feature is read. ``touched``
    marks the slots that some sample's rendering weight reached (a superset of those with an
    alignment weight when :attr:`FusionConfig.surface_band` is set). When some nodes fall back
    to their rendering weights (:meth:`FusionConfig.falls_back`) each frame also keeps the
    pairs' rendering weights (a fourth (n_i,) float32 array, every pair with a rendering weight
    kept; 16 bytes a pair), and ``rsum`` their totals per slot.
    """

    def __init__(self, field, data: FrameData, feat_hw, cfg, guide, min_weight: float,
                 chunk: int, progress, cancel, total_steps: int,
                 fusion: FusionConfig | None = None) -> None:
        import torch

        from ..field.density_volume import DensityVolume

        fusion = fusion or FusionConfig()
        self.rows, slot_of = _slots(field)
        if len(self.rows) == 0:
            raise SceneError("the field has no occupied voxel to hold features")
        volume = DensityVolume(field, "cpu")
        self.wsum = torch.zeros(len(self.rows))
        self.touched = torch.zeros(len(self.rows), dtype=torch.bool)
        self.centroids = (torch.zeros(len(self.rows), 4)
                          if fusion.deposit == "surface" else None)
        self.fusion, self.geometry = fusion, field.geometry
        self.rendering = fusion.falls_back()
        self.aligned = None  # after compact(): (k,) bool, rows with alignment weight
        self.rsum = torch.zeros(len(self.rows)) if self.rendering else None
        self.frames = []
        for i in range(data.n):
            check(cancel)
            parts = list(_frame_samples(volume, data, i, feat_hw, slot_of, cfg, guide, chunk,
                                        min_weight, fusion, self.centroids, self.rendering))
            if parts:
                pix, slot, w, *wr = (torch.cat(p) for p in zip(*parts))
            else:
                pix = slot = torch.zeros(0, dtype=torch.int64)
                w = torch.zeros(0)
                wr = [torch.zeros(0)] if self.rendering else []
            self.touched[slot] = True
            nz = (w > 0) | (wr[0] > 0) if wr else w > 0
            if not bool(nz.all()):
                pix, slot, w, wr = pix[nz], slot[nz], w[nz], [r[nz] for r in wr]
            self.wsum.index_add_(0, slot, w)
            if wr:
                self.rsum.index_add_(0, slot, wr[0])
            self.frames.append((pix.int(), slot.int(), w, *wr))
            report(progress, i + 1, total_steps, "fusion weights")

    def compact(self):
        """Renumber slots to the voxels with an alignment weight; returns their (k,) node rows,
        the (k,) total weights and the (u,) node rows that only the rendering weights reached.

        When nodes fall back (:meth:`FusionConfig.falls_back`), the voxels that only the
        rendering weights reached (with ``fill_radius``: those of them farther than it from
        every voxel with alignment weight) keep their pairs with the rendering weights instead,
        and are returned among the rows with their rendering-weight totals; every frame's pairs
        become (pix, slot, weight), and ``aligned`` marks the rows with alignment weight.
        """
        import torch

        reached = self.wsum > 0
        if self.rendering:
            fallback = self.touched & ~reached
            if self.fusion.fill == "nearest":
                fallback &= torch.from_numpy(_far_from(
                    self.geometry, self.rows.numpy(), reached.numpy(), fallback.numpy(),
                    self.fusion.fill_radius))
            self.frames = [_rendering_fallback(f, reached, fallback) for f in self.frames]
            self.wsum = torch.where(reached, self.wsum, torch.where(fallback, self.rsum, 0.0))
            aligned = reached
            reached = self.wsum > 0
            self.aligned = aligned[reached].numpy()
        new = torch.cumsum(reached.int(), 0, dtype=torch.int32) - 1
        self.frames = [(pix, new[slot.long()], w) for pix, slot, w in self.frames]
        if self.centroids is not None:
            c = self.centroids[reached]
            self.centroids = (c[:, :3] / c[:, 3:].clamp_min(1e-12)).double().numpy()
        return self.rows[reached], self.wsum[reached], self.rows[self.touched & ~reached]


def _rendering_fallback(frame, reached, fallback):
    """One frame's (pix, slot, w', w) pairs as (pix, slot, weight): ``w'`` where the slot has
    some alignment weight (``reached`` (n_slots,) bool), the rendering weight ``w`` where it is
    in ``fallback`` (n_slots,) bool, else 0; pairs left with weight 0 are dropped."""
    pix, slot, w, wr = frame
    s = slot.long()
    w = w.where(reached[s], wr.where(fallback[s], 0.0))
    nz = w > 0
    return pix[nz], slot[nz], w[nz]


def _far_from(geometry: GridGeometry, rows: np.ndarray, reached: np.ndarray,
              candidates: np.ndarray, radius: float) -> np.ndarray:
    """(n,) bool: the ``candidates`` (n,) bool among node rows ``rows`` (n,) farther than
    ``radius`` voxels from every ``reached`` (n,) bool node (all of them when none is)."""
    from scipy.spatial import cKDTree

    out = np.zeros(len(rows), bool)
    if not candidates.any():
        return out
    if not reached.any():
        return candidates.copy()
    ijk = geometry.unflat_index(rows)
    dist, _ = cKDTree(ijk[reached]).query(ijk[candidates], k=1,
                                          distance_upper_bound=radius + 1e-6)
    out[np.flatnonzero(candidates)] = ~np.isfinite(dist)
    return out


def _fill_nearest(geometry: GridGeometry, rows: np.ndarray, features: np.ndarray,
                  weight: np.ndarray, empty: np.ndarray, centroids: np.ndarray | None = None,
                  chunk: int = 65536, source: np.ndarray | None = None):
    """Give the node rows ``empty`` (u,) the features of their nearest node of ``rows`` (k,)
    with weight 0: nearest by the distance from the empty node's position to ``centroids``
    (k, 3) world frame, the mean surface point each node holds, when given; else between node
    positions; only among the rows ``source`` (k,) bool when given. Returns the merged (sorted
    rows, (k + u, D) features, (k + u,) weights); the features are written into one new array,
    ``chunk`` rows at a time."""
    from scipy.spatial import cKDTree

    pick = np.arange(len(rows)) if source is None else np.flatnonzero(source)
    if len(empty) == 0 or len(pick) == 0:
        return rows, features, weight
    origin = np.asarray(geometry.origin)
    sites = (centroids if centroids is not None
             else origin + geometry.unflat_index(rows) * geometry.voxel_size)
    _, near = cKDTree(sites[pick]).query(
        origin + geometry.unflat_index(empty) * geometry.voxel_size, k=1)
    near = pick[near]
    merged = np.sort(np.concatenate([rows, empty]))
    at_rows, at_empty = np.searchsorted(merged, rows), np.searchsorted(merged, empty)
    feats = np.empty((len(merged), features.shape[1]), features.dtype)
    wts = np.zeros(len(merged), weight.dtype)
    feats[at_rows] = features
    wts[at_rows] = weight
    for a in range(0, len(empty), chunk):
        feats[at_empty[a:a + chunk]] = features[near[a:a + chunk]]
    return merged, feats, wts


def fuse_features(field, data: FrameData, feature_maps, cfg, guide=None,
                  progress: Progress | None = None, cancel: CancelToken | None = None,
                  chunk: int = 8192, min_weight: float = 1e-2,
                  fusion: FusionConfig | None = None) -> FeatureGrid:
    """Closed-form fusion of per-pixel features into the field's occupied voxels.

    Two passes: the rendering weights of every (pixel, voxel) pair are computed first (they do
    not depend on the features; :class:`_SampleWeights`), then each frame's map is read once
    and accumulated into the reached voxels by a gather-multiply-scatter in fixed-size chunks
    (float32 accumulators; one reused buffer, so no large temporary is allocated per frame).

    Parameters
    ----------
    field : a fitted :class:`~clr3d_core.field.model.RadianceField` (its density is frozen).
    data : the frames the maps belong to (poses, and depth to place samples when present).
    feature_maps : per frame an (h, w, D) float array (any h, w; e.g. a list or an (N, h, w, D)
        array, read one frame at a time, once, so a memory map or a lazy extractor works).
    cfg : the :class:`~clr3d_core.field.FieldConfig` (band, band_samples, fast_alpha_threshold).
    guide : a :class:`~clr3d_core.field.views.SurfaceGuide`, used without depth (built if None).
    chunk : rays per batch of the weight pass, and (pixel, voxel) pairs per batch of the
        accumulation.
    min_weight : samples with a rendering weight at most this are left out (they barely move
        the mean, and each kept sample costs a D-wide gather and scatter).
    fusion : the alignment weights (:class:`FusionConfig`; None: its defaults).

    Returns
    -------
    FeatureGrid with the ``w'``-weighted mean feature of every node some ray reached (nodes
    without alignment weight filled as ``fusion.fill`` says).
    """
    import torch

    fusion = fusion or FusionConfig()
    shape, first = _check_maps(feature_maps, data)
    h, w, dim = shape
    if data.depth is None and guide is None:
        from ..field.views import SurfaceGuide

        guide = SurfaceGuide(field)
    with torch.no_grad():
        weights = _SampleWeights(field, data, (h, w), cfg, guide, min_weight, chunk, progress,
                                 cancel, 2 * data.n, fusion)
        rows, wsum, empty = weights.compact()
        acc = torch.zeros(len(rows), dim)
        buf = torch.empty(chunk, dim)
        for i, (pix, slot, wt) in enumerate(weights.frames):
            check(cancel)
            fmap = _feature_map(feature_maps, i, shape, first)
            first = None
            for a in range(0, len(pix), chunk):
                part = buf[:len(pix[a:a + chunk])]
                torch.index_select(fmap, 0, pix[a:a + chunk], out=part)
                part.mul_(wt[a:a + chunk, None])
                acc.index_add_(0, slot[a:a + chunk], part)
            report(progress, data.n + i + 1, 2 * data.n, "fusing features")
        acc.div_(wsum[:, None])
    rows, feats, wsum = rows.numpy().astype(np.int64), acc.numpy(), wsum.numpy()
    if fusion.fill == "nearest":
        rows, feats, wsum = _fill_nearest(field.geometry, rows, feats, wsum,
                                          empty.numpy().astype(np.int64), weights.centroids,
                                          source=weights.aligned)
    log.info("fused %d-d features into %d of %d occupied voxels (%d of them from the nearest "
             "surface voxel)", dim, len(rows), len(weights.rows),
             len(empty) if fusion.fill == "nearest" else 0)
    return FeatureGrid(field.geometry, rows, feats, wsum)


def refine_l1(grid: FeatureGrid, field, data: FrameData, feature_maps, cfg, iterations: int = 20,
              lr: float = 1e-2, frames_per_step: int = 4, seed: int = 0, guide=None,
              cancel: CancelToken | None = None,
              fusion: FusionConfig | None = None) -> FeatureGrid:
    """Lower the paper's L1 alignment loss ``sum_i w'_i |f_i - F(r)|_1`` from ``grid`` (Adam),
    with the weights ``w'`` of ``fusion`` (pass the one ``grid`` was fused with).

    Each step uses ``frames_per_step`` random frames. Returns a new :class:`FeatureGrid` on the
    same nodes (nodes without ``w'``, filled or fallen back to their rendering weights, keep
    their features).
    """
    import torch

    from ..field.density_volume import DensityVolume

    shape, first = _check_maps(feature_maps, data)
    h, w, dim = shape
    if dim != grid.dim:
        raise InputError(f"feature maps have {dim} channels, the grid {grid.dim}")
    if data.depth is None and guide is None:
        from ..field.views import SurfaceGuide

        guide = SurfaceGuide(field)
    volume = DensityVolume(field, "cpu")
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
            fmap = _feature_map(feature_maps, int(i), shape, first)
            for ray, slot, wt in _frame_samples(volume, data, int(i), (h, w), slot_of, cfg,
                                                guide, 8192, fusion=fusion):
                loss = (wt[:, None] * (feats[slot] - fmap[ray]).abs()).sum() / max(len(ray), 1)
                loss.backward()
                total += float(loss.detach())
        opt.step()
        log.debug("L1 alignment loss %.5f", total)
    return FeatureGrid(grid.geometry, grid.rows.copy(), feats.detach().numpy(), grid.weight.copy())


STORED_FEATURES = np.float16
"""The precision :func:`save_feature_grid` keeps features in: half the disk of float32. Every
extractor's features are unit vectors, so their fused means lie in [-1, 1], where rounding moves
a component by at most 2.5e-4. Measured in the twenty-fifth session: on two ``t_sr`` rooms
(179,245 and 99,320 voxels) no voxel's grounded label changed and no label probability moved by
more than 1.2e-4; the 2,131 questions of the three decision datasets got the same answers."""


def as_stored(grid: FeatureGrid) -> FeatureGrid:
    """``grid`` with its features rounded to :data:`STORED_FEATURES` (kept as float32), as
    :func:`load_feature_grid` reads them back: a grid just fused grounds exactly as its cache
    will."""
    return replace(grid, features=grid.features.astype(STORED_FEATURES).astype(np.float32))


def save_feature_grid(path: str | Path, grid: FeatureGrid) -> None:
    """Write ``grid`` atomically as an uncompressed ``.npz`` (format ``clr3d-feature-grid``
    version 1) with its features in :data:`STORED_FEATURES`. Float features hardly compress:
    for the demo room's 145,338 x 384 lseg features, zlib took 15.0 s to write 203 MB
    (float32) and 2.3 s to read them back, the plain archive 0.5 s and 0.4 s for 225 MB
    (twenty-fifth session); in float16 it is 112 MB."""
    meta = {"format": FORMAT, "version": VERSION, "geometry": grid.geometry.to_dict()}
    write_npz(path, compress=False, meta=json_array(meta), rows=grid.rows,
              features=grid.features.astype(STORED_FEATURES), weight=grid.weight)


def load_feature_grid(path: str | Path) -> FeatureGrid:
    """Read a grid written by :func:`save_feature_grid` (never unpickles)."""
    path = Path(path)
    if not path.is_file():
        raise SceneError("no feature grid here; fuse features first", path)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = array_json(z["meta"])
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
