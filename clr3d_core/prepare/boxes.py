"""Axis-aligned boxes of segmented instances, with the top face read where nothing rests on it.

A prepared instance is a set of occupied voxel centres; its box is their extent, except for the
**top face**. Where an object rests on another (a cup on a table, a tv on its stand), the fused
labels bleed across the contact: the support's voxels rise a few voxels into the object resting
on it (and the lowest voxels of the object may carry the support's label). The support's box top
then sits at the height of the object's lower part instead of its own surface, and the contact
relations — ``on_top_of`` and ``above`` (:class:`~clr3d_core.reason.relations.GeometricRelations`,
which compare a box bottom with a box top within centimetres) — fail for every object on it.

The rule: look at each xy column (a cell of the voxel lattice) of an instance, and call the
column *covered* when another instance that stands higher (its lowest voxel is above this
instance's lowest voxel: it rests on this one, on something else, or hangs above) has voxels in
the same column or a neighbouring one (``BoxConfig.contact_cells``) that start no higher than
``contact_band_voxels`` voxels above the column's top and end no lower than one voxel below it
— something is in contact with the top of that column. The instance's top is the highest voxel
of its uncovered columns; when every column is covered (an object wholly under or inside
another: a bowl in a shelf) the plain extent is kept. A support's own surface is what it shows
where nothing stands on it, which is the box top the generator's definitions use. An object's
own top is unchanged where nothing rests on it: a chair's back beside a table, a lamp beside a
wardrobe (both stand on the floor, so neither covers the other). The other five faces are the
voxel extent.

**Surfaces** (:func:`surface_heights`). Where something standing on a support is read under
the support's label (books on a table read as "table", no instance of their own, so no column
is covered), the box top rises by the book's height. For an instance whose category has a top
surface (a table, a counter, a dresser: :func:`~clr3d_core.datagen.catalog.top_surface_categories`)
the height things rest on is therefore read apart from the box: the
``BoxConfig.surface_quantile`` quantile of its columns' tops, the height most of its columns
end at. The contact relations use it (``Instance.surface``); the box, and with it sizes and
distances, stays as above. On the lseg labels of 28 generated training and validation scenes,
the 0.75 quantile was within 5 cm of the ground-truth top for 73 of the 74 support instances
matched to an object, the box top for 30 (median error -1.1 cm against +6.1 cm). Used as the
box top itself, it turned 10 questions of those scenes right and 8 wrong, 6 of them size
comparisons; used for the contact relations only, 9 right and 1 wrong.

The defaults (2 cells, 3 voxels) were chosen on two generated rooms outside the evaluation
splits (true and recovered poses); see the module's tests for the cases it must keep.

**Strips under a hung object's label: measured, not kept** (twenty-second session). A picture's
or a mirror's fused label can run down a wall corner or a door frame beside it, one voxel wide,
so that its box reaches the floor: on the ``lseg`` decision scenes (``t_sr``, ``dec_single``,
``dec_multi``, train and val), 5 of the pictures, mirrors and clocks matched to the ground
truth have a box face more than 0.5 m out of the true box (a clock 1.68 m, a picture 1.1 m).
Reading the box of the categories that only hang on a wall (picture, mirror) from the slices
holding at least a fifth of the voxels of the fullest slice, along z and then along the wall,
changed one answer of 2,131, for the worse (``t_sr`` 528 -> 527, ``dec_single`` 552 -> 552,
``dec_multi`` 605 -> 605: "the leftmost object" became a picture); with books and clocks too it
lost three and gained one (a clock standing on a nightstand no longer stood on it). Questions
seldom turn on a picture's lower edge.

Conventions: world frame, metres, z up; voxel centres on a lattice of spacing ``voxel_size``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..options import option


@dataclass(frozen=True)
class BoxConfig:
    """How the top face of an instance box is read (see the module docstring)."""

    contact_cells: int = option(
        2, "Neighbourhood (in lattice cells, Chebyshev distance) in which a higher-standing "
           "instance's column can touch a column's top; 0: the same column only.")
    contact_band_voxels: float = option(
        3.0, "Another instance's column touches a column's top when it starts at most this "
             "many voxels above that top (and ends no lower than one voxel below it).")
    trim_top: bool = option(True, "Read the top face from uncovered columns; False: plain voxel "
                                  "extent on every face.")
    surface_quantile: float = option(
        0.75, "The surface of an instance with a top surface (a table, a counter) is this "
              "quantile of its columns' tops: the height most of them end at, not what rises "
              "above it under its label.")

    def __post_init__(self) -> None:
        if self.contact_cells < 0 or self.contact_band_voxels < 0:
            raise InputError("BoxConfig.contact_cells and contact_band_voxels must be >= 0")
        if not 0 < self.surface_quantile <= 1:
            raise InputError(f"BoxConfig.surface_quantile must be in (0, 1], got "
                             f"{self.surface_quantile}")


def instance_arrays(points, node_instance, what: str) -> tuple[np.ndarray, np.ndarray]:
    """``points`` as (M, 3) float64 and ``node_instance`` as (M,) int64; an
    :class:`InputError` naming ``what`` needs them when the shapes disagree."""
    points = np.asarray(points, np.float64)
    node_instance = np.asarray(node_instance, np.int64)
    if points.ndim != 2 or points.shape[1] != 3 or node_instance.shape != (len(points),):
        raise InputError(f"{what} need (M, 3) points and (M,) instance ids, got "
                         f"{points.shape} and {node_instance.shape}")
    return points, node_instance


def instance_boxes(points: np.ndarray, node_instance: np.ndarray, voxel_size: float,
                   cfg: BoxConfig | None = None
                   ) -> dict[int, tuple[tuple[float, float, float], tuple[float, float, float]]]:
    """The box ``(min xyz, max xyz)`` of every instance id in ``node_instance``.

    Parameters
    ----------
    points : (M, 3) float64 voxel centres, world frame, metres.
    node_instance : (M,) int64 instance id per voxel (-1: no instance).
    voxel_size : the lattice spacing, metres.
    cfg : the contact rule of the top face (defaults of :class:`BoxConfig`).

    Returns
    -------
    instance id -> ((3,) min corner, (3,) max corner), world frame, metres. The faces are the
    extent of the instance's voxel centres, except the top (see the module docstring).
    """
    cfg = cfg or BoxConfig()
    points, node_instance = instance_arrays(points, node_instance, "instance boxes")
    if not voxel_size > 0:
        raise InputError(f"voxel size must be > 0, got {voxel_size}")
    keep = node_instance >= 0
    pts, inst = points[keep], node_instance[keep]
    if not len(pts):
        return {}
    ids, first = np.unique(inst, return_inverse=True)
    lo = np.full((len(ids), 3), np.inf)
    hi = np.full((len(ids), 3), -np.inf)
    np.minimum.at(lo, first, pts)
    np.maximum.at(hi, first, pts)
    if cfg.trim_top:
        hi[:, 2] = _uncovered_tops(pts, first, lo[:, 2], voxel_size, cfg, hi[:, 2])
    return {int(k): (tuple(map(float, lo[j])), tuple(map(float, hi[j])))
            for j, k in enumerate(ids)}


def surface_heights(points: np.ndarray, node_instance: np.ndarray, voxel_size: float,
                    ids, cfg: BoxConfig | None = None) -> dict[int, float]:
    """The surface height, metres (world z), of each instance in ``ids``: the
    ``cfg.surface_quantile`` quantile of the tops of its xy columns (cells of the lattice).

    points : (M, 3) float64 voxel centres; node_instance : (M,) int64 instance id per voxel.
    """
    from ..segment.prior import column_heights

    cfg = cfg or BoxConfig()
    points, node_instance = np.asarray(points), np.asarray(node_instance)
    out = {}
    for k in ids:
        pts = points[node_instance == k]
        if len(pts):
            out[int(k)] = float(np.quantile(column_heights(pts, voxel_size)[3],
                                            cfg.surface_quantile))
    return out


def _uncovered_tops(pts: np.ndarray, inst: np.ndarray, base: np.ndarray, voxel_size: float,
                    cfg: BoxConfig, fallback: np.ndarray) -> np.ndarray:
    """(n,) top of each instance over its uncovered columns (``fallback`` where none).

    inst : (m,) instance index 0..n-1 of each point; base : (n,) lowest z of each instance.
    """
    cell = np.rint((pts[:, :2] - pts[:, :2].min(axis=0)) / voxel_size).astype(np.int64)
    width = int(cell[:, 1].max()) + 2 * cfg.contact_cells + 3
    cell += cfg.contact_cells + 1  # keep shifted cells non-negative
    # one column = (instance, cell): its lowest and highest voxel
    key = inst * (width * (int(cell[:, 0].max()) + cfg.contact_cells + 3)) \
        + cell[:, 0] * width + cell[:, 1]
    col_key, col = np.unique(key, return_inverse=True)
    zmin = np.full(len(col_key), np.inf)
    zmax = np.full(len(col_key), -np.inf)
    np.minimum.at(zmin, col, pts[:, 2])
    np.maximum.at(zmax, col, pts[:, 2])
    col_inst = np.zeros(len(col_key), np.int64)
    col_inst[col] = inst
    col_cell = np.zeros(len(col_key), np.int64)
    col_cell[col] = cell[:, 0] * width + cell[:, 1]
    # the columns sorted by cell, to find every column in a given cell
    order = np.argsort(col_cell, kind="stable")
    cells_sorted = col_cell[order]
    covered = np.zeros(len(col_key), bool)
    band = cfg.contact_band_voxels * voxel_size
    eps = 1e-3 * voxel_size  # centres read back from float32 caches are off by ~1e-8 m
    r = cfg.contact_cells
    for dx in range(-r, r + 1):
        for dy in range(-r, r + 1):
            target = col_cell + dx * width + dy
            start = np.searchsorted(cells_sorted, target, side="left")
            stop = np.searchsorted(cells_sorted, target, side="right")
            for j in range(int((stop - start).max(initial=0))):
                has = start + j < stop
                q = np.flatnonzero(has & ~covered)
                other = order[start[q] + j]
                touch = ((col_inst[other] != col_inst[q])
                         & (base[col_inst[other]] > base[col_inst[q]] + eps)
                         & (zmax[other] >= zmax[q] - voxel_size - eps)
                         & (zmin[other] <= zmax[q] + band + eps))
                covered[q[touch]] = True
    tops = np.full(len(base), -np.inf)
    free = ~covered
    np.maximum.at(tops, col_inst[free], zmax[free])
    return np.where(np.isfinite(tops), tops, fallback)
