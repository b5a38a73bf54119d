"""Objects standing on a support but read under the support's label, made instances of their own.

A cup on a coffee table covers a few pixels of most frames, and its fused ``lseg`` label is often
the table's: the cup's voxels then belong to the table's instance, and "How many objects are on
top of the coffee table?" or "What is on top of the coffee table?" find nothing. Such an object
still shows in the geometry: voxels of the support's instance that rise above the surface its
columns end at (:func:`~clr3d_core.prepare.boxes.surface_heights`), apart from every other
instance.

The rule, for each instance whose category has a top surface
(:func:`~clr3d_core.datagen.catalog.top_surface_categories`) and its surface height ``s``:

* the instance's voxels more than ``RestingConfig.rise_voxels`` voxels above ``s`` fall into
  26-connected *pieces*;
* a piece becomes an instance of its own when it has at least ``min_voxels`` voxels, no voxel
  of another instance lies within ``clearance_voxels`` voxels of it (a piece beside a tv that
  stands on its stand is that tv's label bleeding into the stand, not another object), and its
  footprint is no more than ``max_elongation`` times as long as it is wide (a strip along a
  wardrobe's top edge is its cornice) and it starts at the first level above the rise (it
  stands on the support: a cluster higher up in the support's columns floats over it); the
  support's voxels under it, from the first level above the surface up to the rise, go with it
  (the object's foot, which the rise left out);
* its label is the category, among those that stand on furniture
  (:func:`~clr3d_core.datagen.catalog.categories_for` ``"surface"``: cup, book, vase, lamp, ...)
  and are usually at least as tall as the piece (the size prior's largest usual height),
  with the highest mean probability over the piece's voxels (the grounding classifier's softmax,
  the one :mod:`.likeness` averages).

With ``RestingConfig.loose``, voxels that no instance holds but that are labelled with a category
that stands on furniture join the rise where they stand over the support's xy columns: a cup on a
dining table read as "bowl", only five of its voxels dense enough for the segmentation (fewer
than an instance needs, so it dropped them as noise), is found as a piece all the same
(``resting_pieces``' ``loose`` mask).

Measured on the ``lseg`` labels of the decision datasets (training and validation splits of
``t_sr``, ``dec_single`` and ``dec_multi``: 40 rooms and multi-room scenes), before it was
shipped: of the 51 pieces the rule keeps, 46 overlap a ground-truth object of a category that
stands on furniture, 43 of them an object no instance had found; the piece's label is that
object's for 22. Questions right (``clr3d eval --rows CLR3D --iterations 200``, per question):
474 -> 487 of 615, 490 -> 500 of 691, 563 -> 571 of 825. Variants of one setting each (10
voxels at least, a clearance of 3 voxels, an elongation of 3, a rise of 2.5 voxels) moved the
three by -6 to +4 questions, none better on all three. The height check on the label came
after (pieces of 20-28 cm labelled "cup" were vases): 487 -> 489, 500 -> 505, 571 -> 570
(13 questions right only with it, 7 only without). The loose voxels came last (sixteenth
session, the shipped ``lseg`` weights of the fifteenth): 523 -> 526 of 615, 536 -> 540 of 691,
598 -> 601 of 825 (13 questions right only with them, 3 only without: two books on a bookshelf's
top that the loose voxels join into one, a book read twice). Also refusing a label whose
footprint the piece is too small for (the segmentation's noise rule) gained nothing there
(one question fewer on ``dec_multi``).

Until the nineteenth session the foot took every voxel of the support, loose ones included,
above the surface in the piece's columns, however high: on a desk by a wall, the loose voxels
of the wall 1.7-2.3 m up, labelled "lamp", joined the laptop 0.6 m below them, and the two made
one "lamp" (``t_sr`` test room 05107). With the foot ending at the rise and floating clusters
no pieces, the decision datasets answer as many questions (``t_sr`` 526 -> 527, ``dec_single``
543 -> 542, ``dec_multi`` 604 -> 604; 3 right only with the change, 3 only without); shipped
as the rule this docstring states. The test splits, measured once after: ``t_sr`` 118 -> 120 of
133 (that laptop), ``t_mr`` 147 -> 147 of 157, ``t_house`` 77 -> 75 of 92: in house-05301 the
clock on a wardrobe's top starts more than a voxel over the rise and now floats, so "what is
on top of the wardrobe?" finds nothing. The field holds only the clock's top face there (it is
seen in 0.4 % of the capture): 12 voxels at 2.30-2.34 m with no voxel at all, of any label,
from 2.0 to 2.26 m in their columns (neither the clock's body nor the wardrobe's top under it
was seen), so the piece does float in the geometry; the old rule's "clock" there came from the
label alone (twentieth session).

Objects on the *inner* shelves of furniture (books in a cabinet's open niche, read as
"cabinet": 8 of the 24 wrong ``count_inside`` answers of the decision sets are 0 for a cabinet,
a tv stand or a coffee table) were tried the same way and not shipped (eighteenth session): a
level holding half the cells of the container's fullest level is a board, and between two
boards the voxels more than two cells inside the boards' outline, two levels tall and two
cells deep, make pieces, tested like the rise over a top. It found the books of a cabinet's
niche, and also strips of its panels and several pieces per bookshelf: ``t_sr`` 526 -> 520 of
615, ``dec_single`` 541 -> 549 of 691 (one cell inside the outline: 521 and 547), so it is
not a gain on every set.

The shape of a piece cannot tell a cup read as "bowl" from a bowl at 4 cm (twenty-second
session, the prepared ``lseg`` scenes of the ``t_sr`` and ``dec_single`` decision splits, each
instance of a small category matched to the ground-truth box holding most of its voxels): the
four cups read as bowls span 0.04-0.16 m on a side and 0.08 m high, the six bowls read as
bowls 0.12-0.28 m on a side and 0.04-0.08 m high (a 16 x 16 cm cup against a 12 x 12 cm bowl),
so a width or height-to-width rule would relabel bowls with the cups. Nor does "nothing under
it" tell a false small piece from a true one there: of the small pieces of all three decision
sets with support under fewer than a fifth of their columns, 28 were the object their label
says and 29 were not.

A lower rise or fewer voxels do not find the cups still lost in a counter's or a table's
instance either (twenty-third session; the 20 ground-truth cups of the ``dec_single``
decision rooms: 12 have no instance of their own, most of them inside a counter's or a
table's; per question on cache-free copies, the shipped values 528 / 552 / 605 of 615 / 691 /
825 on ``t_sr`` / ``dec_single`` / ``dec_multi``): a rise of 1 voxel is the same rule as 1.5
on the 4 cm lattice (same answers); 0.5 voxels 529 / 548 / 605; 0.5 with at least 9 voxels
527 / 547 / 606; 1.5 with at least 4 voxels 528 / 550 / 602. Nor do the voxels' own
probabilities pick the lost objects out of the support: of a support's voxels inside the box
of an object that stands on it, those whose likeliest surface category has probability above
0.2 are 230 on the ``t_sr`` rooms against 276 elsewhere in the supports, and over all the
voxels inside such boxes the likeliest surface category is the object's for 43 %; nor do the superpoints, which hold 18 of 21 such objects of the
``t_sr`` rooms together with more of their support than of the object.

Conventions: world frame, metres, z up; voxel centres on one lattice of spacing ``voxel_size``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..options import option
from .boxes import instance_arrays


@dataclass(frozen=True)
class RestingConfig:
    """When a piece of a support's voxels above its surface is an object of its own."""

    rise_voxels: float = option(
        1.5, "A support's voxel belongs to a piece when it lies more than this many voxels "
             "above the support's surface.")
    min_voxels: int = option(6, "Fewest voxels of a piece that becomes an instance.")
    clearance_voxels: float = option(
        2.0, "No voxel of another instance may lie closer than this many voxels (centre to "
             "centre) to the piece; 0: no clearance asked.")
    max_elongation: float = option(
        4.0, "Largest ratio of a piece's footprint long side to its width (area / long side).")
    loose: bool = option(
        True, "Voxels that no instance holds but that are labelled with a category that stands "
              "on furniture (a fragment the segmentation dropped as noise) join the pieces "
              "over a support's footprint; False: only the support's own voxels.")
    fit_height: bool = option(
        True, "Label a piece only with a category at least as tall, usually, as the piece (the "
              "size prior's largest usual height); False: any category that stands on "
              "furniture.")

    def __post_init__(self) -> None:
        if self.rise_voxels < 0 or self.clearance_voxels < 0:
            raise InputError("RestingConfig.rise_voxels and clearance_voxels must be >= 0")
        if self.min_voxels < 1:
            raise InputError(f"RestingConfig.min_voxels must be >= 1, got {self.min_voxels}")
        if self.max_elongation < 1:
            raise InputError(f"RestingConfig.max_elongation must be >= 1, got "
                             f"{self.max_elongation}")


