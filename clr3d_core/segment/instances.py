"""GET_INSTANCE: object instances from labelled voxels, by the paper's DBSCAN or the default.

Both methods work per concept label on the nodes with that label (and density above
``cfg.density_threshold`` when a density is given), on lattice indices of
:class:`~clr3d_core.segment.structures.VoxelLabels`.

* ``dbscan`` — the paper's method (:mod:`.dbscan`): each DBSCAN cluster is one instance; only
  DBSCAN's own noise (isolated nodes) is dropped.
* ``default`` — fragments are the connected components of the concept's nodes where nodes up to
  ``cfg.link_gap`` empty voxels apart are linked (a thin surface voxelised at a slant, or a lamp's
  pole a voxel thin, breaks into pieces under DBSCAN's face connectivity). Then, with footprints
  measured by :func:`~clr3d_core.segment.prior.footprint_area` and long sides by
  :func:`~clr3d_core.segment.prior.footprint_extent`, and "fits one instance" meaning a footprint
  at most ``cfg.split_margin`` times the category's largest usual single footprint and a long
  side at most ``cfg.extent_margin`` times the longest usual one (when the prior knows it; the
  parts of a split are judged by area alone):

  1. **Size-prior split.** DBSCAN merges instances that touch (chairs pushed together, pillows
     side by side on a bed). A cluster of footprint ``A`` that does not fit one instance (by
     area, or by its long side: two pillows end to end fill about one large pillow's area) is
     split by k-means on its xy positions (objects that touch stand side by side, not on top
     of each other: a cup on a table is another label) into ``k = max(2, round(A / median))``
     parts (:func:`split_count`), at most ``cfg.max_split``. For small categories (median
     footprint under ``cfg.small_cells`` lattice cells: books, cups, pictures) a footprint is
     mostly its one-cell boundary ring and fused labels widen it further, so the areas of touching
     instances do not add up: such a cluster is split into the fewest parts ``k >= 2`` that each
     fit one instance (``round(A / median)`` when none does). Categories without a prior are
     never split.
  2. **Partial fragments merge.** Fused labels leave one object in pieces: a table top and its
     pedestal, a chair cut by a strip of unseen voxels. A fragment whose footprint is below
     ``cfg.part_fraction`` times the category's median single footprint joins the nearest
     fragment or split part of its label within ``cfg.merge_gap`` metres (nearest nodes) when
     the two together still fit one instance; smallest fragments first, until nothing changes.
     Whole instances (a book on each shelf) never merge, however close.
  3. **Noise rule.** Then a fragment is dropped when it has fewer than ``cfg.min_voxels`` nodes, or
     when its footprint is below ``cfg.noise_area_fraction`` times the category's smallest usual
     single-instance footprint (:meth:`~clr3d_core.segment.prior.SizePrior.small`) and below
     ``cfg.keep_area`` (0.1 m²: a larger cluster is a large object seen only in part — a rug
     half hidden under a table — not noise).
"""

from __future__ import annotations

import logging

import numpy as np

from ..jobs import CancelToken, check
from .config import SegmentConfig
from .dbscan import dbscan_clusters
from .prior import SizePrior, cells_extent, footprint_cells
from .structures import Instance, VoxelLabels

log = logging.getLogger(__name__)


