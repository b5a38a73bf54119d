"""Furniture placement: typical furniture of each room type, arranged by simple furniture logic.

World frame: metres, z up, floor at z = 0. The placement primitives (object sources, oriented
footprints, a room's free-floor and walkability checks) are in
:mod:`clr3d_core.datagen.placement`; this module holds the furniture rules.

Rules:

* Wall furniture (bed, sofa, dresser, bookshelf, tv stand, counters, refrigerator, ...) stands
  with its back against a wall, facing into the room; tall pieces keep clear of windows.
* Groups: nightstands beside the bed head, pillows touching each other on the bed, a rug under
  bed or coffee table, a coffee table in front of the sofa, a tv stand with a tv on the opposite
  wall facing the sofa, chairs around a table (facing it, often side by side touching) or in
  front of a desk, a run of counters touching each other with a refrigerator at its end.
* Small objects go on the ``top`` surfaces and into the ``shelf`` surfaces of furniture
  (``support`` = the furniture; ``inside`` too for shelves); pictures, mirrors and clocks hang on
  walls clear of doors, windows and furniture.
* Floor objects never overlap (oriented footprint test; touching is allowed) except rugs, which
  lie flat under others. Door zones stay clear, at least ``min_free_fraction`` of the floor stays
  free, and the walkable floor (free floor shrunk by the agent radius) stays one region that
  reaches every doorway: a group that would break this is not placed.
"""
from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from ..errors import SceneError
from .config import HouseConfig
from .floorplan import FloorPlan
from .placement import (Footprint, ObjectSource, PlacedObject, RoomPlacer, make_placed,
                        quarter_facing, quarter_rotation)

log = logging.getLogger(__name__)


# ------------------------------------------------------------------------------ groups

def _count(rng: np.random.Generator, lo: int, hi: int, density: float) -> int:
    """An integer in [lo, hi] scaled by ``density`` (at least ``lo``)."""
    n = int(rng.integers(lo, hi + 1))
    return max(lo, int(round(n * density)))


def _bed_group(room: RoomPlacer) -> None:
    got = room.place_against_wall("bed")
    if got is None:
        return
    bed_idx, bed = got
    rng = room.rng
    R = quarter_rotation(bed.quarter)
    side = R @ np.array([1.0, 0.0])
    back = R @ np.array([0.0, 1.0])
    sides = (-1.0, 1.0) if rng.random() < 0.6 else ((-1.0,) if rng.random() < 0.5 else (1.0,))
    for sign in sides:
        ns = room.build("nightstand")
        if ns is None:
            break
        label, model = ns
        gap = float(rng.choice([0.0, 0.02, 0.05]))
        c = bed.position[:2] + back * (bed.model.size[1] / 2 - model.size[1] / 2) \
            + side * sign * (bed.model.size[0] / 2 + gap + model.size[0] / 2)
        obj = make_placed(label, room.index, model, bed.quarter, (c[0], c[1], 0.0))
        got_ns = room.try_group([obj])
        if got_ns is not None and rng.random() < 0.7:
            room.put_on(got_ns[0], str(rng.choice(["lamp", "lamp", "clock", "book", "cup"])))
    _pillows(room, bed_idx, _count(rng, 0, 3, 1.0))
    if rng.random() < 0.5:
        _rug_under(room, bed, shift=-0.4)


def _pillows(room: RoomPlacer, host_idx: int, n: int) -> None:
    """``n`` pillows side by side, touching, along the back of the host's "bed" surface."""
    host = room.placed[host_idx]
    surf = [s for s in host.model.surfaces if s.kind == "bed"]
    if not surf or n == 0:
        return
    s = surf[0]
    models = []
    for _ in range(n):
        got = room.build("pillow", "bed")
        if got is None:
            return
        models.append(got)
    total = sum(m.size[0] for _, m in models)
    while models and total > s.x_max - s.x_min:
        total -= models.pop()[1].size[0]
    if not models:
        return
    R = quarter_rotation(host.quarter)
    x = (s.x_min + s.x_max) / 2 - total / 2
    for label, m in models:
        y = s.y_max - m.size[1] / 2
        if y - m.size[1] / 2 < s.y_min - 0.05:
            y = (s.y_min + s.y_max) / 2
        c = R @ np.array([x + m.size[0] / 2, y]) + host.position[:2]
        obj = make_placed(label, room.index, m, host.quarter, (c[0], c[1], host.position[2] + s.z))
        obj.footprint, obj.support = None, host_idx
        room.placed.append(obj)
        host.small.append(Footprint(c, m.size[:2] / 2, host.quarter * np.pi / 2))
        x += m.size[0]