def _elongation(points: np.ndarray, cell: float) -> float:
    """Footprint long side over its width (area / long side) of ``points`` (n, 3)."""
    from ..segment.prior import cells_extent, footprint_cells

    cells = footprint_cells(points, cell)
    long = cells_extent(cells, cell)
    return long * long / (len(cells) * cell * cell)


def resting_pieces(points: np.ndarray, node_instance: np.ndarray, voxel_size: float,
                   surfaces: dict[int, float], cfg: RestingConfig | None = None,
                   loose: np.ndarray | None = None) -> list[tuple[int, np.ndarray]]:
    """The pieces of supports' voxels that are objects standing on them (module docstring).

    Parameters
    ----------
    points : (M, 3) float64 voxel centres, world frame, metres (one lattice).
    node_instance : (M,) int64 instance id per voxel (-1: none).
    voxel_size : the lattice spacing, metres.
    surfaces : support instance id -> its surface height, metres (world z).
    loose : optional (M,) bool, voxels that no instance holds and that may join a piece too
        where they stand over the support's footprint (its xy columns).

    Returns
    -------
    (support id, (n,) int64 indices into ``points``) per piece, supports in id order; no voxel
    is in two pieces.
    """
    from scipy.spatial import cKDTree

    from ..segment.instances import linked_clusters

    cfg = cfg or RestingConfig()
    points, node_instance = instance_arrays(points, node_instance, "resting pieces")
    owned = np.flatnonzero(node_instance >= 0)
    if not len(owned):
        return []
    tree = cKDTree(points[owned])
    reach = cfg.clearance_voxels * voxel_size * (1.0 - 1e-6)
    ijk = np.rint((points - points.min(axis=0)) / voxel_size).astype(np.int64)
    out, taken = [], np.zeros(len(points), bool)
    free = None if loose is None else np.flatnonzero(loose & (node_instance < 0))
    for sid in sorted(surfaces):
        own = np.flatnonzero(node_instance == sid)
        if free is not None:  # the support's voxels and the loose ones over its columns
            own = np.union1d(own, free[_in_columns(ijk[free], ijk[own])])
        rise = surfaces[sid] + cfg.rise_voxels * voxel_size  # height, metres
        up = own[points[own, 2] > rise]
        if not len(up):
            continue
        piece = linked_clusters(ijk[up], 0)  # 26-connected
        for k in range(int(piece.max()) + 1):
            nodes = up[piece == k]
            if len(nodes) < cfg.min_voxels:
                continue
            if reach > 0:
                near = tree.query_ball_point(points[nodes], reach)
                if any((node_instance[owned[j]] != sid).any() for j in map(np.asarray, near)
                       if len(j)):
                    continue
            if _elongation(points[nodes], voxel_size) > cfg.max_elongation:
                continue
            if points[nodes, 2].min() > rise + voxel_size:
                continue  # it floats over the support instead of standing on it
            nodes = _down_to_surface(nodes, own, ijk, points, surfaces[sid], voxel_size, rise)
            nodes = nodes[~taken[nodes]]  # a foot under two stacked pieces goes to the first
            taken[nodes] = True
            out.append((int(sid), nodes))
    return out


