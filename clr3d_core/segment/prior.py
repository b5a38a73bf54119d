"""Per-category size priors: how large one instance of a concept usually is, seen from above.

The default instance method (:mod:`.instances`) compares the *footprint* of a voxel cluster —
the area of the xy cells its nodes cover, after closing gaps of one cell (chair legs) and filling
holes — with the footprint of a single instance of its category, to decide how many touching
instances the cluster holds. A footprint is robust to what a fitted field leaves out: an unseen
side or the hidden face where two objects touch removes voxels but hardly changes the footprint.

A :class:`SizePrior` is learnt from scenes with ground truth (:meth:`SizePrior.from_instances`:
footprints of ground-truth instances measured the same way), or falls back to
:data:`TYPICAL_FOOTPRINT_M2`, common-sense sizes of indoor objects. A learnt prior also keeps how
many instances each size came from and the pooled spread of sizes, so that a category seen once
or twice is not split the moment an instance is a little larger (:meth:`SizePrior.big`), and,
when heights were measured, the tallest usual instance (:meth:`SizePrior.tall`): what tells a
floor lamp seen as a base and a shade from two objects on two shelves of a bookcase.

Sizes depend on the lattice they were measured on: a footprint covers the cells its voxels fall
in, so an instance L x W metres measures about (L + c)(W + c) on cells of side c, and its long
side and height about one cell more than the object's. A prior records that cell
(``SizePrior.voxel``) and :meth:`SizePrior.at_voxel` re-expresses it for another lattice: a prior
learnt at 4 cm and applied to a 2.5 cm field has every footprint shrunk by 1.5 cm across each
dimension (a 0.25 m² chair footprint measured as 0.54 x 0.54 m becomes 0.525 x 0.525 m) and its
long sides and heights 1.5 cm shorter; without that, every object would look a little smaller
than the prior expects and touching pairs would be split less often. :func:`segment
<clr3d_core.segment.segment>` applies it to the voxels' own cell.

The product's default is the prior shipped in ``assets/models/size_prior.json``
(:func:`default_prior`, made by ``clr3d train size-prior`` from the ground truth of generated
training scenes), the typical sizes only when that file is missing; :func:`default_prior_key`
is its identity in cache keys.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..storage import file_digest

log = logging.getLogger(__name__)

PRIOR_NAME = "size_prior.json"
"""File name of the shipped prior under ``assets/models/``."""
PRIOR_ENV = "CLR3D_SIZE_PRIOR"
"""Environment variable naming another file to use as the shipped prior."""

# Typical footprint (square metres) of one instance: (median, largest usual). Common-sense sizes
# of furniture and household objects, used when no prior was learnt.
TYPICAL_FOOTPRINT_M2: dict[str, tuple[float, float]] = {
    "chair": (0.25, 0.36), "pillow": (0.25, 0.32), "stool": (0.12, 0.2),
    "armchair": (0.6, 0.8), "sofa": (1.8, 2.8), "bed": (3.0, 4.0), "table": (1.0, 2.0),
    "coffee table": (0.6, 1.0), "dining table": (1.4, 2.4), "desk": (0.8, 1.3),
    "nightstand": (0.2, 0.3), "cabinet": (0.5, 1.0), "bookshelf": (0.4, 0.8),
    "book": (0.03, 0.06), "cup": (0.008, 0.015), "bowl": (0.03, 0.05), "plant": (0.1, 0.25),
    "lamp": (0.1, 0.2), "tv": (0.15, 0.3), "monitor": (0.08, 0.15), "toilet": (0.3, 0.4),
    "sink": (0.3, 0.5), "bathtub": (1.2, 1.6), "rug": (2.5, 6.0), "vase": (0.02, 0.04),
    "clock": (0.02, 0.05), "picture": (0.03, 0.08), "mirror": (0.05, 0.1),
}


FEW = 5
"""Categories measured fewer times than this get their largest usual size from the pooled
spread of the others (:meth:`SizePrior.big`)."""

TAIL = 0.02
"""Share of the measured instances that a learnt prior's largest usual footprint, long side and
height leave above them (:meth:`SizePrior.from_instances`): the maximum of hundreds of
instances is set by the rarest one (the largest of the 470 books of the shipped prior's
scenes, 0.038 m², is 1.14 times their 98th percentile), and a largest size that high lets a
cluster of two or three small objects pass as one. The quantile is taken as a measured value
(``np.quantile(..., method="higher")``): long sides and heights come in whole cells, and an
interpolated quantile would fall between two of them, below a length many instances have; of
at most ``1 / TAIL`` instances it is the maximum."""


def footprint_cells(points: np.ndarray, cell: float, max_hole: float | None = None
                    ) -> np.ndarray:
    """(k, 2) int64 xy cells of side ``cell`` covered by ``points`` (n, 3) world, after closing
    one-cell gaps and filling holes.

    max_hole : only holes up to this area, m², are filled (None: all). A hole larger than one
        instance's footprint is not the unseen inside of an object but floor enclosed by
        several objects (chairs all round a table).
    """
    from scipy import ndimage

    ij = np.floor(np.asarray(points)[:, :2] / cell).astype(np.int64)
    if len(ij) == 0:
        return np.zeros((0, 2), np.int64)
    lo = ij.min(0) - 2
    size = ij.max(0) - lo + 3
    mask = np.zeros(size, bool)
    mask[ij[:, 0] - lo[0], ij[:, 1] - lo[1]] = True
    mask = ndimage.binary_closing(mask, np.ones((3, 3), bool))
    filled = ndimage.binary_fill_holes(mask)
    if max_hole is not None:
        holes, n = ndimage.label(filled & ~mask)
        if n:
            sizes = np.bincount(holes.ravel(), minlength=n + 1) * cell * cell
            big = sizes > max_hole
            big[0] = False
            filled &= ~big[holes]
    return np.argwhere(filled) + lo


def column_heights(points: np.ndarray, cell: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The xy columns of lattice nodes ``points`` (n, 3) world, metres, on cells of side
    ``cell`` centred on the nodes: (k, 2) int64 cells, (n,) int64 column of each point, and
    (k,) lowest and highest z of each column."""
    p = np.asarray(points, np.float64)
    cells, col = np.unique(np.rint(p[:, :2] / cell).astype(np.int64), axis=0,
                           return_inverse=True)
    col = col.reshape(-1)
    low = np.full(len(cells), np.inf)
    top = np.full(len(cells), -np.inf)
    np.minimum.at(low, col, p[:, 2])
    np.maximum.at(top, col, p[:, 2])
    return cells, col, low, top


