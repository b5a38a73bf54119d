"""GET_ROOM_INSTANCE: a floor-plan partition of the free floor into rooms, from walls and floor.

On an xy raster of ``cfg.cell_size`` cells (:class:`~clr3d_core.segment.structures.FloorPlan`):

1. **Walls**: cells holding a wall voxel (``cfg.wall_labels``) between ``cfg.wall_band``
   metres above the floor — the lintel above a doorway is outside the band, so a doorway is a
   gap; gaps up to ``cfg.wall_gap`` wide (the unseen inside of a wall) are closed. A door
   voxel (``cfg.door_labels``) in the band blocks its cell only beneath a wall voxel above the
   band: a closed door under its lintel does, a door leaf standing open into a room does not
   (it would fence off a corner of the room).
2. **Free floor**: cells with a floor voxel, a voxel of another label less than
   ``cfg.floor_height`` above the floor (a rug, the feet of furniture) or a ceiling voxel above
   the wall band (a room the cameras only looked into through its doorway shows its ceiling
   and walls, and hardly any floor past the furniture), with holes filled
   (floor hidden under furniture, or unseen near the cameras) where walls and floor enclose
   them up to openings of ``cfg.seal_gap`` and at least ``cfg.hole_floor_fraction`` of a hole's
   rim is floor (an outdoor notch between two wings is rimmed by walls), minus the wall cells.
3. **Markers**: free floor eroded by a disc of radius ``cfg.door_width / 2`` plus one cell. No
   doorway survives the erosion, so each remaining connected component lies in one room; an
   opening wider than that (an open-plan space) keeps its two sides one room. Components under
   ``cfg.min_room_area / 4`` are dropped.
4. **Growing back**: a watershed of the negated distance to the walls, from the markers, over the
   free floor — borders fall at the narrowest places, the doorways. Free components that no
   marker reached but that have at least ``cfg.min_room_area`` become rooms of their own.
5. Rooms below ``cfg.min_room_area`` are dropped; the rest grow ``cfg.room_expand`` into the wall
   cells around them (the ground-truth outlines run along the walls' centre lines), and their
   outline is traced as a counter-clockwise polygon.

Instances are assigned to the room that holds most of their nodes' xy cells, else the nearest.
"""

from __future__ import annotations

import logging

import numpy as np

from .config import SegmentConfig
from .structures import FloorPlan, Instance, Room, VoxelLabels

log = logging.getLogger(__name__)


def _disk(radius_cells: float) -> np.ndarray:
    r = int(np.ceil(radius_cells))
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    return x * x + y * y <= radius_cells * radius_cells + 1e-9


def _enclosed(solid: np.ndarray, radius_cells: float) -> np.ndarray:
    """``solid`` with its holes filled, a hole being empty space that cannot reach the raster's
    border through openings narrower than ``2 * radius_cells``."""
    from scipy import ndimage

    empty = ~solid
    disk = _disk(radius_cells)
    core, _ = ndimage.label(ndimage.binary_erosion(empty, disk, border_value=1))
    border = np.unique(np.r_[core[0], core[-1], core[:, 0], core[:, -1]])
    outside = ndimage.binary_dilation(np.isin(core, border[border > 0]), disk) & empty
    return ~outside


def _floor_holes(holes: np.ndarray, floor: np.ndarray, min_fraction: float) -> np.ndarray:
    """The components of ``holes`` whose one-cell rim is at least ``min_fraction`` floor
    (unseen floor inside a room; an outdoor notch between two wings is rimmed by walls)."""
    from scipy import ndimage

    lab, n = ndimage.label(holes)
    keep = np.zeros(n + 1, bool)
    for k, sl in enumerate(ndimage.find_objects(lab), start=1):
        sl = tuple(slice(max(s.start - 1, 0), s.stop + 1) for s in sl)
        hole = lab[sl] == k
        rim = ndimage.binary_dilation(hole, np.ones((3, 3), bool)) & ~hole
        keep[k] = rim.any() and (rim & floor[sl]).sum() >= min_fraction * rim.sum()
    return keep[lab]