def _in_columns(ijk: np.ndarray, of: np.ndarray) -> np.ndarray:
    """(n,) bool: whether each lattice index ``ijk`` (n, 3) lies in an xy column of ``of``."""
    span = int(max(ijk[:, 1].max(initial=0), of[:, 1].max(initial=0))) + 1
    return np.isin(ijk[:, 0] * span + ijk[:, 1], of[:, 0] * span + of[:, 1])


def _down_to_surface(nodes: np.ndarray, own: np.ndarray, ijk: np.ndarray, points: np.ndarray,
                     surface: float, voxel_size: float, rise: float) -> np.ndarray:
    """``nodes`` and the support's nodes ``own`` (with the loose ones over its columns) under
    them, in their xy columns, from the first level above ``surface`` up to ``rise`` (the
    height, metres, pieces begin above): the object's foot, which the rise left out. What lies
    above the rise in those columns is not the foot: it joins the piece only when linked to it;
    as a separate cluster it is another piece or none (loose voxels of the wall 0.6 m above a
    desk's laptop are not part of the laptop)."""
    z = points[own, 2]
    foot = (z > surface + 0.5 * voxel_size) & (z <= rise)
    low = own[foot & _in_columns(ijk[own], ijk[nodes])]
    return np.union1d(nodes, low)


def resting_label(probabilities: np.ndarray, label_names: tuple[str, ...], candidates,
                  height: float | None = None, prior=None) -> int:
    """The index into ``label_names`` of the candidate label with the highest mean of
    ``probabilities`` (n, K) over a piece's voxels; -1 when no candidate is a label name.

    With ``height`` (metres, :func:`~clr3d_core.segment.prior.vertical_extent` of the piece)
    and a :class:`~clr3d_core.segment.prior.SizePrior` on the voxels' lattice, only candidates
    whose largest usual height (:meth:`~clr3d_core.segment.prior.SizePrior.tall`) is at least
    ``height`` are chosen from (a piece 28 cm tall is no cup), unless none is; candidates the
    prior has no height for stay."""
    names = set(candidates)
    cols = [k for k, name in enumerate(label_names) if name in names]
    if height is not None and prior is not None:
        fit = [k for k in cols if (prior.tall(label_names[k]) or np.inf) >= height - 1e-6]
        cols = fit or cols
    if not cols:
        return -1
    mean = np.asarray(probabilities, np.float64)[:, cols].mean(axis=0)
    return int(cols[int(np.argmax(mean))])
