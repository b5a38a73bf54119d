"""Placement primitives: object sources, oriented footprints, and one room's placement state.

World frame: metres, z up, floor at z = 0. Objects come from an :class:`ObjectSource` in their
local frame (front towards -y, see :mod:`clr3d_core.datagen.structures`) and are placed by a
rotation about z by a multiple of 90 degrees (a *quarter* q: angle q * pi / 2) and a translation,
so world boxes stay tight.

:class:`RoomPlacer` holds what one room needs while it is furnished: its inner floor polygon
(inside the walls), the wall edges along it with their door and window intervals, the zones kept
clear in front of doorways, the footprints of the floor objects placed so far, and a 5 cm raster
of the floor used to check that enough floor stays free and that the walkable floor (free floor
shrunk by the agent radius) stays one region reaching every doorway. The furniture rules that use
it live in :mod:`clr3d_core.datagen.furnish`.
"""


from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..scene.structures import GroundTruth
from .architecture import door_leaf_bounds
from .config import HouseConfig
from .floorplan import FloorPlan, points_in_polygon
from .structures import ObjectModel, PartMesh, Surface

log = logging.getLogger(__name__)

_RASTER_M = 0.05            # walkability raster cell
_TOUCH_TOL_M = 1e-4         # footprints may touch (overlap up to this)
_FLAT_M = 0.03              # objects lower than this (rugs) are not floor obstacles
_POCKET_M2 = 0.3            # walkable pockets smaller than this are ignored

ALIASES: dict[str, tuple[str, ...]] = {
    "tv stand": ("tv stand", "tv_stand", "tv cabinet", "media console"),
    "nightstand": ("nightstand", "night stand", "bedside table"),
    "tv": ("tv", "television"),
    "refrigerator": ("refrigerator", "fridge"),
    "bookshelf": ("bookshelf", "bookcase", "shelf"),
    "picture": ("picture", "painting", "frame"),
    "plant": ("plant", "potted plant"),
    "counter": ("counter", "kitchen counter"),
    "wardrobe": ("wardrobe", "closet"),
    "armchair": ("armchair", "arm chair"),
    "lamp": ("lamp", "table lamp"),
    "floor lamp": ("floor lamp",),
    "bathtub": ("bathtub", "bath tub", "tub"),
    "monitor": ("monitor", "computer monitor", "screen"),
}
"""Label the placement rules use -> labels a source may call it (first available wins)."""


@dataclass(frozen=True)
class ObjectSource:
    """Where placement gets objects from.

    labels : the labels ``build`` can make.
    build : ``build(label, rng, placement) -> ObjectModel`` in the local object frame;
        ``placement`` is "floor", "wall", "surface", "bed" or None (the label's usual form).
    placements : label -> placements it supports (the first is the usual one); a label missing
        here supports only its usual form.
    mount_height : label -> height (metres) of the centre of a wall-hung object.
    """

    labels: tuple[str, ...]
    build: Callable[[str, np.random.Generator, str | None], ObjectModel]
    placements: dict[str, tuple[str, ...]] = field(default_factory=dict)
    mount_height: dict[str, float] = field(default_factory=dict)

    def resolve(self, name: str) -> str | None:
        """The source's label for the rule label ``name``, or None if it has none."""
        for cand in ALIASES.get(name, (name,)):
            for form in (cand, cand.replace(" ", "_"), cand.replace(" ", "")):
                if form in self.labels:
                    return form
        return None

    def supports(self, label: str, placement: str | None) -> bool:
        """Whether ``label`` can be built for ``placement`` (None: its usual form)."""
        return placement is None or label not in self.placements or \
            placement in self.placements[label]


def catalog_source() -> ObjectSource:
    """The object catalog (:mod:`clr3d_core.datagen.catalog`) as an :class:`ObjectSource`."""
    from . import catalog

    labels = tuple(catalog.CATEGORIES)
    return ObjectSource(
        labels,
        lambda label, rng, placement=None: catalog.build_object(label, rng, placement),
        {k: tuple(v.placements) for k, v in catalog.CATEGORIES.items()},
        {k: float(v.mount_height) for k, v in catalog.CATEGORIES.items()
         if v.mount_height is not None})