def footprint_area(points: np.ndarray, cell: float, max_hole: float | None = None) -> float:
    """Footprint area in square metres of ``points`` (n, 3) world, holes up to ``max_hole`` m²
    filled (see :func:`footprint_cells`)."""
    return float(len(footprint_cells(points, cell, max_hole))) * cell * cell


def cells_extent(cells: np.ndarray, cell: float) -> float:
    """Long side, metres, of footprint ``cells`` (k, 2) int64: the long side of the smallest
    rectangle around the cells among orientations 7.5° apart, plus one cell (an object turned
    45° measures its own long side, not its box's diagonal)."""
    c = np.asarray(cells, np.float64)
    if len(c) == 0:
        return 0.0
    ang = np.deg2rad(np.arange(0.0, 90.0, 7.5))
    t = c @ np.stack([np.cos(ang), np.sin(ang)])  # (k, a) along each direction
    u = c @ np.stack([-np.sin(ang), np.cos(ang)])  # (k, a) across it
    du, dt = np.ptp(u, 0) + 1.0, np.ptp(t, 0) + 1.0
    best = int(np.argmin(du * dt))
    return float(max(du[best], dt[best])) * cell


def grown_area(area: float, long_side: float | None, ring: float) -> float:
    """Area, m², of a footprint of ``area`` m² grown by ``ring`` metres on every side, modelled as
    a rectangle with long side ``long_side`` (m; a square when None or shorter than the square's
    side): ``(long + 2 ring) (area / long + 2 ring)``. A negative ``ring`` shrinks it (each side
    kept at least a quarter of its length)."""
    if ring == 0 or area <= 0:
        return area
    long = max(long_side or 0.0, float(np.sqrt(area)))
    short = area / long
    return max(long + 2.0 * ring, long / 4.0) * max(short + 2.0 * ring, short / 4.0)