def _rug_under(room: RoomPlacer, host: PlacedObject, shift: float = 0.0) -> None:
    got = room.build("rug")
    if got is None:
        return
    label, model = got
    c = host.position[:2] + quarter_rotation(host.quarter) @ np.array([0.0, shift])
    obj = make_placed(label, room.index, model, host.quarter, (c[0], c[1], 0.0))
    if obj.footprint is None:         # flat: it may lie under other objects
        room.try_group([obj])


def _sofa_group(room: RoomPlacer) -> None:
    got = room.place_against_wall("sofa")
    if got is None:
        return
    sofa_idx, sofa = got
    rng = room.rng
    _pillows(room, sofa_idx, _count(rng, 0, 3, 1.0))
    front = quarter_rotation(sofa.quarter) @ np.array([0.0, -1.0])
    ct = room.build("coffee table")
    if ct is not None:
        label, model = ct
        dist = sofa.model.size[1] / 2 + float(rng.uniform(0.35, 0.5)) + model.size[1] / 2
        c = sofa.position[:2] + front * dist
        obj = make_placed(label, room.index, model, sofa.quarter, (c[0], c[1], 0.0))
        got_ct = room.try_group([obj])
        if got_ct is not None:
            for _ in range(_count(rng, 0, 3, room.cfg.small_object_density)):
                room.put_on(got_ct[0], str(rng.choice(["book", "cup", "bowl", "vase", "laptop"])))
            if rng.random() < 0.6:
                _rug_under(room, obj)
    # the wall opposite the sofa, facing it
    for k, (p0, d, nrm, length) in enumerate(room.edges):
        if np.dot(nrm, front) > -0.99:
            continue
        if _tv_on_stand(room, k, float(np.dot(sofa.position[:2] - p0, d))):
            return


_TV_CLEARANCE_M = 0.8       # a tv on its stand reaches this much above the stand


def _tv_on_stand(room: RoomPlacer, k: int | None = None, t: float | None = None) -> bool:
    """A tv stand against wall ``k`` at ``t`` (random when None) with a tv on it facing the room."""
    stand = room.build("tv stand")
    if stand is None:
        return False
    label, model = stand
    for _ in range(1 if t is not None else 30):
        if t is None:
            spot = room.random_wall_t(model.size[0], k)
            if spot is None:
                return False
            kk, tt = spot
        else:
            kk = k
            tt = min(max(t, model.size[0] / 2 + 0.01), room.edges[k][3] - model.size[0] / 2 - 0.01)
        if not room.edge_clear(kk, tt - model.size[0] / 2, tt + model.size[0] / 2, 0.0,
                               model.size[2] + _TV_CLEARANCE_M):
            continue
        q, pos = room.wall_spot(model, kk, tt)
        got = room.try_group([make_placed(label, room.index, model, q, pos)])
        if got is not None:
            room.put_on(got[0], "tv", kinds=("top",), prefer="back")
            return True
    return False


_TABLE_CLEARANCE_M = 0.35   # free floor kept around a table group (to pull chairs out)