def _kmeans_xy(xy: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """(n,) part index 0..k-1 of points xy (n, 2) by k-means (several starts)."""
    from sklearn.cluster import KMeans

    return KMeans(n_clusters=k, n_init=4, random_state=seed).fit_predict(xy).astype(np.int64)


def fits_one(area: float, extent: float | None, label: str, prior: SizePrior,
             cfg: SegmentConfig) -> bool:
    """Whether a cluster of footprint ``area`` (m²) and long side ``extent`` (m, None: not
    measured) fits one instance of ``label`` (see the module docstring)."""
    if not prior.knows(label):
        return True
    if area > cfg.split_margin * max(prior.largest[label], prior.median[label]):
        return False
    longest = prior.longest.get(label)
    return extent is None or longest is None or extent <= cfg.extent_margin * longest


def split_count(area: float, label: str, prior: SizePrior, cfg: SegmentConfig,
                extent: float | None = None) -> int:
    """How many instances a cluster of footprint ``area`` (m²) and long side ``extent`` (m)
    holds by area alone: 0 = noise, 1 = fits one instance, else ``max(2, round(area /
    median))`` capped at ``cfg.max_split`` (see the module docstring)."""
    if not prior.knows(label):
        return 1
    if area < min(cfg.noise_area_fraction * prior.small(label), cfg.keep_area):
        return 0
    if fits_one(area, extent, label, prior, cfg):
        return 1
    return int(min(cfg.max_split, max(2, round(area / prior.median[label]))))


def linked_clusters(ijk: np.ndarray, gap: int) -> np.ndarray:
    """(n,) int64 component id per node of ``ijk`` (n, 3) int64 voxel indices, linking nodes
    across gaps of empty voxels: every node is dilated by ``(gap + 1) / 2`` voxels, so for an
    odd ``gap`` nodes up to ``gap + 1`` empty voxels apart (chessboard distance ``gap + 2``)
    touch; ``gap = 0`` is 26-connectivity."""
    from scipy import ndimage

    if len(ijk) == 0:
        return np.zeros(0, np.int64)
    r = (gap + 1) // 2
    lo = ijk.min(0) - r
    grid = np.zeros(tuple(ijk.max(0) - lo + r + 1), bool)
    idx = tuple((ijk - lo).T)
    grid[idx] = True
    if gap % 2 == 1:  # odd gaps: dilate by half the gap around every node, then 26-connect
        grid = ndimage.binary_dilation(grid, np.ones((3, 3, 3), bool), iterations=r)
    elif gap > 0:
        raise ValueError("link_gap must be 0 or odd")
    comp, _ = ndimage.label(grid, np.ones((3, 3, 3), bool))
    _, ids = np.unique(comp[idx], return_inverse=True)
    return ids.astype(np.int64)


def _concept_nodes(voxels: VoxelLabels, label: int, cfg: SegmentConfig) -> np.ndarray:
    keep = voxels.labels == label
    if voxels.density is not None:
        keep &= np.asarray(voxels.density) > cfg.density_threshold
    return np.flatnonzero(keep)


def segment_instances(voxels: VoxelLabels, cfg: SegmentConfig | None = None,
                      prior: SizePrior | None = None, labels: tuple[str, ...] | None = None,
                      cancel: CancelToken | None = None) -> tuple[list[Instance], int]:
    """Instances of every object label (``labels``, default all but ``cfg.skip_labels``).

    Returns (instances with ids 0..n-1 and ``room = -1``, number of clusters dropped as noise).
    """
    cfg = SegmentConfig() if cfg is None else cfg
    prior = SizePrior.typical() if prior is None else prior
    names = labels if labels is not None else tuple(
        n for n in voxels.label_names if n not in cfg.skip_labels)
    ijk = voxels.ijk()
    instances: list[Instance] = []
    dropped = 0
    for name in names:
        check(cancel)
        li = voxels.label_index(name)
        if li < 0:
            continue
        nodes = _concept_nodes(voxels, li, cfg)
        if cfg.method == "dbscan":
            cluster = dbscan_clusters(ijk[nodes], cfg.dbscan_eps, cfg.dbscan_min_samples)
            groups = [[nodes[cluster == c]] for c in range(int(cluster.max(initial=-1)) + 1)]
        else:
            cluster = linked_clusters(ijk[nodes], cfg.link_gap)
            frags = [nodes[cluster == c] for c in np.unique(cluster)]
            pieces = [p for members in frags for p in split_fragment(voxels, members, name,
                                                                     prior, cfg)]
            pieces = merge_fragments(voxels, pieces, name, prior, cfg)
            kept = [p for p in pieces if not is_noise(voxels, p, name, prior, cfg)]
            dropped += len(pieces) - len(kept)
            groups = [kept]
        for parts in groups:
            for part in parts:
                pts = voxels.points[part]
                instances.append(Instance(len(instances), name, np.sort(part),
                                          tuple(float(v) for v in pts.min(0)),
                                          tuple(float(v) for v in pts.max(0))))
    log.info("%s: %d instances (%d clusters dropped)", cfg.method, len(instances), dropped)
    return instances, dropped


class _Fragment:
    """One fragment of a concept's nodes with its box (world, m) and footprint measures."""

    def __init__(self, voxels: VoxelLabels, nodes: np.ndarray) -> None:
        self.nodes = nodes
        pts = voxels.points[nodes]
        self.lo, self.hi = pts.min(0), pts.max(0)
        self.area, self.extent = _measure(voxels, nodes)


def merge_fragments(voxels: VoxelLabels, frags: list[np.ndarray], name: str, prior: SizePrior,
                    cfg: SegmentConfig) -> list[np.ndarray]:
    """Rule 2 of the default method (module docstring): a partial fragment of label ``name``
    joins the nearest fragment within ``cfg.merge_gap`` with which it still fits one instance.

    frags : node index arrays into ``voxels``, one per fragment. Returns the merged list.
    """
    if len(frags) < 2 or not prior.knows(name) or cfg.merge_gap <= 0:
        return frags
    from scipy.spatial import cKDTree

    part_area = cfg.part_fraction * prior.median[name]
    gap = cfg.merge_gap
    items = [_Fragment(voxels, f) for f in frags]
    tried: set[tuple[int, int]] = set()
    changed = True
    while changed:
        changed = False
        for f in sorted(items, key=lambda x: x.area):
            if f.area >= part_area:
                break
            near = [g for g in items if g is not f and (id(f), id(g)) not in tried
                    and np.all(g.lo - gap <= f.hi) and np.all(f.lo <= g.hi + gap)]
            if not near:
                continue
            tree = cKDTree(voxels.points[f.nodes])
            dist = [float(tree.query(voxels.points[g.nodes], distance_upper_bound=gap + 1e-9)[0]
                          .min()) for g in near]
            for d, g in sorted(zip(dist, near), key=lambda t: t[0]):
                if not np.isfinite(d):
                    break
                tried.add((id(f), id(g)))
                union = _Fragment(voxels, np.r_[g.nodes, f.nodes])
                if fits_one(union.area, union.extent, name, prior, cfg):
                    items = [x for x in items if x is not f and x is not g] + [union]
                    changed = True
                    break
            if changed:
                break
    return [x.nodes for x in items]


def is_noise(voxels: VoxelLabels, nodes: np.ndarray, name: str, prior: SizePrior,
             cfg: SegmentConfig) -> bool:
    """Rule 3 of the default method (module docstring): whether a fragment is noise."""
    if len(nodes) < cfg.min_voxels:
        return True
    return split_count(_measure(voxels, nodes)[0], name, prior, cfg) == 0


def split_fragment(voxels: VoxelLabels, members: np.ndarray, name: str, prior: SizePrior,
                   cfg: SegmentConfig) -> list[np.ndarray]:
    """Rule 1 of the default method (module docstring) on one fragment: its instances' nodes."""
    pts = voxels.points[members]
    cell = voxels.voxel_size
    area, extent = _measure(voxels, members)
    kmax = min(cfg.max_split, len(members) // cfg.min_voxels)
    k = split_count(area, name, prior, cfg, extent)
    if k <= 1 or kmax < 2:
        return [members]
    big = cfg.split_margin * max(prior.largest[name], prior.median[name])
    small = prior.median[name] < cfg.small_cells * cell * cell
    for kk in range(max(2, int(np.ceil(area / big))), kmax + 1 if small else 0):
        part = _kmeans_xy(pts[:, :2], kk)
        groups = [members[part == p] for p in range(kk) if (part == p).any()]
        if all(fits_one(_measure(voxels, g)[0], None, name, prior, cfg) for g in groups):
            return groups
    k = min(k, kmax)
    part = _kmeans_xy(pts[:, :2], k)
    return [members[part == p] for p in range(k) if (part == p).any()]


def _measure(voxels: VoxelLabels, nodes: np.ndarray) -> tuple[float, float]:
    """(footprint area m², long side m) of ``nodes``."""
    cells = footprint_cells(voxels.points[nodes], voxels.voxel_size)
    return float(len(cells)) * voxels.voxel_size ** 2, cells_extent(cells, voxels.voxel_size)