def _nodes_of(voxels: VoxelLabels, names: tuple[str, ...]) -> np.ndarray:
    idx = [voxels.label_index(n) for n in names]
    return np.isin(voxels.labels, [i for i in idx if i >= 0])


def _floor_nodes(voxels: VoxelLabels, cfg: SegmentConfig) -> tuple[np.ndarray, float | None]:
    """(M,) bool: the nodes labelled with one of ``cfg.floor_labels``, and their median z
    (None when there is none)."""
    sel = _nodes_of(voxels, cfg.floor_labels)
    return sel, (float(np.median(voxels.points[sel, 2])) if sel.any() else None)


def floor_level(voxels: VoxelLabels, cfg: SegmentConfig) -> float | None:
    """Height of the floor, metres (world z): the median z of the nodes labelled with one of
    ``cfg.floor_labels``; None when there is none."""
    return _floor_nodes(voxels, cfg)[1]


def _raster(points: np.ndarray, origin: np.ndarray, cell: float, shape) -> np.ndarray:
    mask = np.zeros(shape, bool)
    ij = np.rint((points[:, :2] - origin) / cell).astype(np.int64)
    ok = ((ij >= 0) & (ij < np.asarray(shape))).all(1)
    mask[ij[ok, 0], ij[ok, 1]] = True
    return mask


def _barriers(voxels: VoxelLabels, cfg: SegmentConfig, floor_z: float, origin: np.ndarray,
              cell: float, shape) -> np.ndarray:
    """(shape) bool raster of the cells a wall node in the wall band blocks, and those a door
    node in the band blocks beneath a wall node above the band (``cfg.door_labels``)."""
    from scipy import ndimage

    z = voxels.points[:, 2] - floor_z
    in_band = (z >= cfg.wall_band[0]) & (z <= cfg.wall_band[1])
    wall = _nodes_of(voxels, cfg.wall_labels)
    walls = _raster(voxels.points[wall & in_band], origin, cell, shape)
    door = _nodes_of(voxels, cfg.door_labels) & in_band
    if door.any():
        lintel = _raster(voxels.points[wall & (z > cfg.wall_band[1])], origin, cell, shape)
        lintel = ndimage.binary_dilation(lintel, _disk(cfg.wall_gap / cell))
        walls |= _raster(voxels.points[door], origin, cell, shape) & lintel
    return walls