def _table_group(room: RoomPlacer, name: str, chairs: tuple[int, int]) -> None:
    """A free-standing table with chairs around it facing it, often side by side touching;
    with fewer chairs when the whole set does not fit."""
    rng = room.rng
    got = room.build(name)
    if got is None:
        return
    label, model = got
    n_chairs = _count(rng, chairs[0], chairs[1], room.cfg.furniture_density)
    chair_models = []
    for _ in range(n_chairs):
        c = room.build("chair")
        if c is None:
            break
        chair_models.append(c)
    touching = rng.random() < 0.6
    while True:
        for _attempt in range(20):
            q = int(rng.integers(0, 2))
            c = room.free_spot(np.asarray(model.size[:2]), q, margin=0.5)
            if c is None:
                return
            table = make_placed(label, room.index, model, q, (c[0], c[1], 0.0))
            items = [table] + _chairs_around(room, table, list(chair_models), touching)
            idx = room.try_group(items, clearance=_TABLE_CLEARANCE_M)
            if idx is not None:
                for _ in range(_count(rng, 0, 3, room.cfg.small_object_density)):
                    room.put_on(idx[0], str(rng.choice(_small_names(room))))
                return
        if len(chair_models) <= 1:
            return
        chair_models = chair_models[: len(chair_models) // 2]


def _chairs_around(room: RoomPlacer, table: PlacedObject, chairs: list, touching: bool
                   ) -> list[PlacedObject]:
    """Chairs on the sides of ``table`` (long sides first), each facing the table."""
    rng = room.rng
    R = quarter_rotation(table.quarter)
    tw, td = table.model.size[0], table.model.size[1]
    # sides in the table's frame: (outward normal, side length)
    sides = [(np.array([0.0, -1.0]), tw), (np.array([0.0, 1.0]), tw),
             (np.array([-1.0, 0.0]), td), (np.array([1.0, 0.0]), td)]
    if td > tw:
        sides = sides[2:] + sides[:2]
    out: list[PlacedObject] = []
    members: list[list] = [[], [], [], []]
    for ch in chairs:                     # long sides first (balanced), ends at most one each
        w = ch[1].size[0]
        for s in sorted((0, 1), key=lambda i: len(members[i])) + [2, 3]:
            used = sum(m.size[0] for _, m in members[s])
            if (s < 2 or len(members[s]) < 1) and used + w <= sides[s][1] + 1e-6:
                members[s].append(ch)
                break
    for s in range(4):
        if not members[s]:
            continue
        nrm, length = sides[s]
        along = np.array([-nrm[1], nrm[0]])
        widths = [m.size[0] for _, m in members[s]]
        free = length - sum(widths)
        gap = float(rng.uniform(0.0, 0.02)) if touching else free / (len(widths) + 1)
        gap = min(gap, free / max(len(widths) - 1, 1)) if len(widths) > 1 else 0.0
        span = sum(widths) + gap * (len(widths) - 1)
        x = -span / 2
        # the chair faces the table: its front (-y) points along -nrm
        q_chair = (quarter_facing(R @ -nrm))
        table_gap = float(rng.uniform(0.02, 0.12))
        for (label, m), w in zip(members[s], widths):
            reach = abs(nrm[0]) * tw / 2 + abs(nrm[1]) * td / 2 + table_gap + m.size[1] / 2
            off = nrm * reach + along * (x + w / 2)
            c = R @ off + table.position[:2]
            out.append(make_placed(label, room.index, m, q_chair, (c[0], c[1], 0.0)))
            x += w + gap
    return out


def _desk_group(room: RoomPlacer) -> None:
    got = room.place_against_wall("desk")
    if got is None:
        return
    desk_idx, desk = got
    rng = room.rng
    chair = room.build("chair")
    if chair is not None:
        label, model = chair
        front = quarter_rotation(desk.quarter) @ np.array([0.0, -1.0])
        c = desk.position[:2] + front * (desk.model.size[1] / 2 + float(rng.uniform(0.02, 0.2))
                                         + model.size[1] / 2)
        room.try_group([make_placed(label, room.index, model, (desk.quarter + 2) % 4,
                                    (c[0], c[1], 0.0))])
    screen = "monitor" if rng.random() < 0.5 else "laptop"
    room.put_on(desk_idx, screen, kinds=("top",), prefer="back" if screen == "monitor" else "any")
    for _ in range(_count(rng, 0, 3, room.cfg.small_object_density)):
        room.put_on(desk_idx, str(rng.choice(["lamp", "book", "book", "cup", "plant"])))


def _counter_run(room: RoomPlacer) -> bool:
    """Counters (with a stove or sink among them) side by side, touching, along one wall, and
    a refrigerator at one end; a microwave and small things on the counters."""
    rng = room.rng
    longest = max(e[3] for e in room.edges)
    parts = []
    fridge = room.build("refrigerator")
    names = ["counter", "counter", "stove", "sink", "counter"]
    for name in names[: int(rng.integers(2, 6))]:
        got = room.build(name)
        if got is None:
            continue
        width = sum(m.size[0] for _, m in parts) + got[1].size[0]
        if width + (fridge[1].size[0] if fridge else 0.0) > 0.85 * longest:
            break
        parts.append(got)
    if fridge is not None:
        parts.insert(0 if rng.random() < 0.5 else len(parts), fridge)
    for attempt in range(40):
        if not parts:
            return False
        if attempt % 8 == 7:
            parts.pop(int(rng.integers(len(parts))))
            continue
        width = sum(m.size[0] for _, m in parts)
        spot = room.random_wall_t(width)
        if spot is None:
            parts.pop()
            continue
        k, t = spot
        if not room.edge_clear(k, t - width / 2, t + width / 2, 0.0,
                               max(m.size[2] for _, m in parts)):
            continue
        x = t - width / 2
        items = []
        for label, m in parts:
            q, pos = room.wall_spot(m, k, x + m.size[0] / 2)
            items.append(make_placed(label, room.index, m, q, pos))
            x += m.size[0]
        idx = room.try_group(items)
        if idx is None:
            continue
        counters = [i for i, it in zip(idx, items) if it.label == room.source.resolve("counter")]
        if counters:
            room.put_on(counters[int(rng.integers(len(counters)))], "microwave", kinds=("top",),
                        prefer="back")
            for _ in range(_count(rng, 1, 5, room.cfg.small_object_density)):
                room.put_on(counters[int(rng.integers(len(counters)))],
                            str(rng.choice(["cup", "cup", "bowl", "bowl", "plant", "vase"])))
        return bool(counters)
    return False


def _shelf_fill(room: RoomPlacer, idx: int | None, lo: int, hi: int, names: tuple[str, ...]
                ) -> None:
    """``lo``-``hi`` small objects drawn from ``names`` on and in placed object ``idx``."""
    if idx is None:
        return
    for _ in range(_count(room.rng, lo, hi, room.cfg.small_object_density)):
        room.put_on(idx, str(room.rng.choice(names)))


def _wall_piece(room: RoomPlacer, name: str, small: tuple[int, int] = (0, 0),
                names: tuple[str, ...] = ("book",)) -> None:
    """``name`` against a wall, then ``small`` (min, max) of ``names`` on it."""
    got = room.place_against_wall(name)
    if got is not None:
        _shelf_fill(room, got[0], small[0], small[1], names)


def _floor_piece(room: RoomPlacer, name: str) -> None:
    """A free-standing floor object (plant, armchair, floor lamp), near a wall when possible."""
    got = room.build(name)
    if got is None:
        return
    label, model = got
    for _ in range(20):
        spot = room.random_wall_t(model.size[0])
        if spot is None:
            return
        q, pos = room.wall_spot(model, *spot, gap=float(room.rng.uniform(0.05, 0.4)))
        if room.try_group([make_placed(label, room.index, model, q, pos)]) is not None:
            return


SMALL_BY_ROOM: dict[str, tuple[str, ...]] = {
    "bedroom": ("book", "book", "lamp", "clock", "cup", "plant", "laptop", "vase"),
    "living room": ("book", "book", "cup", "plant", "vase", "lamp", "bowl", "laptop"),
    "kitchen": ("cup", "cup", "bowl", "bowl", "plant", "vase"),
    "bathroom": ("cup", "plant", "vase"),
    "office": ("book", "book", "cup", "plant", "lamp", "laptop", "clock"),
    "dining room": ("cup", "cup", "bowl", "vase", "plant", "book"),
}
"""Small objects put on furniture tops, by room type (repeats weight the draw)."""

SHELF_ITEMS = ("book", "book", "book", "book", "plant", "vase", "bowl")
"""Small objects put inside open shelves."""


def _small_names(room: RoomPlacer) -> tuple[str, ...]:
    return SMALL_BY_ROOM.get(room.type, ("book", "cup", "plant"))


def _decorate(room: RoomPlacer, first: int) -> None:
    """A few more small objects on the tops and in the shelves of the room's furniture placed
    since index ``first`` (beds, sofas and the like have no tops and get none)."""
    rng = room.rng
    hosts = [i for i in range(first, len(room.placed))
             if room.placed[i].room == room.index and room.placed[i].support is None
             and any(s.kind in ("top", "shelf") for s in room.placed[i].model.surfaces)]
    for i in hosts:
        kinds = [s.kind for s in room.placed[i].model.surfaces]
        if "shelf" in kinds:
            for _ in range(_count(rng, 1, 4, room.cfg.small_object_density)):
                room.put_on(i, str(rng.choice(SHELF_ITEMS)), kinds=("shelf",))
        if "top" in kinds and rng.random() < 0.6 * room.cfg.small_object_density:
            for _ in range(_count(rng, 1, 2, 1.0)):
                room.put_on(i, str(rng.choice(_small_names(room))), kinds=("top",))


def _counters(room: RoomPlacer) -> None:
    """A run of counters with a refrigerator, else a single counter."""
    if not _counter_run(room):
        _wall_piece(room, "counter")


def _dresser(room: RoomPlacer) -> None:
    """A dresser with up to two of the room's small objects on it."""
    _wall_piece(room, "dresser", (0, 2), _small_names(room))


def _wall(name: str) -> Callable[[RoomPlacer], object]:
    return lambda room: _wall_piece(room, name)


def _floor(name: str) -> Callable[[RoomPlacer], object]:
    return lambda room: _floor_piece(room, name)


def _tables(chairs: tuple[int, int]) -> Callable[[RoomPlacer], object]:
    return lambda room: _table_group(room, "table", chairs)


def _hang(name: str, heights: tuple[float, float]) -> Callable[[RoomPlacer], object]:
    return lambda room: room.hang(name, heights)


_PICTURE = _hang("picture", (1.3, 1.7))
_CLOCK = _hang("clock", (1.7, 2.0))

Step = tuple[str, object, Callable[[RoomPlacer], object]]
"""One line of a room program: ``("once", None, act)``; ``("maybe", p, act)``: act with
probability ``p`` times the furniture density; ``("count", (lo, hi), act)``: act
``_count(lo, hi)`` times. Steps run in order and draw from the room's generator in that order."""

PROGRAMS: dict[str, tuple[Step, ...]] = {
    "bedroom": (
        ("once", None, _bed_group), ("maybe", 0.6, _wall("wardrobe")), ("maybe", 0.6, _dresser),
        ("maybe", 0.35, _desk_group), ("maybe", 0.35, _wall("bookshelf")),
        ("maybe", 0.25, _tv_on_stand), ("maybe", 0.4, _floor("plant")),
        ("maybe", 0.3, _floor("chair")), ("count", (0, 2), _PICTURE),
        ("maybe", 0.5, _hang("mirror", (1.2, 1.5)))),
    "living room": (
        ("once", None, _sofa_group), ("maybe", 0.6, _wall("bookshelf")),
        ("maybe", 0.4, _wall("cabinet")), ("count", (0, 2), _floor("chair")),
        ("count", (0, 2), _floor("plant")), ("maybe", 0.4, _floor("floor lamp")),
        ("maybe", 0.3, _tables((2, 4))), ("count", (1, 3), _PICTURE), ("maybe", 0.4, _CLOCK)),
    "kitchen": (
        ("once", None, _counters), ("maybe", 0.6, _tables((1, 4))),
        ("maybe", 0.4, _wall("cabinet")), ("maybe", 0.5, _floor("trash can")),
        ("maybe", 0.3, _floor("plant")), ("maybe", 0.4, _CLOCK)),
    "bathroom": (
        ("once", None, _wall("toilet")), ("once", None, _wall("sink")),
        ("maybe", 0.5, _wall("bathtub")), ("maybe", 0.5, _wall("washing machine")),
        ("maybe", 0.7, _hang("mirror", (1.3, 1.6))), ("maybe", 0.4, _wall("cabinet")),
        ("maybe", 0.5, _floor("trash can")), ("maybe", 0.3, _floor("plant"))),
    "office": (
        ("once", None, _desk_group), ("maybe", 0.4, _desk_group),
        ("once", None, _wall("bookshelf")), ("maybe", 0.5, _wall("cabinet")),
        ("maybe", 0.5, _floor("plant")), ("maybe", 0.5, _floor("trash can")),
        ("maybe", 0.3, _sofa_group), ("count", (0, 2), _PICTURE), ("maybe", 0.5, _CLOCK)),
    "dining room": (
        ("once", None, _tables((4, 6))), ("maybe", 0.3, _tables((1, 3))),
        ("maybe", 0.6, _wall("cabinet")), ("maybe", 0.4, _wall("dresser")),
        ("count", (0, 2), _floor("plant")), ("count", (1, 2), _PICTURE),
        ("maybe", 0.4, _CLOCK)),
}
"""The furniture of each room type, most important first, then wall hangings."""


def _program(room: RoomPlacer) -> None:
    """Run ``PROGRAMS[room.type]``, then a final round of small objects."""
    steps = PROGRAMS.get(room.type)
    if steps is None:
        raise SceneError(f"no furniture program for room type {room.type!r}")
    rng, dens = room.rng, room.cfg.furniture_density
    first = len(room.placed)
    for mode, amount, act in steps:
        if mode == "once":
            act(room)
        elif mode == "maybe":
            if rng.random() < min(1.0, amount * dens):
                act(room)
        else:
            for _ in range(_count(rng, amount[0], amount[1], dens)):
                act(room)
    _decorate(room, first)


def furnish(plan: FloorPlan, cfg: HouseConfig, source: ObjectSource, rng: np.random.Generator
            ) -> tuple[list[PlacedObject], dict[int, float]]:
    """Furnish every room of ``plan``.

    Returns the placed objects (world frame; ``support``/``inside`` index this list) in
    placement order, and room index -> fraction of the room's floor free of floor objects.
    """
    placed: list[PlacedObject] = []
    free: dict[int, float] = {}
    for r in plan.rooms:
        room = RoomPlacer(plan, r.index, cfg, source, rng, placed)
        _program(room)
        free[r.index] = room.free_fraction()
        log.debug("room %d (%s): %d objects, free floor %.2f", r.index, r.type,
                  sum(1 for p in placed if p.room == r.index), free[r.index])
    return placed, free