# ------------------------------------------------------------------------------ footprints

@dataclass(frozen=True)
class Footprint:
    """An oriented rectangle on the floor: ``center`` (2,) world xy, ``half`` (2,) half extents
    along its own axes, rotated by ``angle`` radians about z."""

    center: np.ndarray
    half: np.ndarray
    angle: float

    def axes(self) -> np.ndarray:
        """(2, 2) rows are the rectangle's unit axes in world xy."""
        c, s = np.cos(self.angle), np.sin(self.angle)
        return np.array([[c, s], [-s, c]])

    def corners(self) -> np.ndarray:
        """(4, 2) world xy corners, CCW."""
        ax = self.axes()
        signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64)
        return self.center + (signs * self.half) @ ax

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(2,) min and (2,) max world xy corner."""
        c = self.corners()
        return c.min(axis=0), c.max(axis=0)

    def overlaps(self, other: "Footprint", tol: float = _TOUCH_TOL_M) -> bool:
        """Whether the interiors overlap by more than ``tol`` (separating-axis test)."""
        a, b = self.corners(), other.corners()
        for axis in (*self.axes(), *other.axes()):
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() + tol or pb.max() <= pa.min() + tol:
                return False
        return True


def quarter_facing(inward: np.ndarray) -> int:
    """Quarter turn q that makes an object's front (-y) point along ``inward`` (2,)."""
    angle = np.arctan2(inward[0], -inward[1])
    return int(round(angle / (np.pi / 2))) % 4


def quarter_rotation(q: int) -> np.ndarray:
    """(2, 2) exact rotation by q quarter turns."""
    c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][q % 4]
    return np.array([[c, -s], [s, c]], dtype=np.float64)