def vertical_extent(points: np.ndarray, cell: float) -> float:
    """Height, metres, of ``points`` (n, 3) world: the z range of the nodes plus one cell (a
    node stands for the cube around it); 0 for no points."""
    z = np.asarray(points)[:, 2]
    return float(np.ptp(z)) + cell if len(z) else 0.0


def footprint_extent(points: np.ndarray, cell: float) -> float:
    """Long side, metres, of the footprint of ``points`` (n, 3) world (see :func:`cells_extent`)."""
    return cells_extent(footprint_cells(points, cell), cell)


@dataclass(frozen=True)
class SizePrior:
    """Footprint of one instance per category: ``median``, ``largest`` and ``smallest`` usual
    area, m², and ``longest``, the largest usual long side of a footprint, metres
    (:func:`footprint_extent`; categories without it are judged by area alone). ``counts``:
    instances measured per category (empty for the typical prior); ``spread``: the median
    largest-to-median ratio of the categories measured at least :data:`FEW` times (1: none);
    ``tallest``: the largest usual height of an instance, metres (:func:`vertical_extent`;
    empty for the typical prior and for priors saved before heights were measured: the rules
    that need a height are then off for that category); ``side``: the median long side of a
    footprint, metres (how many instances stand in a row, :func:`~.instances.split_count`;
    empty likewise); ``voxel``: the lattice cell, metres, the sizes were measured on (None:
    unknown, as for the typical prior; see :meth:`at_voxel`).

    Learnt from measurements, ``largest`` is the largest usual single-instance footprint seen
    (all but the :data:`TAIL` share of the instances are no larger): a cluster no larger than
    that (times a margin) is never split, so categories whose sizes vary a lot (plants, sofas)
    are split only when a cluster is bigger than nearly every instance seen.
    """

    median: dict[str, float] = field(default_factory=dict)
    largest: dict[str, float] = field(default_factory=dict)
    source: str = "typical sizes"
    smallest: dict[str, float] = field(default_factory=dict)
    longest: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    spread: float = 1.0
    tallest: dict[str, float] = field(default_factory=dict)
    side: dict[str, float] = field(default_factory=dict)
    voxel: float | None = None

    def at_voxel(self, cell: float) -> "SizePrior":
        """This prior as it would have been measured on a lattice of ``cell`` metres.

        A footprint measured on cells of side ``c`` is about one cell wider and longer than the
        object (:func:`footprint_cells` covers every cell a voxel falls in, plus
        :func:`cells_extent`'s one cell), so moving from ``self.voxel`` to ``cell`` adds
        ``d = cell - voxel`` to every long side, median side and height and grows each area by
        ``d / 2`` on every side (:func:`grown_area`, a rectangle with the category's median or
        longest side; negative ``d`` shrinks). Returns ``self`` when ``voxel`` is None (the
        typical prior: common-sense sizes, no lattice) or equals ``cell``.
        """
        if cell <= 0:
            raise InputError(f"a lattice cell must be positive, got {cell}")
        if self.voxel is None or abs(cell - self.voxel) < 1e-9:
            return self
        d = cell - self.voxel

        def areas(values: dict[str, float], sides: dict[str, float]) -> dict[str, float]:
            return {k: grown_area(v, sides.get(k), d / 2.0) for k, v in values.items()}

        def lengths(values: dict[str, float]) -> dict[str, float]:
            return {k: max(v + d, v / 4.0) for k, v in values.items()}

        return replace(self, median=areas(self.median, self.side),
                       largest=areas(self.largest, self.longest),
                       smallest=areas(self.smallest, {}), longest=lengths(self.longest),
                       tallest=lengths(self.tallest), side=lengths(self.side), voxel=cell)

    def big(self, label: str) -> float:
        """The largest usual single footprint of ``label``, m²: the largest seen, but for a
        category measured fewer than :data:`FEW` times at least ``spread`` times its median.

        A largest size seen among one or two instances is no more than a median: the generator
        (and the world) makes larger ones. ``spread`` is the typical largest-to-median ratio of
        the categories measured at least :data:`FEW` times, pooled over them
        (:meth:`from_instances`).
        """
        big = max(self.largest[label], self.median[label])
        if self._few(label):
            big = max(big, self.spread * self.median[label])
        return big

    def _few(self, label: str) -> bool:
        """Whether ``label``'s sizes were measured on fewer than :data:`FEW` instances (never
        for the typical prior, which counts none)."""
        return 0 < self.counts.get(label, FEW) < FEW

    def tall(self, label: str) -> float | None:
        """The largest usual height of ``label``, metres, None when not measured or the prior
        does not know the label (:meth:`knows`); like :meth:`big`, a category measured fewer
        than :data:`FEW` times gets at least ``spread`` times its tallest seen (one or two
        instances are no more than a median)."""
        tall = self.tallest.get(label) if self.knows(label) else None
        if tall is not None and self._few(label):
            tall *= self.spread
        return tall

    def least(self, label: str) -> float:
        """The smallest usual single footprint of ``label`` for judging a split's parts
        (:meth:`small`), but for a category measured fewer than :data:`FEW` times at most its
        median divided by ``spread``: the smallest of one or two instances is no less than a
        median, as :meth:`big` says of the largest."""
        least = self.small(label)
        if self._few(label):
            least = min(least, self.median[label] / self.spread)
        return least

    def small(self, label: str) -> float:
        """The smallest usual single footprint of ``label`` (half the median when unknown)."""
        return self.smallest.get(label, self.median[label] / 2.0)

    @staticmethod
    def typical() -> "SizePrior":
        """The built-in common-sense prior :data:`TYPICAL_FOOTPRINT_M2`."""
        return SizePrior({k: v[0] for k, v in TYPICAL_FOOTPRINT_M2.items()},
                         {k: v[1] for k, v in TYPICAL_FOOTPRINT_M2.items()})

    @staticmethod
    def from_instances(footprints: dict[str, list[float]], source: str = "learnt",
                       fallback: "SizePrior | None" = None,
                       extents: dict[str, list[float]] | None = None,
                       heights: dict[str, list[float]] | None = None,
                       voxel: float | None = None) -> "SizePrior":
        """A prior from measured single-instance footprints per label (m²): the median, the
        largest and the smallest, from their long sides (``extents``, metres) the largest and
        the median, and from their heights (``heights``, metres, :func:`vertical_extent`) the
        largest; labels with no measurement keep ``fallback``'s values (the typical prior by
        default). ``voxel``: the lattice cell, metres, they were measured on.

        The largest area, the longest side and the tallest height are the ``1 - TAIL``
        quantile as a measured value (:data:`TAIL`; the maximum for at most ``1 / TAIL``
        instances), the smallest area the minimum.
        """
        fb = SizePrior.typical() if fallback is None else fallback
        median, largest, smallest = dict(fb.median), dict(fb.largest), dict(fb.smallest)
        longest, counts, tallest = dict(fb.longest), dict(fb.counts), dict(fb.tallest)
        side = dict(fb.side)
        ratios = []
        for label, areas in footprints.items():
            a = np.asarray([x for x in areas if x > 0], np.float64)
            if len(a):
                median[label] = float(np.median(a))
                largest[label] = _upper(a)
                smallest[label] = float(a.min())
                counts[label] = int(len(a))
                if len(a) >= FEW:
                    ratios.append(largest[label] / median[label])
        for label, sides in (extents or {}).items():
            e = [x for x in sides if x > 0]
            if e and label in median:
                longest[label] = _upper(e)
                side[label] = float(np.median(e))
        for label, hs in (heights or {}).items():
            h = [x for x in hs if x > 0]
            if h and label in median:
                tallest[label] = _upper(h)
        spread = float(np.median(ratios)) if ratios else fb.spread
        return SizePrior(median, largest, source, smallest, longest, counts, spread, tallest,
                         side, voxel)

    def knows(self, label: str) -> bool:
        return label in self.median

    def to_dict(self) -> dict:
        return {"source": self.source, "median": self.median, "largest": self.largest,
                "smallest": self.smallest, "longest": self.longest, "counts": self.counts,
                "spread": self.spread, "tallest": self.tallest,
                "side": self.side, "voxel": self.voxel}

    @staticmethod
    def from_dict(d: dict, path: str | Path | None = None) -> "SizePrior":
        try:
            med = {str(k): float(v) for k, v in d["median"].items()}
            big = {str(k): float(v) for k, v in d["largest"].items()}
            small = {str(k): float(v) for k, v in d.get("smallest", {}).items()}
            long = {str(k): float(v) for k, v in d.get("longest", {}).items()}
            counts = {str(k): int(v) for k, v in d.get("counts", {}).items()}
            spread = float(d.get("spread", 1.0))
            tall = {str(k): float(v) for k, v in d.get("tallest", {}).items()}
            side = {str(k): float(v) for k, v in d.get("side", {}).items()}
            voxel = None if d.get("voxel") is None else float(d["voxel"])
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise InputError(f"not a size prior ({exc}); expected {{'median': {{label: m2}}, "
                             f"'largest': {{label: m2}}}}", path) from exc
        named = set(small) | set(long) | set(counts) | set(tall) | set(side)
        if set(med) != set(big) or not named <= set(med) \
                or any(v <= 0 for v in (*med.values(), *big.values(), *small.values(),
                                        *long.values(), *counts.values(), *tall.values(),
                                        *side.values())) \
                or spread < 1.0 or (voxel is not None and not voxel > 0):
            raise InputError("a size prior needs positive 'median' and 'largest' areas for the "
                             "same labels (and counts > 0, spread >= 1, voxel > 0)", path)
        return SizePrior(med, big, str(d.get("source", "file")), small, long, counts, spread,
                         tall, side, voxel)

    @staticmethod
    def load(path: str | Path) -> "SizePrior":
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise InputError(f"cannot read the size prior ({exc})", path) from exc
        return SizePrior.from_dict(d, path)


