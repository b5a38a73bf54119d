"""GET_INSTANCE: object instances from labelled voxels, by the paper's DBSCAN or the default.

Both methods work per concept label on the nodes with that label (and density above
``cfg.density_threshold`` when a density is given), on lattice indices of
:class:`~clr3d_core.segment.structures.VoxelLabels`.

* ``dbscan`` — the paper's method (:mod:`.dbscan`): each DBSCAN cluster is one instance; only
  DBSCAN's own noise (isolated nodes) is dropped.
* ``default`` — clusters are the connected components of the concept's nodes where nodes up to
  ``cfg.link_gap`` empty voxels apart are linked (a thin surface voxelised at a slant, or a lamp's
  pole a voxel thin, breaks into pieces under DBSCAN's face connectivity), then:

  1. **Noise rule.** A cluster is dropped when it has fewer than ``cfg.min_voxels`` nodes, or
     when its footprint (:func:`~clr3d_core.segment.prior.footprint_area`) is below
     ``cfg.noise_area_fraction`` times the category's smallest usual single-instance footprint
     (:meth:`~clr3d_core.segment.prior.SizePrior.small`) and below ``cfg.keep_area`` (0.1 m²:
     a larger cluster is a large object seen only in part — a rug half hidden under a table —
     not noise).
  2. **Size-prior split.** DBSCAN merges instances that touch (chairs pushed together, pillows
     side by side on a bed). A cluster whose footprint ``A`` exceeds ``cfg.split_margin`` times
     the category's largest usual single footprint holds ``k = max(2, round(A / median))``
     instances (at most ``cfg.max_split``); its nodes are split into ``k`` parts by k-means on
     their xy positions (objects that touch stand side by side, not on top of each other: a
     cup on a table is another label). Categories without a prior are never split.
"""

from __future__ import annotations

import logging

import numpy as np

from ..jobs import CancelToken, check
from .config import SegmentConfig
from .dbscan import dbscan_clusters
from .prior import SizePrior, footprint_area
from .structures import Instance, VoxelLabels

log = logging.getLogger(__name__)


def _kmeans_xy(xy: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """(n,) part index 0..k-1 of points xy (n, 2) by k-means (several starts)."""
    from sklearn.cluster import KMeans

    return KMeans(n_clusters=k, n_init=4, random_state=seed).fit_predict(xy).astype(np.int64)


def split_count(area: float, label: str, prior: SizePrior, cfg: SegmentConfig) -> int:
    """How many instances a cluster of footprint ``area`` (m²) holds: 0 = noise (see the module
    docstring for the rule)."""
    if not prior.knows(label):
        return 1
    median, largest = prior.median[label], prior.largest[label]
    if area < min(cfg.noise_area_fraction * prior.small(label), cfg.keep_area):
        return 0
    if area <= cfg.split_margin * max(largest, median):
        return 1
    return int(min(cfg.max_split, max(2, round(area / median))))


def linked_clusters(ijk: np.ndarray, gap: int) -> np.ndarray:
    """(n,) int64 component id per node of ``ijk`` (n, 3) int64 voxel indices, linking nodes
    up to ``gap`` empty voxels apart (chessboard distance ``gap + 1``); ``gap = 0`` is
    26-connectivity."""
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
        else:
            cluster = linked_clusters(ijk[nodes], cfg.link_gap)
        for c in range(int(cluster.max(initial=-1)) + 1):
            members = nodes[cluster == c]
            if cfg.method == "dbscan":
                parts = [members]
            else:
                parts, noise = _default_parts(voxels, members, name, prior, cfg)
                dropped += noise
            for part in parts:
                pts = voxels.points[part]
                instances.append(Instance(len(instances), name, np.sort(part),
                                          tuple(float(v) for v in pts.min(0)),
                                          tuple(float(v) for v in pts.max(0))))
    log.info("%s: %d instances (%d clusters dropped)", cfg.method, len(instances), dropped)
    return instances, dropped


def _default_parts(voxels: VoxelLabels, members: np.ndarray, name: str, prior: SizePrior,
                   cfg: SegmentConfig) -> tuple[list[np.ndarray], int]:
    """The default method on one DBSCAN cluster: ([node arrays], clusters dropped)."""
    if len(members) < cfg.min_voxels:
        return [], 1
    pts = voxels.points[members]
    k = split_count(footprint_area(pts, voxels.voxel_size), name, prior, cfg)
    if k == 0:
        return [], 1
    k = min(k, len(members) // cfg.min_voxels) or 1
    if k == 1:
        return [members], 0
    part = _kmeans_xy(pts[:, :2], k)
    return [members[part == p] for p in range(k) if (part == p).any()], 0