@dataclass
class PlacedObject:
    """One placed object; ``support`` and ``inside`` index the list of placed objects.

    mesh : world-frame mesh. position : (3,) world translation of the local origin.
    footprint : floor footprint for floor objects that block walking, else None.
    """

    label: str
    room: int
    model: ObjectModel
    quarter: int
    position: np.ndarray
    mesh: PartMesh
    support: int | None = None
    inside: int | None = None
    footprint: Footprint | None = None
    small: list[Footprint] = field(default_factory=list)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(3,) min and (3,) max world corner of the placed mesh."""
        return self.mesh.bounds()

    def world_surfaces(self) -> list[tuple[Surface, np.ndarray, np.ndarray, float]]:
        """Each surface as (surface, lo (2,), hi (2,) world xy, world z)."""
        out = []
        R = quarter_rotation(self.quarter)
        for s in self.model.surfaces:
            c = np.array([[s.x_min, s.y_min], [s.x_max, s.y_max]]) @ R.T + self.position[:2]
            out.append((s, c.min(axis=0), c.max(axis=0), float(self.position[2] + s.z)))
        return out


def make_placed(label: str, room: int, model: ObjectModel, q: int, pos) -> PlacedObject:
    """``model`` turned by ``q`` quarter turns about z and moved to ``pos`` (3,) world.

    Vertices are rounded to 1 nm so that quarter turns are exact (no 1e-17 residues). Objects at
    least 3 cm high get a floor footprint: the xy bounds of the placed mesh.
    """
    pos = np.asarray(pos, dtype=np.float64)
    mesh = model.mesh.transformed(q * np.pi / 2, pos)
    mesh = PartMesh(np.round(mesh.vertices, 9), mesh.faces, mesh.colors)
    fp = None
    if model.size[2] >= _FLAT_M:
        lo, hi = mesh.bounds()
        fp = Footprint((lo[:2] + hi[:2]) / 2, (hi[:2] - lo[:2]) / 2, 0.0)
    return PlacedObject(label, room, model, q, pos, mesh, footprint=fp)


# ------------------------------------------------------------------------------ the room

class RoomPlacer:
    """Placement state of one room (its floor, keep-out zones, obstacles, raster)."""

    def __init__(self, plan: FloorPlan, index: int, cfg: HouseConfig, source: ObjectSource,
                 rng: np.random.Generator, placed: list[PlacedObject]):
        self.plan, self.index, self.cfg, self.source, self.rng = plan, index, cfg, source, rng
        self.placed = placed
        self.poly = plan.rooms[index].inner_polygon
        self.type = plan.rooms[index].type
        n = len(self.poly)
        self.edges = []
        for k in range(n):
            p0, p1 = self.poly[k], self.poly[(k + 1) % n]
            d = (p1 - p0) / np.linalg.norm(p1 - p0)
            self.edges.append((p0, d, np.array([-d[1], d[0]]), float(np.linalg.norm(p1 - p0))))
        half = plan.wall_thickness / 2
        self.keepout: list[Footprint] = []
        self.anchors: list[np.ndarray] = []
        self.blocked: list[list[tuple[float, float, float, float]]] = [[] for _ in self.edges]
        for op in (*plan.doors, *plan.windows):
            if index not in op.rooms:
                continue
            for k, (p0, d, nrm, length) in enumerate(self.edges):
                line = p0 - half * nrm
                if max(abs(np.dot(op.start - line, nrm)), abs(np.dot(op.end - line, nrm))) > 1e-6:
                    continue
                t0, t1 = sorted((float(np.dot(op.start - p0, d)), float(np.dot(op.end - p0, d))))
                if t1 <= 0 or t0 >= length:
                    continue
                self.blocked[k].append((t0 - 0.1, t1 + 0.1, op.z0 - 0.05, op.z1 + 0.05))
                if op.kind == "door":
                    depth = cfg.door_clearance_m
                    c = p0 + d * (t0 + t1) / 2 + nrm * depth / 2
                    self.keepout.append(Footprint(c, np.array([(t1 - t0) / 2 + 0.15, depth / 2]),
                                                  float(np.arctan2(d[1], d[0]))))
                    self.anchors.append(p0 + d * (t0 + t1) / 2 + nrm * (cfg.agent_radius_m + 0.1))
        lo, hi = self.poly.min(axis=0), self.poly.max(axis=0)
        self.origin = lo
        self.shape = tuple(np.ceil((hi - lo) / _RASTER_M).astype(int) + 1)   # (nx, ny)
        gx, gy = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        centres = lo + (np.stack([gx.ravel(), gy.ravel()], 1) + 0.5) * _RASTER_M
        self.inside = points_in_polygon(centres, self.poly).reshape(self.shape)
        self.occupied = np.zeros(self.shape, dtype=bool)
        self.obstacles: list[Footprint] = []
        for op in plan.doors:               # open door leaves standing in this room
            if op.swing_room == index:
                lo, hi = door_leaf_bounds(plan, op)
                self.obstacles.append(Footprint((lo + hi) / 2, (hi - lo) / 2, 0.0))
        self.occupied = self._raster(self.obstacles)

    # -- geometry checks
    def inside_floor(self, fp: Footprint) -> bool:
        """Whether the axis-aligned bounds of ``fp`` lie on this room's inner floor."""
        lo, hi = fp.bounds()
        if not points_in_polygon(np.array([(lo + hi) / 2]), self.poly)[0]:
            return False
        if (lo < self.poly.min(axis=0) - 1e-9).any() or (hi > self.poly.max(axis=0) + 1e-9).any():
            return False
        n = len(self.poly)
        for k in range(n):
            a, b = self.poly[k], self.poly[(k + 1) % n]
            if abs(a[1] - b[1]) < 1e-9:          # horizontal edge y = a[1]
                x0, x1 = sorted((a[0], b[0]))
                if lo[1] + 1e-9 < a[1] < hi[1] - 1e-9 and max(x0, lo[0]) < min(x1, hi[0]) - 1e-9:
                    return False
            else:
                y0, y1 = sorted((a[1], b[1]))
                if lo[0] + 1e-9 < a[0] < hi[0] - 1e-9 and max(y0, lo[1]) < min(y1, hi[1]) - 1e-9:
                    return False
        return True

    def fits(self, fp: Footprint, extra: list[Footprint] = (), clearance: float = 0.0) -> bool:
        """Inside the floor, clear of door zones and of every obstacle (touching is allowed);
        at least ``clearance`` metres from the obstacles placed before (not from ``extra``)."""
        if not self.inside_floor(fp):
            return False
        grown = Footprint(fp.center, fp.half + clearance, fp.angle) if clearance else fp
        return not any(fp.overlaps(o) for o in (*self.keepout, *extra)) and \
            not any(grown.overlaps(o) for o in self.obstacles)

    def _raster(self, fps: list[Footprint]) -> np.ndarray:
        occ = self.occupied.copy()
        for fp in fps:
            lo, hi = fp.bounds()
            i0, j0 = np.floor((lo - self.origin) / _RASTER_M + 1e-6).astype(int)
            i1, j1 = np.ceil((hi - self.origin) / _RASTER_M - 1e-6).astype(int)
            occ[max(i0, 0):max(i1, 0), max(j0, 0):max(j1, 0)] = True
        return occ

    def walkable_with(self, fps: list[Footprint]) -> bool:
        """Whether adding obstacles ``fps`` keeps enough free floor and one walkable region
        that reaches every doorway."""
        from scipy import ndimage

        occ = self._raster(fps)
        free = self.inside & ~occ
        if free.sum() < self.cfg.min_free_fraction * self.inside.sum():
            return False
        clearance = ndimage.distance_transform_edt(free) * _RASTER_M
        walk = clearance > self.cfg.agent_radius_m
        labels, n = ndimage.label(walk)
        if n == 0:
            return False
        sizes = np.bincount(labels.ravel())[1:] * _RASTER_M ** 2
        if int((sizes >= _POCKET_M2).sum()) > 1:
            return False
        main = int(np.argmax(sizes)) + 1
        for a in self.anchors:
            i, j = np.floor((a - self.origin) / _RASTER_M).astype(int)
            win = labels[max(i - 3, 0):i + 4, max(j - 3, 0):j + 4]
            if not (win == main).any():
                return False
        return True

    def free_fraction(self) -> float:
        return float((self.inside & ~self.occupied).sum() / max(self.inside.sum(), 1))

    def commit(self, items: list[PlacedObject]) -> list[int]:
        """Append ``items`` to the placed list; returns their indices."""
        out = []
        for it in items:
            self.placed.append(it)
            out.append(len(self.placed) - 1)
            if it.footprint is not None:
                self.obstacles.append(it.footprint)
        self.occupied = self._raster([it.footprint for it in items if it.footprint is not None])
        return out

    def try_group(self, items: list[PlacedObject], flat_ok: bool = True,
                  clearance: float = 0.0) -> list[int] | None:
        """Commit ``items`` if each fits (``clearance`` metres from earlier obstacles) and the
        room stays walkable; else None."""
        fps: list[Footprint] = []
        for it in items:
            if it.footprint is None:
                if not flat_ok:
                    return None
                lo, hi = it.bounds()
                probe = Footprint((lo[:2] + hi[:2]) / 2, (hi[:2] - lo[:2]) / 2, 0.0)
                if not self.inside_floor(probe) or any(probe.overlaps(k) for k in self.keepout):
                    return None
                continue
            if not self.fits(it.footprint, fps, clearance):
                return None
            fps.append(it.footprint)
        if fps and not self.walkable_with(fps):
            return None
        return self.commit(items)

    # -- object making
    def build(self, name: str, placement: str | None = "floor") -> tuple[str, ObjectModel] | None:
        """(label, model) of a new ``name`` made for ``placement``, or None if the source has
        none. The rule name "floor lamp" is the floor form of "lamp"."""
        if name == "floor lamp":
            name, placement = "lamp", "floor"
        label = self.source.resolve(name)
        if label is None:
            return None
        if not self.source.supports(label, placement):
            return None
        usual = self.source.placements.get(label, (placement,))[0]
        return label, self.source.build(label, self.rng, None if placement == usual else placement)

    def wall_spot(self, model: ObjectModel, k: int, t: float, gap: float = 0.01
                  ) -> tuple[int, np.ndarray]:
        """(quarter, (3,) position) putting ``model``'s back against edge ``k`` at ``t``."""
        p0, d, nrm, _ = self.edges[k]
        q = quarter_facing(nrm)
        c = p0 + d * t + nrm * (model.size[1] / 2 + gap)
        return q, np.array([c[0], c[1], 0.0])

    def edge_clear(self, k: int, t0: float, t1: float, z0: float, z1: float) -> bool:
        """Whether [t0, t1] x [z0, z1] on edge ``k`` avoids its door and window openings."""
        return not any(t0 < b1 and a1 < t1 and z0 < zb and za < z1
                       for a1, b1, za, zb in self.blocked[k])

    def random_wall_t(self, width: float, k: int | None = None) -> tuple[int, float] | None:
        lengths = np.array([e[3] for e in self.edges])
        ok = lengths >= width + 0.02
        if k is None:
            if not ok.any():
                return None
            w = np.where(ok, lengths, 0.0)
            k = int(self.rng.choice(len(lengths), p=w / w.sum()))
        elif not ok[k]:
            return None
        return k, float(self.rng.uniform(width / 2 + 0.01, lengths[k] - width / 2 - 0.01))

    def place_against_wall(self, name: str, attempts: int = 80, k: int | None = None,
                           t: float | None = None) -> tuple[int, PlacedObject] | None:
        """Build ``name`` and put it with its back to a wall; returns (index, object)."""
        got = self.build(name)
        if got is None:
            return None
        label, model = got
        for _ in range(attempts if t is None else 1):
            spot = (k, t) if t is not None else self.random_wall_t(model.size[0], k)
            if spot is None or spot[0] is None:
                return None
            kk, tt = spot
            sill = self.cfg.window_sill_m
            if not self.edge_clear(kk, tt - model.size[0] / 2, tt + model.size[0] / 2, 0.0,
                                   model.size[2] if model.size[2] > sill - 0.05 else 0.0):
                continue
            q, pos = self.wall_spot(model, kk, tt)
            obj = make_placed(label, self.index, model, q, pos)
            got_idx = self.try_group([obj])
            if got_idx is not None:
                return got_idx[0], obj
        return None

    def free_spot(self, size_xy: np.ndarray, q: int, margin: float = 0.0) -> np.ndarray | None:
        """A random (2,) centre where a rectangle of ``size_xy`` at quarter ``q`` could stand."""
        lo, hi = self.poly.min(axis=0), self.poly.max(axis=0)
        half = np.abs(quarter_rotation(q) @ size_xy) / 2 + margin
        if (hi - lo <= 2 * half).any():
            return None
        return self.rng.uniform(lo + half, hi - half)

    # -- surfaces
    def put_on(self, base: int, name: str, kinds: tuple[str, ...] = ("top", "shelf"),
               q: int | None = None, attempts: int = 12, prefer: str = "any") -> int | None:
        """Put a small object ``name`` on a surface of placed object ``base``; returns its index.

        prefer : "any" (random spot) or "back" (against the back edge, for tvs and monitors).
        """
        host = self.placed[base]
        surfaces = [s for s in host.world_surfaces() if s[0].kind in kinds]
        if not surfaces:
            return None
        got = self.build(name, "surface")
        if got is None:
            return None
        label, model = got
        for attempt in range(attempts):
            if attempt and attempt % 4 == 0:        # maybe a smaller one fits
                label, model = self.build(name, "surface")
            s, lo, hi, z = surfaces[int(self.rng.integers(len(surfaces)))]
            if model.size[2] > s.height - 0.01:
                continue
            qq = host.quarter if q is None else q
            half = np.abs(quarter_rotation(qq) @ model.size[:2]) / 2
            if (hi - lo < 2 * half + 1e-6).any():
                continue
            if prefer == "back":
                back = quarter_rotation(host.quarter) @ np.array([0.0, 1.0])
                c = (lo + hi) / 2 + back * (np.abs(back) @ ((hi - lo) / 2 - half) - 0.01)
            else:
                c = self.rng.uniform(lo + half, hi - half)
            fp = Footprint(c, np.asarray(model.size[:2], float) / 2, qq * np.pi / 2)
            if any(fp.overlaps(o) for o in host.small):
                continue
            obj = make_placed(label, self.index, model, qq, (c[0], c[1], z))
            obj.footprint = None
            obj.support = base
            obj.inside = base if s.kind == "shelf" else None
            host.small.append(fp)
            self.placed.append(obj)
            return len(self.placed) - 1
        return None

    def hang(self, name: str, z_center: tuple[float, float], attempts: int = 30) -> int | None:
        """Hang ``name`` (a picture, mirror, clock) on a wall, clear of openings and furniture.

        z_center : range of the height of its centre; the source's mount height (+-0.1 m)
        when it has one.
        """
        got = self.build(name, "wall")
        if got is None:
            return None
        label, model = got
        if label in self.source.mount_height:
            m = self.source.mount_height[label]
            z_center = (m - 0.1, m + 0.1)
        w, dz = model.size[0], model.size[2]
        for _ in range(attempts):
            spot = self.random_wall_t(w + 0.1)
            if spot is None:
                return None
            k, t = spot
            z0 = float(self.rng.uniform(*z_center)) - dz / 2
            z0 = max(0.3, min(z0, self.plan.wall_height - 0.1 - dz))
            if not self.edge_clear(k, t - w / 2, t + w / 2, z0, z0 + dz):
                continue
            q, pos = self.wall_spot(model, k, t, gap=0.005)
            obj = make_placed(label, self.index, model, q, (pos[0], pos[1], z0))
            obj.footprint = None
            lo, hi = obj.bounds()
            clash = False
            for other in self.placed:
                if other.room != self.index:
                    continue
                olo, ohi = other.bounds()
                if (lo < ohi + 0.02).all() and (olo < hi + 0.02).all():
                    clash = True
                    break
            if clash:
                continue
            self.placed.append(obj)
            return len(self.placed) - 1
        return None


