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
  parts of a split are judged by area alone). Three things keep one object from counting as
  several:

  * fused labels spread beyond an object's surface (a field's surfaces are a few voxels thick
    and the label votes at an object's outline blur), so the prior's areas, learnt from exact
    mesh voxels, are compared after growing them by ``cfg.label_spread`` voxels on every side
    (:func:`~clr3d_core.segment.prior.grown_area`); the ``mesh`` source uses 0;
  * a footprint fills only holes up to one median instance's footprint: a larger hole is
    floor enclosed by several objects (chairs all round a table), not the inside of one;
  * the largest usual size of a category measured fewer than
    :data:`~clr3d_core.segment.prior.FEW` times is at least the pooled spread of the others
    times its median (:meth:`~clr3d_core.segment.prior.SizePrior.big`).

  Before the fragments are formed, **floor under the label is cut off**
  (:func:`floor_columns`): the nodes of a label's xy columns that hold only floor-level nodes
  of it — at most two lattice levels, the highest at most ``cfg.floor_sheet_height`` above the
  floor (:func:`~.rooms.floor_level`) — are floor read under that label, unless raised columns
  of the label enclose them (the floor inside a bin). A whole patch of them is the shadow
  under a table or a bed read as "table" or "chair"; a strip along an object links floor to
  it (a row of floor voxels along a dresser, read as "dresser", made it 2.9 m long and two
  dressers). Only for categories at least ``1 / cfg.sheet_share`` times taller than two levels
  (:meth:`~clr3d_core.segment.prior.SizePrior.tall`): a rug is as flat as its category, and a
  cup on a low shelf is half a tall cup. On the lseg labels of 28 generated training and
  validation scenes, 29 whole fragments were such patches and none overlapped an object of its
  label.

  0. **Stacked layers split.** A fragment taller than one instance of its category
     (:func:`fits_tall`, needs the prior's height) whose nodes leave empty z layers — levels
     that ``cfg.link_gap`` bridged, a shelf board between two books — is cut at those layers
     (:func:`split_layers`); a vase or a lamp is a column without such a layer and stays whole.
     Each layer then goes through rule 1.
  1. **Size-prior split.** DBSCAN merges instances that touch (chairs pushed together, pillows
     side by side on a bed). A cluster of footprint ``A`` that does not fit one instance (by
     area, or by its long side: two pillows end to end fill about one large pillow's area) is
     first cut along its empty gaps when ``cfg.gap_split`` (:func:`gap_pieces`): when its
     nodes fall apart into several 26-connected pieces without ``cfg.link_gap``'s bridging,
     each at least the category's smallest usual footprint, those pieces are the instances
     (bowls packed a voxel apart on a table, whose joint footprint reads two bowls), each
     split further by what follows only if it alone does not fit one, and none of them is a
     partial fragment for rule 2. Otherwise it is split by k-means on its xy positions
     (objects that touch stand side by side, not on top of each other: a cup on a table is
     another label) into ``k = max(2, round(A / median))`` parts
     (:func:`split_count`), at most ``cfg.max_split`` — or, when the prior knows the category's
     median long side, into as many as the cluster's long side holds median sides if that is
     more (three pillows in a row read as two and a half by area). For small categories (median
     footprint under ``cfg.small_cells`` lattice cells: books, cups, pictures) a footprint is
     mostly its one-cell boundary ring and fused labels widen it further, so the areas of
     touching instances do not add up: such a cluster is split into the fewest parts ``k >= 2``
     that each fit one instance (``round(A / median)`` when none does). Categories without a
     prior are never split. For the other categories ``round(A / median)`` overcounts when fused
     labels fill the gaps between the objects (a ring of six chairs round a table reads seven):
     when a part comes out below ``cfg.part_floor`` times the category's smallest usual single
     footprint (:meth:`~clr3d_core.segment.prior.SizePrior.least`, grown like the others) the
     cut went through an object, and the cluster is split
     into one part fewer while those parts all still fit one instance. Then the parts of a split
     join again when they share too much of the cut (:func:`rejoin_cut`): touching instances
     meet along a small contact (a seat edge, the seam of two pillows), while the halves of one
     object larger than the prior expects share its whole cross-section — nodes touching the
     other part (26-neighbours, both sides counted) above ``cfg.cut_fraction`` of the smaller
     part, judged only for parts of at least ``cfg.cut_min_nodes`` nodes (a smaller part is
     mostly boundary).
  2. **Partial fragments merge.** Fused labels leave one object in pieces: a table top and its
     pedestal, a chair cut by a strip of unseen voxels. A fragment whose footprint is below
     ``cfg.part_fraction`` times the category's median single footprint joins the nearest
     fragment or split part of its label within ``cfg.merge_gap`` metres (nearest nodes) when
     the two together still fit one instance; smallest fragments first, until nothing changes.
     Up to ``cfg.hidden_gap`` metres when the gap is hidden: at least ``cfg.hidden_share`` of
     the segment between the nearest nodes lies under a node of another label (a rug under a
     table, chair pieces under a table top) — the cameras never saw that gap empty, while a gap
     seen as free floor separates two objects. Whole instances (a book on each shelf) never
     merge, however close. Before that, **stacked fragments merge** (:func:`merge_stacked`): a
     floor lamp's shade over its base, a plant's leaves over its pot, the pole or stem between
     them too thin for the field — two whole footprints one above the other, so rule 2's
     partial-fragment test does not apply. Two fragments whose footprints overlap
     (``cfg.stack_overlap`` of the smaller one's cells inside the other's), with an empty layer
     between them, merge when their union fits one instance by footprint, long side and
     *height*: at most ``cfg.height_margin`` times the category's tallest usual height
     (:meth:`~clr3d_core.segment.prior.SizePrior.tall`, grown by ``cfg.label_spread`` voxels at
     top and bottom; :func:`fits_tall`) — two books on two shelves are twice a book's height.
     Off for a category whose prior has no height (the typical prior).
  2b. **Rows cut at colour seams** (:mod:`.seams`): a fragment whose footprint is a long
     strip (``cfg.seam_run``), with node colours, is cut across where the colour steps from
     one object to the next (counters end to end in a kitchen run, which fit one long counter
     and share their whole cross-section), when the step scores at least ``cfg.seam_score``
     and both sides are whole objects of the row.
  3. **Noise rule.** Then a fragment is dropped when it has fewer than ``cfg.min_voxels`` nodes,
     or when its footprint is below ``cfg.noise_area_fraction`` times the category's smallest
     usual single-instance footprint (:meth:`~clr3d_core.segment.prior.SizePrior.small`) and
     below ``cfg.keep_area`` (0.1 m²: a larger cluster is a large object seen only in part — a
     rug half hidden under a table — not noise).
"""

from __future__ import annotations

import logging

import numpy as np

from ..jobs import CancelToken, check
from .config import SegmentConfig
from .dbscan import dbscan_clusters
from .prior import (SizePrior, cells_extent, column_heights, footprint_cells, grown_area,
                    vertical_extent)
from .rooms import floor_level
from .seams import split_seams
from .structures import Instance, VoxelLabels

log = logging.getLogger(__name__)


def _kmeans_xy(xy: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """(n,) part index 0..k-1 of points xy (n, 2) by k-means (several starts)."""
    from sklearn.cluster import KMeans

    return KMeans(n_clusters=k, n_init=4, random_state=seed).fit_predict(xy).astype(np.int64)


def fits_one(area: float, extent: float | None, label: str, prior: SizePrior,
             cfg: SegmentConfig, cell: float = 0.0) -> bool:
    """Whether a cluster of footprint ``area`` (m²) and long side ``extent`` (m, None: not
    measured) on a lattice of ``cell`` metres fits one instance of ``label`` (see the module
    docstring): the prior's areas are grown by ``cfg.label_spread`` voxels on every side, its
    long sides are used as learnt (``extent_margin`` already allows for more)."""
    if not prior.knows(label):
        return True
    ring = cfg.label_spread * cell
    longest = prior.longest.get(label)
    big = grown_area(prior.big(label), longest, ring)
    if area > cfg.split_margin * big:
        return False
    return extent is None or longest is None or extent <= cfg.extent_margin * longest


def split_count(area: float, label: str, prior: SizePrior, cfg: SegmentConfig,
                extent: float | None = None, cell: float = 0.0) -> int:
    """How many instances a cluster of footprint ``area`` (m²) and long side ``extent`` (m)
    holds: 0 = noise, 1 = fits one instance, else ``max(2, round(area / median), round(extent /
    median side))`` capped at ``cfg.max_split`` (see the module docstring; the side term only
    when the prior knows the category's median long side, both grown by ``cfg.label_spread``
    voxels on every side)."""
    if not prior.knows(label):
        return 1
    if area < min(cfg.noise_area_fraction * prior.small(label), cfg.keep_area):
        return 0
    if fits_one(area, extent, label, prior, cfg, cell):
        return 1
    ring = cfg.label_spread * cell
    one = grown_area(prior.median[label], prior.longest.get(label), ring)
    k = round(area / one)
    side = prior.side.get(label)
    if extent is not None and side is not None:  # a row of instances end to end
        k = max(k, round(extent / (side + 2.0 * ring)))
    return int(min(cfg.max_split, max(2, k)))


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

    ``prior`` (built-in typical sizes if None) is re-expressed for the voxels' cell first
    (:meth:`~clr3d_core.segment.prior.SizePrior.at_voxel`: a prior learnt at 4 cm judges a
    2.5 cm lattice with footprints, sides and heights 1.5 cm smaller).

    Returns (instances with ids 0..n-1 and ``room = -1``, number of clusters dropped as noise).
    """
    cfg = SegmentConfig() if cfg is None else cfg
    prior = (SizePrior.typical() if prior is None else prior).at_voxel(voxels.voxel_size)
    names = labels if labels is not None else tuple(
        n for n in voxels.label_names if n not in cfg.skip_labels)
    ijk = voxels.ijk()
    floor_z = floor_level(voxels, cfg) if cfg.method == "default" else None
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
            if floor_z is not None:
                nodes = nodes[~floor_columns(voxels, nodes, name, prior, cfg, floor_z)]
            cluster = linked_clusters(ijk[nodes], cfg.link_gap)
            frags = [nodes[cluster == c] for c in np.unique(cluster)]
            whole = np.zeros(voxels.n, bool)
            pieces = [p for members in frags for p in split_fragment(voxels, members, name,
                                                                     prior, cfg, whole)]
            pieces = merge_stacked(voxels, pieces, name, prior, cfg)
            pieces = merge_fragments(voxels, pieces, name, prior, cfg, whole)
            pieces = [p for piece in pieces for p in split_seams(voxels, piece, name, prior, cfg)]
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

    def __init__(self, voxels: VoxelLabels, nodes: np.ndarray, max_hole: float | None) -> None:
        self.nodes = nodes
        pts = voxels.points[nodes]
        self.lo, self.hi = pts.min(0), pts.max(0)
        self.area, self.extent = _measure(voxels, nodes, max_hole)


def merge_fragments(voxels: VoxelLabels, frags: list[np.ndarray], name: str, prior: SizePrior,
                    cfg: SegmentConfig, whole: np.ndarray | None = None) -> list[np.ndarray]:
    """Rule 2 of the default method (module docstring): a partial fragment of label ``name``
    joins the nearest fragment within ``cfg.merge_gap`` with which it still fits one instance.

    frags : node index arrays into ``voxels``, one per fragment. whole : (M,) bool over the
    nodes of ``voxels``, True on the nodes of pieces a gap split made (:func:`gap_pieces`): a
    fragment made of such nodes only is a whole instance, never partial. Returns the merged
    list.
    """
    if len(frags) < 2 or not prior.knows(name) or cfg.merge_gap <= 0:
        return frags
    from scipy.spatial import cKDTree

    part_area = cfg.part_fraction * prior.median[name]
    gap = max(cfg.merge_gap, cfg.hidden_gap)
    cover = _Cover(voxels, name, cfg)
    hole = _max_hole(name, prior)
    items = [_Fragment(voxels, f, hole) for f in frags]
    tried: set[tuple[int, int]] = set()
    changed = True
    while changed:
        changed = False
        for f in sorted(items, key=lambda x: x.area):
            if f.area >= part_area:
                break
            if whole is not None and whole[f.nodes].all():
                continue
            near = [g for g in items if g is not f and (id(f), id(g)) not in tried
                    and np.all(g.lo - gap <= f.hi) and np.all(f.lo <= g.hi + gap)]
            if not near:
                continue
            tree = cKDTree(voxels.points[f.nodes])
            pairs = []
            for g in near:
                d, i = tree.query(voxels.points[g.nodes], distance_upper_bound=gap + 1e-9)
                k = int(np.argmin(d))
                pairs.append((float(d[k]), g, f.nodes[min(int(i[k]), len(f.nodes) - 1)],
                              g.nodes[k]))
            for d, g, a, b in sorted(pairs, key=lambda t: t[0]):
                if not np.isfinite(d):
                    break
                tried.add((id(f), id(g)))
                if d > cfg.merge_gap + 1e-9 and not cover.hides(voxels.points[a],
                                                                voxels.points[b]):
                    continue
                union = _Fragment(voxels, np.r_[g.nodes, f.nodes], hole)
                if fits_one(union.area, union.extent, name, prior, cfg, voxels.voxel_size):
                    items = [x for x in items if x is not f and x is not g] + [union]
                    changed = True
                    break
            if changed:
                break
    return [x.nodes for x in items]


class _Cover:
    """What hides a gap between two fragments of one label: the highest node of any other
    object label (not the building's structure: a ceiling is over everything) over each xy
    cell, built on first use."""

    def __init__(self, voxels: VoxelLabels, name: str, cfg: SegmentConfig) -> None:
        self._voxels, self._name, self._cfg = voxels, name, cfg
        self._keys: np.ndarray | None = None
        self._top = np.zeros(0)

    def _cell_keys(self, xy: np.ndarray) -> np.ndarray:
        ij = np.floor(xy / self._voxels.voxel_size).astype(np.int64)
        return ij[:, 0] * 4_000_003 + ij[:, 1]

    def _build(self) -> None:
        v, cfg = self._voxels, self._cfg
        other = [i for i, n in enumerate(v.label_names)
                 if n != self._name and n not in cfg.skip_labels]
        keep = np.isin(v.labels, other)
        if v.density is not None:
            keep &= np.asarray(v.density) > cfg.density_threshold
        pts = v.points[keep]
        keys = self._cell_keys(pts[:, :2])
        order = np.lexsort((pts[:, 2], keys))
        keys, z = keys[order], pts[order, 2]
        last = np.r_[keys[1:] != keys[:-1], True] if len(keys) else np.zeros(0, bool)
        self._keys, self._top = keys[last], z[last]

    def hides(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the straight gap from point ``a`` to ``b`` (world, m) lies, for at least
        ``cfg.hidden_share`` of its length, under a node of another label (one voxel above it
        or higher)."""
        if self._keys is None:
            self._build()
        if len(self._keys) == 0:
            return False
        cell = self._voxels.voxel_size
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / (cell / 2))))
        t = (np.arange(n) + 0.5) / n
        pts = a[None, :] + t[:, None] * (b - a)[None, :]
        keys = self._cell_keys(pts[:, :2])
        pos = np.clip(np.searchsorted(self._keys, keys), 0, len(self._keys) - 1)
        over = (self._keys[pos] == keys) & (self._top[pos] >= pts[:, 2] + cell - 1e-9)
        return float(over.mean()) >= self._cfg.hidden_share


def is_noise(voxels: VoxelLabels, nodes: np.ndarray, name: str, prior: SizePrior,
             cfg: SegmentConfig) -> bool:
    """Rule 3 of the default method (module docstring): whether a fragment is noise."""
    if len(nodes) < cfg.min_voxels:
        return True
    return split_count(_measure(voxels, nodes, _max_hole(name, prior))[0], name, prior,
                       cfg) == 0


def floor_columns(voxels: VoxelLabels, nodes: np.ndarray, name: str, prior: SizePrior,
                  cfg: SegmentConfig, floor_z: float) -> np.ndarray:
    """The floor under label ``name`` (module docstring): (n,) bool over ``nodes`` (the nodes
    of the label), True on those in xy columns of the lattice that hold only floor-level nodes
    of it (at most two levels, the highest at most ``cfg.floor_sheet_height`` metres above
    ``floor_z``) and that the label's other columns do not enclose. All False when the rule is
    off (``floor_sheet_height`` 0), the prior knows no height for the category, or the
    category is less than ``1 / cfg.sheet_share`` times taller than two levels."""
    cell = voxels.voxel_size
    tall = prior.tall(name)
    out = np.zeros(len(nodes), bool)
    if cfg.floor_sheet_height <= 0 or tall is None or len(nodes) == 0 or \
            2.0 * cell > cfg.sheet_share * tall + 1e-9:
        return out
    cols, col, low, top = column_heights(voxels.points[nodes], cell)
    flat = (top - low <= cell + 1e-9) & (top <= floor_z + cfg.floor_sheet_height + 1e-9)
    if flat.all() or not flat.any():
        return flat[col]
    from scipy import ndimage

    lo = cols.min(0)
    raised = np.zeros(tuple(cols.max(0) - lo + 1), bool)
    raised[tuple((cols[~flat] - lo).T)] = True
    inside = ndimage.binary_fill_holes(raised)[tuple((cols - lo).T)]
    return (flat & ~inside)[col]


def fits_tall(height: float, label: str, prior: SizePrior, cfg: SegmentConfig,
              cell: float = 0.0) -> bool:
    """Whether a cluster ``height`` metres tall (:func:`~clr3d_core.segment.prior.vertical_extent`)
    is not taller than one instance of ``label``: at most ``cfg.height_margin`` times the
    category's tallest usual height (:meth:`~clr3d_core.segment.prior.SizePrior.tall`) grown by
    ``cfg.label_spread`` voxels at top and bottom. True when the prior knows no height or the
    rule is off (``height_margin`` 0)."""
    tall = prior.tall(label)
    if tall is None or cfg.height_margin <= 0:
        return True
    return height <= cfg.height_margin * (tall + 2.0 * cfg.label_spread * cell)


def split_layers(voxels: VoxelLabels, members: np.ndarray, name: str, prior: SizePrior,
                 cfg: SegmentConfig) -> list[np.ndarray]:
    """Rule 0 of the default method (module docstring): a fragment taller than one instance
    (:func:`fits_tall`) with empty z layers in it (levels of the lattice holding none of its
    nodes, bridged by ``cfg.link_gap``: a shelf board between books) is cut at those layers;
    other fragments come back whole. members : node indices into ``voxels``; returns the
    layers' node indices, lowest first."""
    cell = voxels.voxel_size
    if fits_tall(vertical_extent(voxels.points[members], cell), name, prior, cfg, cell):
        return [members]
    level = np.rint(voxels.points[members, 2] / cell).astype(np.int64)
    used = np.unique(level)
    starts = used[np.r_[True, np.diff(used) > 1]]  # first level of each run of used levels
    if len(starts) < 2:
        return [members]
    run = np.searchsorted(starts, level, side="right") - 1
    return [members[run == r] for r in range(len(starts))]


def split_fragment(voxels: VoxelLabels, members: np.ndarray, name: str, prior: SizePrior,
                   cfg: SegmentConfig, whole: np.ndarray | None = None) -> list[np.ndarray]:
    """Rules 0 and 1 of the default method (module docstring) on one fragment: its instances'
    nodes. whole : (M,) bool over the nodes of ``voxels``, set True on the nodes of the pieces
    of a gap split (:func:`gap_pieces`)."""
    layers = split_layers(voxels, members, name, prior, cfg)
    return [p for layer in layers for p in _split_xy(voxels, layer, name, prior, cfg, whole)]


def gap_pieces(voxels: VoxelLabels, members: np.ndarray, name: str, prior: SizePrior,
               cfg: SegmentConfig) -> list[np.ndarray] | None:
    """Rule 1's gap split (``cfg.gap_split``): the 26-connected pieces of a fragment's nodes
    ``members`` (link_gap's bridging undone) when there are several and each covers at least
    the category's smallest usual single footprint (:meth:`~.prior.SizePrior.least`, not
    grown: fused labels only make a piece larger); None otherwise (one piece, or a sliver: a
    chair leg cut off by an unseen strip is not a chair)."""
    if not cfg.gap_split or cfg.link_gap == 0:
        return None
    cluster = linked_clusters(voxels.ijk()[members], 0)
    if cluster.max(initial=0) < 1:
        return None
    pieces = [members[cluster == c] for c in np.unique(cluster)]
    hole = _max_hole(name, prior)
    least = prior.least(name)
    if any(_measure(voxels, p, hole)[0] < least for p in pieces):
        return None
    return pieces


def _split_xy(voxels: VoxelLabels, members: np.ndarray, name: str, prior: SizePrior,
              cfg: SegmentConfig, whole: np.ndarray | None = None) -> list[np.ndarray]:
    """Rule 1 of the default method (module docstring) on one fragment or layer."""
    pts = voxels.points[members]
    cell = voxels.voxel_size
    hole = _max_hole(name, prior)
    area, extent = _measure(voxels, members, hole)
    kmax = min(cfg.max_split, len(members) // cfg.min_voxels)
    k = split_count(area, name, prior, cfg, extent, cell)
    if k <= 1 or kmax < 2:
        return [members]
    pieces = gap_pieces(voxels, members, name, prior, cfg)
    if pieces is not None:
        if whole is not None:
            whole[members] = True
        return [p for piece in pieces for p in _split_xy(voxels, piece, name, prior, cfg)]
    ring = cfg.label_spread * cell
    big = cfg.split_margin * grown_area(prior.big(name), prior.longest.get(name), ring)
    small = prior.median[name] < cfg.small_cells * cell * cell
    kmin = max(2, int(np.ceil(area / big)))

    def parts_of(kk: int) -> list[np.ndarray]:
        part = _kmeans_xy(pts[:, :2], kk)
        return [members[part == p] for p in range(kk) if (part == p).any()]

    def all_fit(groups: list[np.ndarray]) -> bool:
        return all(fits_one(_measure(voxels, g, hole)[0], None, name, prior, cfg, cell)
                   for g in groups)

    for kk in range(kmin, kmax + 1 if small else 0):
        groups = parts_of(kk)
        if all_fit(groups):
            break
    else:
        k = min(k, kmax)
        groups = parts_of(k)
        if not small and cfg.part_floor > 0:
            floor = cfg.part_floor * grown_area(prior.least(name), prior.longest.get(name), ring)
            while k - 1 >= kmin and min(_measure(voxels, g, hole)[0] for g in groups) < floor:
                fewer = parts_of(k - 1)
                if not all_fit(fewer):
                    break
                k, groups = k - 1, fewer
    return rejoin_cut(voxels.ijk(), groups, cfg.cut_fraction, cfg.cut_min_nodes)


def merge_stacked(voxels: VoxelLabels, frags: list[np.ndarray], name: str, prior: SizePrior,
                  cfg: SegmentConfig) -> list[np.ndarray]:
    """Rule 2a of the default method (module docstring): fragments of label ``name`` one above
    the other (``cfg.stack_overlap`` of the smaller one's footprint cells inside the other's,
    an empty layer between them) merge — the closest pair in z first — while their union fits
    one instance by footprint, long side and height (the height bounds the gap). Off for a
    category whose height the prior does not know, and with ``height_margin`` 0.

    frags : node index arrays into ``voxels``, one per fragment. Returns the merged list.
    """
    tall = prior.tall(name)
    if len(frags) < 2 or tall is None or cfg.height_margin <= 0:
        return frags
    cell = voxels.voxel_size
    hole = _max_hole(name, prior)

    def info(nodes: np.ndarray):
        p = voxels.points[nodes]
        cells = footprint_cells(p, cell, hole)
        return nodes, p[:, 2].min(), p[:, 2].max(), set(map(tuple, cells.tolist()))

    items = [info(f) for f in frags]
    while True:
        best = None
        for a in range(len(items)):
            for b in range(len(items)):
                lo, hi = items[a], items[b]  # lo below hi
                gap = hi[1] - lo[2] - cell  # empty metres between them
                if a == b or gap < 0 or (best is not None and gap >= best[0]):
                    continue
                few, many = sorted((lo[3], hi[3]), key=len)
                if len(few & many) < cfg.stack_overlap * len(few):
                    continue
                union = np.r_[lo[0], hi[0]]
                u_area, u_ext = _measure(voxels, union, hole)
                if fits_one(u_area, u_ext, name, prior, cfg, cell) and fits_tall(
                        vertical_extent(voxels.points[union], cell), name, prior, cfg, cell):
                    best = (gap, a, b, union)
        if best is None:
            return [x[0] for x in items]
        _, a, b, union = best
        items = [x for k, x in enumerate(items) if k not in (a, b)] + [info(union)]


def rejoin_cut(ijk: np.ndarray, groups: list[np.ndarray], fraction: float,
               min_nodes: int = 0) -> list[np.ndarray]:
    """Join parts of one split that share too much of a cut to be separate objects.

    ijk : (M, 3) int64 lattice indices of all nodes; groups : node index arrays, the parts.
    Two parts, both of at least ``min_nodes`` nodes, are joined when the nodes of either that
    have a 26-neighbour in the other number more than ``fraction`` times the smaller part's
    node count (joins are transitive).
    Returns the joined parts (a part joined with none is returned as it was).
    """
    if fraction <= 0 or len(groups) < 2:
        return groups
    from scipy.spatial import cKDTree

    trees = [cKDTree(ijk[g]) for g in groups]
    root = list(range(len(groups)))

    def find(a: int) -> int:
        while root[a] != a:
            root[a] = root[root[a]]
            a = root[a]
        return a

    for a in range(len(groups)):
        for b in range(a + 1, len(groups)):
            if min(len(groups[a]), len(groups[b])) < min_nodes:
                continue
            touch = sum(int(np.isfinite(trees[y].query(ijk[groups[x]],
                                                          distance_upper_bound=1.8)[0]).sum())
                        for x, y in ((a, b), (b, a)))
            if touch > fraction * min(len(groups[a]), len(groups[b])):
                root[find(a)] = find(b)
    joined: dict[int, list[np.ndarray]] = {}
    for a, g in enumerate(groups):
        joined.setdefault(find(a), []).append(g)
    return [np.concatenate(v) if len(v) > 1 else v[0] for v in joined.values()]


def _max_hole(name: str, prior: SizePrior) -> float | None:
    """Largest hole filled in a footprint of ``name``: the median single-instance footprint (a
    larger hole is floor enclosed by several instances, not the inside of one)."""
    return prior.median.get(name)


def _measure(voxels: VoxelLabels, nodes: np.ndarray, max_hole: float | None = None
             ) -> tuple[float, float]:
    """(footprint area m², long side m) of ``nodes`` (holes up to ``max_hole`` m² filled)."""
    cells = footprint_cells(voxels.points[nodes], voxels.voxel_size, max_hole)
    return float(len(cells)) * voxels.voxel_size ** 2, cells_extent(cells, voxels.voxel_size)