def floor_plan(voxels: VoxelLabels, cfg: SegmentConfig | None = None) -> FloorPlan | None:
    """The room raster of the scene, or None when no floor voxel is labelled."""
    from scipy import ndimage
    from skimage.segmentation import expand_labels, watershed

    cfg = SegmentConfig() if cfg is None else cfg
    floor_sel, floor_z = _floor_nodes(voxels, cfg)
    if floor_z is None:
        return None
    cell = float(cfg.cell_size or voxels.voxel_size)
    floor_pts = voxels.points[floor_sel]
    pad = int(np.ceil((cfg.room_expand + cfg.wall_gap + cfg.seal_gap) / cell)) + 3
    lo = voxels.points[:, :2].min(0) - pad * cell
    shape = tuple(int(s) for s in np.ceil((voxels.points[:, :2].max(0) + pad * cell - lo)
                                          / cell).astype(int) + 1)
    walls = _barriers(voxels, cfg, floor_z, lo, cell, shape)
    walls = ndimage.binary_closing(walls, _disk(cfg.wall_gap / cell / 2 + 0.5))
    barrier = _nodes_of(voxels, cfg.wall_labels) | _nodes_of(voxels, cfg.door_labels)
    low = ~floor_sel & ~barrier & (voxels.labels >= 0) & \
        (voxels.points[:, 2] <= floor_z + cfg.floor_height)
    ceiling_pts = voxels.points[_nodes_of(voxels, cfg.ceiling_labels)]
    ceiling_pts = ceiling_pts[ceiling_pts[:, 2] > floor_z + cfg.wall_band[1]]
    floor = _raster(floor_pts, lo, cell, shape) | _raster(voxels.points[low], lo, cell, shape) \
        | _raster(ceiling_pts, lo, cell, shape)
    floor = ndimage.binary_closing(floor, np.ones((3, 3), bool))
    holes = _enclosed(floor | walls, cfg.seal_gap / 2 / cell) & ~(floor | walls)
    free = (floor | _floor_holes(holes, floor & ~walls, cfg.hole_floor_fraction)) & ~walls
    free = ndimage.binary_opening(free, np.ones((2, 2), bool))
    cell_area = cell * cell
    markers, n = ndimage.label(ndimage.binary_erosion(free, _disk(cfg.door_width / 2 / cell + 1)))
    if n:
        sizes = np.bincount(markers.ravel(), minlength=n + 1) * cell_area
        small = sizes < cfg.min_room_area / 4
        small[0] = False
        markers[small[markers]] = 0
    dist = ndimage.distance_transform_edt(free)
    rooms = watershed(-dist, markers, mask=free) if markers.any() else np.zeros(shape, np.int64)
    orphans, n_orphans = ndimage.label(free & (rooms == 0))
    next_id = int(rooms.max()) + 1
    for o in range(1, n_orphans + 1):
        sel = orphans == o
        if sel.sum() * cell_area >= cfg.min_room_area:
            rooms[sel] = next_id
            next_id += 1
    ids, counts = np.unique(rooms[rooms > 0], return_counts=True)
    for i, c in zip(ids, counts):
        if c * cell_area < cfg.min_room_area:
            rooms[rooms == i] = 0
    rooms = expand_labels(rooms, distance=cfg.room_expand / cell)
    relabel = np.full(int(rooms.max()) + 1, -1, np.int32)
    kept = [int(i) for i in np.unique(rooms) if i > 0]
    relabel[kept] = np.arange(len(kept), dtype=np.int32)
    log.info("floor plan: %d rooms on a %dx%d raster of %.3f m cells", len(kept), *shape, cell)
    return FloorPlan((float(lo[0]), float(lo[1])), cell, relabel[rooms], walls)


def _outline(mask: np.ndarray, origin: np.ndarray, cell: float) -> np.ndarray:
    """(n, 2) world xy counter-clockwise outline of the largest blob of a cell mask."""
    from skimage.measure import approximate_polygon, find_contours

    contours = find_contours(np.pad(mask, 1).astype(np.float32), 0.5)
    if not contours:
        return np.zeros((0, 2))
    c = max(contours, key=len) - 1.0
    c = approximate_polygon(c, tolerance=0.75)
    xy = origin + c * cell
    if len(xy) > 1 and np.allclose(xy[0], xy[-1]):
        xy = xy[:-1]
    x, y = xy[:, 0], xy[:, 1]
    if 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) < 0:
        xy = xy[::-1]
    return xy


def assign_rooms(plan: FloorPlan, voxels: VoxelLabels, instances: list[Instance]
                 ) -> list[Instance]:
    """Instances with ``room`` set: the room holding most of their nodes, else the nearest."""
    from dataclasses import replace

    from scipy import ndimage

    if not (plan.rooms >= 0).any():
        return list(instances)
    _, (ni, nj) = ndimage.distance_transform_edt(plan.rooms < 0, return_indices=True)
    out = []
    for inst in instances:
        ij = plan.cell_of(voxels.points[inst.nodes])
        r = plan.rooms[ij[:, 0], ij[:, 1]]
        r = r[r >= 0]
        if len(r):
            room = int(np.bincount(r).argmax())
        else:
            c = plan.cell_of(inst.center[None])[0]
            room = int(plan.rooms[ni[c[0], c[1]], nj[c[0], c[1]]])
        out.append(replace(inst, room=room))
    return out


def rooms_from_plan(plan: FloorPlan, instances: list[Instance]) -> list[Room]:
    """The :class:`Room` list of a floor plan, with the ids of the instances assigned to it."""
    origin = np.asarray(plan.origin)
    rooms = []
    for rid in range(int(plan.rooms.max(initial=-1)) + 1):
        mask = plan.rooms == rid
        rooms.append(Room(rid, _outline(mask, origin, plan.cell_size),
                          float(mask.sum()) * plan.cell_size ** 2,
                          tuple(i.id for i in instances if i.room == rid)))
    return rooms