def free_floor_fractions(gt: GroundTruth, flat_m: float = _FLAT_M) -> dict[int, float]:
    """Room id -> fraction of its floor polygon not covered by walls or floor objects.

    Computed from the ground truth alone (boxes of walls and of objects standing on the floor
    that are at least ``flat_m`` high) on a 5 cm raster, so any scene folder can be checked.
    """
    out = {}
    for room in gt.rooms:
        poly = np.asarray(room.floor_polygon, dtype=np.float64)
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        nx, ny = np.ceil((hi - lo) / _RASTER_M).astype(int)
        gx, gy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        centres = lo + (np.stack([gx.ravel(), gy.ravel()], 1) + 0.5) * _RASTER_M
        inside = points_in_polygon(centres, poly)
        covered = np.zeros(len(centres), dtype=bool)
        blockers = [s for s in gt.structures if s.label == "wall"]
        blockers += [o for o in gt.objects if o.support is None and o.box_max[2] - o.box_min[2]
                     >= flat_m and o.box_min[2] < room.floor_z + 0.05]
        for b in blockers:
            covered |= ((centres[:, 0] > b.box_min[0]) & (centres[:, 0] < b.box_max[0]) &
                        (centres[:, 1] > b.box_min[1]) & (centres[:, 1] < b.box_max[1]))
        out[room.id] = float((inside & ~covered).sum() / max(inside.sum(), 1))
    return out