def _upper(values) -> float:
    """The largest usual one of ``values``: their ``1 - TAIL`` quantile (see :data:`TAIL`)."""
    return float(np.quantile(np.asarray(values, np.float64), 1.0 - TAIL, method="higher"))


def shipped_prior_path() -> Path:
    """The shipped prior ``assets/models/size_prior.json`` (``$CLR3D_SIZE_PRIOR`` when set;
    found like the shipped weights, :func:`~clr3d_core.features.lseg.shipped_weights_path`)."""
    from ..features.lseg import shipped_weights_path

    return shipped_weights_path(PRIOR_NAME, PRIOR_ENV)


def default_prior() -> SizePrior:
    """The prior the product segments with: the shipped one (:func:`shipped_prior_path`) when
    the file exists, else :meth:`SizePrior.typical` (logged: the rules that need learnt heights
    and long sides are then off). An unreadable shipped file raises InputError naming it."""
    path = shipped_prior_path()
    if not path.is_file():
        log.info("no shipped size prior at %s; segmenting with the built-in typical sizes "
                 "(no heights or long sides)", path)
        return SizePrior.typical()
    return SizePrior.load(path)


def default_prior_key() -> dict:
    """``{"size_prior": digest}`` of the prior file :func:`default_prior` reads, for the keys of
    caches built with it; ``{}`` when the typical prior applies (so caches made before a prior
    was shipped, all with the typical sizes, stay valid)."""
    path = shipped_prior_path()
    return {"size_prior": file_digest(path)} if path.is_file() else {}
