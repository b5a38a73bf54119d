"""Superpoints: an over-segmentation of a field's occupied voxels into geometrically and
colour-homogeneous pieces, over which per-voxel features or label votes are pooled.

A per-voxel label (the argmax of a voxel's fused feature) is noisy where the pixel features are;
the voxels of one surface patch of one object, however, share a label. Open-vocabulary 3D methods
therefore pool over superpoints. Here:

* **Graph**: nodes are the voxels that hold a fused feature (rows of a
  :class:`~clr3d_core.features.fusion.FeatureGrid`); edges join 26-neighbours on the field's
  lattice (node ``(ix, iy, iz)`` and the 26 nodes that differ by at most one in every index; the
  grid conventions are those of :mod:`clr3d_core.field.grid`).
* **Edge weight** ``w = colour_weight * |rgb_a - rgb_b| + normal_weight * (1 - |n_a . n_b|)
  + feature_weight * |p_a - p_b|_1 / 2``: ``rgb`` the field's colour at the node in [0, 1]
  (view direction zero), ``n`` the unit gradient of ``log(1 + sigma)`` of the density grid
  (a surface normal up to sign, hence ``|.|``; 0 where the density is flat), ``p`` the voxel's
  label distribution (fused one-hot label votes, or the grounding classifier's softmax over the
  default vocabulary), whose total-variation distance is 0 for equal and 1 for disjoint labels.
* **Merging** (Felzenszwalb & Huttenlocher 2004, "Efficient graph-based image segmentation"):
  edges in increasing weight; two segments merge when the edge's weight is at most both
  segments' internal difference (largest weight of their spanning tree so far) plus
  ``scale / size``. Segments smaller than ``min_size`` are then merged into the neighbour across
  their cheapest edge.
* **Pooling** (:func:`pool_rows`): the weighted mean of per-voxel rows (features, or label-score
  vectors) over each segment, the weight being the total rendering weight that reached the voxel
  (a voxel many rays saw counts more than one seen at a grazing angle); every voxel of the
  segment then takes the pooled row.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import InputError

log = logging.getLogger(__name__)

# The 13 lattice offsets with a positive first non-zero index: with their negatives, the 26
# neighbours; each undirected edge is listed once.
_OFFSETS = np.array([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
                     if (a, b, c) > (0, 0, 0)], np.int64)


@dataclass(frozen=True)
class SuperpointConfig:
    """How voxels are over-segmented into superpoints and pooled."""

    enabled: bool = field(default=True, metadata={
        "help": "pool per-voxel features / label votes over superpoints (False: per-voxel)"})
    colour_weight: float = field(default=1.0, metadata={
        "help": "edge weight per unit of RGB distance (colours in [0, 1]) between neighbours"})
    normal_weight: float = field(default=1.0, metadata={
        "help": "edge weight of 1 - |cos| between the neighbours' density-gradient normals"})
    feature_weight: float = field(default=0.0, metadata={
        "help": "edge weight of the total-variation distance between the neighbours' label "
                "distributions (0: geometry and colour alone)"})
    scale: float = field(default=3.0, metadata={
        "help": "Felzenszwalb's k: larger merges more (segments of n voxels accept edges up "
                "to their internal difference + scale / n)"})
    min_size: int = field(default=1, metadata={
        "help": "segments with fewer voxels are merged into their cheapest neighbour "
                "(1: keep every segment)"})

    def __post_init__(self) -> None:
        for name in ("colour_weight", "normal_weight", "feature_weight", "scale"):
            if not getattr(self, name) >= 0:
                raise InputError(f"superpoint {name} must be non-negative, got "
                                 f"{getattr(self, name)}")
        if self.min_size < 1:
            raise InputError(f"superpoint min_size must be at least 1, got {self.min_size}")

    def key(self) -> dict:
        """JSON-serialisable identity, for cache keys."""
        return asdict(self)


@dataclass(frozen=True)
class Superpoints:
    """An over-segmentation of M voxels.

    segment : (M,) int64 segment index of each voxel, in ``0 .. count - 1``.
    """

    segment: np.ndarray
    count: int

    @property
    def sizes(self) -> np.ndarray:
        """(count,) int64 voxels per segment."""
        return np.bincount(self.segment, minlength=self.count)


# Named presets per pixel-feature extractor, measured with ``clr3d bench ground
# /tmp/lseg_data/single --features NAME --max-scenes 3 --iterations 100`` (3D mIoU; per voxel
# lseg 0.413, semantic 0.879). Noisy ``lseg`` features gain from large segments of one colour
# and surface: 0.469 at scale 0.5, 0.503 at scale 2, 0.507 at scale 3 (a label-distribution term
# fragments segments along the noise and costs 0.03). ``semantic`` features (ground-truth masks)
# are exact inside objects and wrong only on their boundaries, so segments must also follow the
# labels: 0.880 with feature term 1 at scale 2, 0.819 with it at scale 2 as 1 - cos of the
# 384-d features, 0.859 without it at scale 0.5.
SUPERPOINT_PRESETS = {
    "lseg": SuperpointConfig(),
    "semantic": SuperpointConfig(feature_weight=1.0, scale=2.0),
}


def superpoint_preset(features: str) -> SuperpointConfig:
    """The :data:`SUPERPOINT_PRESETS` entry of pixel features ``features`` (the defaults for
    others)."""
    return SUPERPOINT_PRESETS.get(features, SuperpointConfig())


def lattice_edges(ijk: np.ndarray) -> np.ndarray:
    """26-neighbour edges between lattice nodes.

    ijk : (M, 3) int64 distinct node indices.
    Returns (E, 2) int64 pairs of rows of ``ijk``; each undirected edge appears once.
    """
    ijk = np.asarray(ijk, np.int64)
    if ijk.ndim != 2 or ijk.shape[1] != 3:
        raise InputError(f"lattice nodes must be (M, 3) integers, got shape {ijk.shape}")
    if len(ijk) == 0:
        return np.zeros((0, 2), np.int64)
    lo = ijk.min(0) - 1
    span = ijk.max(0) - lo + 2
    key = np.ravel_multi_index((ijk - lo).T, tuple(span))
    order = np.argsort(key)
    skey = key[order]
    out = []
    for off in _OFFSETS:
        nkey = np.ravel_multi_index((ijk + off - lo).T, tuple(span))
        pos = np.searchsorted(skey, nkey).clip(0, len(skey) - 1)
        hit = skey[pos] == nkey
        out.append(np.stack([np.flatnonzero(hit), order[pos[hit]]], 1))
    return np.concatenate(out)


def felzenszwalb(n: int, edges: np.ndarray, weights: np.ndarray, scale: float,
                 min_size: int = 1) -> Superpoints:
    """Felzenszwalb-Huttenlocher graph segmentation (see the module docstring).

    n : number of nodes; edges : (E, 2) int64 node pairs; weights : (E,) non-negative.
    Returns the :class:`Superpoints` (segments numbered by their first node).
    """
    edges = np.asarray(edges, np.int64).reshape(-1, 2)
    weights = np.asarray(weights, np.float64).reshape(-1)
    if len(edges) != len(weights):
        raise InputError(f"{len(edges)} edges but {len(weights)} weights")
    if len(edges) and (edges.min() < 0 or edges.max() >= n):
        raise InputError(f"edge endpoints must lie in 0..{n - 1}")
    parent = list(range(n))
    size = [1] * n
    internal = [0.0] * n

    def find(x: int) -> int:
        root = x
        while parent[root] != root:
            root = parent[root]
        while parent[x] != root:
            parent[x], x = root, parent[x]
        return root

    order = np.argsort(weights, kind="stable")
    a_list, b_list = edges[order, 0].tolist(), edges[order, 1].tolist()
    w_list = weights[order].tolist()
    for a, b, w in zip(a_list, b_list, w_list):
        ra, rb = find(a), find(b)
        if ra == rb:
            continue
        if w <= internal[ra] + scale / size[ra] and w <= internal[rb] + scale / size[rb]:
            if size[ra] < size[rb]:
                ra, rb = rb, ra
            parent[rb] = ra
            size[ra] += size[rb]
            internal[ra] = w
    if min_size > 1:
        for a, b in zip(a_list, b_list):
            ra, rb = find(a), find(b)
            if ra != rb and (size[ra] < min_size or size[rb] < min_size):
                if size[ra] < size[rb]:
                    ra, rb = rb, ra
                parent[rb] = ra
                size[ra] += size[rb]
    roots = np.fromiter((find(i) for i in range(n)), np.int64, n)
    _, seg = np.unique(roots, return_inverse=True)
    return Superpoints(seg.astype(np.int64), int(seg.max()) + 1 if n else 0)


def edge_weights(edges: np.ndarray, colours: np.ndarray | None, normals: np.ndarray | None,
                 features: np.ndarray | None, cfg: SuperpointConfig,
                 chunk: int = 65536) -> np.ndarray:
    """(E,) float64 edge weights of the module docstring; a term whose input is None (or whose
    weight is 0) is left out.

    colours : (M, 3) in [0, 1]; normals : (M, 3) unit, or zero where unknown (a flat density:
    the normal term of an edge with such an end is 0); features : (M, C) non-negative label
    scores (each row is normalised to sum 1).
    """
    w = np.zeros(len(edges), np.float64)
    a, b = edges[:, 0], edges[:, 1]
    if colours is not None and cfg.colour_weight:
        c = np.asarray(colours, np.float64)
        w += cfg.colour_weight * np.linalg.norm(c[a] - c[b], axis=1)
    if normals is not None and cfg.normal_weight:
        nv = np.asarray(normals, np.float64)
        known = (np.abs(nv[a]).sum(1) > 0) & (np.abs(nv[b]).sum(1) > 0)
        w += cfg.normal_weight * np.where(known, 1.0 - np.abs((nv[a] * nv[b]).sum(1)), 0.0)
    if features is not None and cfg.feature_weight:
        p = np.clip(np.asarray(features, np.float32), 0.0, None)
        p = p / np.maximum(p.sum(1, keepdims=True), 1e-12)
        for s in range(0, len(edges), chunk):
            tv = 0.5 * np.abs(p[a[s:s + chunk]] - p[b[s:s + chunk]]).sum(1)
            w[s:s + chunk] += cfg.feature_weight * tv
    return w


def density_normals(sigma: np.ndarray, ijk: np.ndarray) -> np.ndarray:
    """(M, 3) unit normals (up to sign) at lattice nodes ``ijk`` (M, 3): the central-difference
    gradient of ``log(1 + sigma)`` of the density grid ``sigma`` (nx, ny, nz) (one-sided at the
    grid's faces); zero rows where the gradient vanishes."""
    s = np.log1p(np.asarray(sigma, np.float64))
    shape = np.array(s.shape)
    ijk = np.asarray(ijk, np.int64)
    grad = np.zeros((len(ijk), 3))
    for axis in range(3):
        step = np.zeros(3, np.int64)
        step[axis] = 1
        hi = np.minimum(ijk + step, shape - 1)
        lo = np.maximum(ijk - step, 0)
        span = (hi[:, axis] - lo[:, axis]).clip(min=1)
        grad[:, axis] = (s[tuple(hi.T)] - s[tuple(lo.T)]) / span
    norm = np.linalg.norm(grad, axis=1, keepdims=True)
    return np.where(norm > 0, grad / np.maximum(norm, 1e-12), 0.0)


def node_colours(field, rows: np.ndarray) -> np.ndarray:
    """(M, 3) float64 RGB in [0, 1] of the field at its nodes ``rows`` (flat-table rows),
    looked up with a zero view direction."""
    import torch

    from ..field.grid import corners

    g = field.geometry
    pts = np.asarray(g.origin) + g.unflat_index(np.asarray(rows, np.int64)) * g.voxel_size
    out = np.zeros((len(pts), 3))
    with torch.no_grad():
        for s in range(0, len(pts), 65536):
            c = corners(g, torch.from_numpy(pts[s:s + 65536]).float())
            out[s:s + 65536] = field.rgb(c).cpu().numpy()
    return out


def field_superpoints(field, rows: np.ndarray, features: np.ndarray | None,
                      cfg: SuperpointConfig) -> Superpoints:
    """Superpoints of the field's nodes ``rows`` (M,) (flat-table rows, e.g. a
    :class:`~clr3d_core.features.fusion.FeatureGrid`'s), with ``features`` (M, C) their
    non-negative label scores for the feature term (None: no feature term). See the module
    docstring."""
    rows = np.asarray(rows, np.int64)
    if features is not None and len(features) != len(rows):
        raise InputError(f"{len(features)} feature rows for {len(rows)} voxels")
    ijk = field.geometry.unflat_index(rows).astype(np.int64)
    edges = lattice_edges(ijk)
    colours = node_colours(field, rows) if cfg.colour_weight else None
    normals = None
    if cfg.normal_weight:
        normals = density_normals(field.node_sigma().cpu().numpy(), ijk)
    w = edge_weights(edges, colours, normals, features, cfg)
    sp = felzenszwalb(len(rows), edges, w, cfg.scale, cfg.min_size)
    log.info("superpoints: %d voxels, %d edges -> %d segments (largest %d)", len(rows),
             len(edges), sp.count, int(sp.sizes.max(initial=0)))
    return sp


def pool_rows(values: np.ndarray, segment: np.ndarray, weight: np.ndarray | None = None,
              count: int | None = None) -> np.ndarray:
    """(S, C) float32 weighted mean of the rows of ``values`` (M, C) over each segment.

    segment : (M,) int64 in ``0 .. S - 1``; weight : (M,) non-negative (None: equal); a segment
    whose weights sum to zero takes the unweighted mean.
    """
    from scipy.sparse import csr_matrix

    values = np.asarray(values, np.float32)
    segment = np.asarray(segment, np.int64)
    if len(values) != len(segment):
        raise InputError(f"{len(values)} rows but {len(segment)} segment indices")
    s = int(count if count is not None else (segment.max() + 1 if len(segment) else 0))
    w = np.ones(len(segment)) if weight is None else np.asarray(weight, np.float64)
    total = np.bincount(segment, weights=w, minlength=s)
    empty = total[segment] <= 0
    if empty.any():
        w = np.where(empty, 1.0, w)
        total = np.bincount(segment, weights=w, minlength=s)
    a = csr_matrix((w / total[segment], (segment, np.arange(len(segment)))),
                   shape=(s, len(segment)))
    return np.asarray(a @ values, np.float32)


def pooled_per_voxel(values: np.ndarray, sp: Superpoints,
                     weight: np.ndarray | None = None) -> np.ndarray:
    """(M, C) float32: every voxel's row replaced by its segment's pooled row
    (:func:`pool_rows`)."""
    return pool_rows(values, sp.segment, weight, sp.count)[sp.segment]


def pool_features(features: np.ndarray, sp: Superpoints,
                  weight: np.ndarray | None = None) -> np.ndarray:
    """(M, D) float32 per-voxel features pooled over superpoints, for grounding.

    Each segment's feature points along the weighted mean of its voxels' features
    (:func:`pool_rows`) and keeps their weighted mean length: averaging features that disagree
    shortens the mean, which would flatten the classifier's softmax (and so FILTER's
    probabilities) without any voxel being less certain than before. Zero means stay zero.
    """
    feats = np.asarray(features, np.float32)
    mean = pool_rows(feats, sp.segment, weight, sp.count)
    length = pool_rows(np.linalg.norm(feats, axis=1, keepdims=True), sp.segment, weight,
                       sp.count)[:, 0]
    norm = np.linalg.norm(mean, axis=1)
    scale = np.where(norm > 0, length / np.maximum(norm, 1e-12), 0.0).astype(np.float32)
    return (mean * scale[:, None])[sp.segment]
