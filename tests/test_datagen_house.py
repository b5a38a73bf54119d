"""Procedural houses: floor plans, structures and furniture placement (clr3d_core.datagen.house)."""

from __future__ import annotations

import itertools
from collections import deque
from functools import lru_cache

import numpy as np
import pytest

from clr3d_core.datagen.config import HouseConfig, ROOM_COUNTS
from clr3d_core.datagen.floorplan import build_floorplan, points_in_polygon, trace_outline
from clr3d_core.datagen.placement import Footprint, ObjectSource, free_floor_fractions
from clr3d_core.datagen.house import build_house
from clr3d_core.datagen.parts import assemble, box
from clr3d_core.datagen.structures import Surface
from clr3d_core.errors import InputError

SEEDS = (0, 1, 2, 3)

# --- a tiny source of box objects (sizes in metres: width x, depth y, height z)
_BOX_SIZES = {
    "bed": (1.5, 2.0, 0.5), "sofa": (2.0, 0.9, 0.8), "chair": (0.45, 0.45, 0.9),
    "table": (1.4, 0.9, 0.75), "desk": (1.2, 0.6, 0.75), "nightstand": (0.45, 0.4, 0.55),
    "coffee table": (1.0, 0.6, 0.45), "tv stand": (1.4, 0.45, 0.5), "tv": (1.0, 0.1, 0.6),
    "pillow": (0.5, 0.3, 0.15), "rug": (2.0, 1.4, 0.01), "cup": (0.08, 0.08, 0.1),
    "book": (0.15, 0.22, 0.04), "bookshelf": (0.8, 0.35, 1.8), "dresser": (1.0, 0.5, 0.9),
    "counter": (0.6, 0.6, 0.9), "refrigerator": (0.7, 0.7, 1.8), "microwave": (0.5, 0.35, 0.3),
    "picture": (0.6, 0.03, 0.45), "mirror": (0.5, 0.03, 0.8), "clock": (0.3, 0.05, 0.3),
    "lamp": (0.25, 0.25, 0.45), "plant": (0.3, 0.3, 0.5), "laptop": (0.33, 0.23, 0.02),
    "monitor": (0.5, 0.18, 0.4), "toilet": (0.4, 0.65, 0.8), "sink": (0.6, 0.45, 0.9),
    "cabinet": (0.8, 0.45, 1.0), "wardrobe": (1.0, 0.6, 2.0),
}
_TOPS = ("table", "desk", "nightstand", "coffee table", "tv stand", "counter", "dresser", "cabinet")


def _box_object(label, rng, placement=None):
    s = np.array(_BOX_SIZES[label]) * rng.uniform(0.9, 1.1, 3)
    surfaces = []
    if label in _TOPS:
        surfaces.append(Surface("top", s[2], -s[0] / 2 + 0.02, s[0] / 2 - 0.02,
                                -s[1] / 2 + 0.02, s[1] / 2 - 0.02))
    if label in ("bookshelf", "cabinet"):
        surfaces.append(Surface("shelf", 0.4, -s[0] / 2 + 0.03, s[0] / 2 - 0.03,
                                -s[1] / 2 + 0.03, s[1] / 2 - 0.03, 0.35))
    if label in ("bed", "sofa"):
        surfaces.append(Surface("bed", s[2], -s[0] / 2 + 0.05, s[0] / 2 - 0.05, 0.0,
                                s[1] / 2 - 0.05))
    colour = rng.uniform(0, 1, 3)
    # a small marker inside the back top edge (+y) tells which way the object faces
    marker = box((-0.01, s[1] / 2 - 0.02, s[2] - 0.02), (0.01, s[1] / 2, s[2]), (1, 0, 0))
    return assemble(label, [box(-s / 2 * [1, 1, 0], s / 2 * [1, 1, 2], colour), marker], colour,
                    surfaces)


BOXES = ObjectSource(tuple(_BOX_SIZES), _box_object)


@lru_cache(maxsize=None)
def _house(level: str, seed: int, boxes: bool = False):
    return build_house(HouseConfig(level=level, seed=seed), BOXES if boxes else None)


def _cases():
    return [(lv, s) for lv in ("single-room", "multi-room", "house") for s in SEEDS[:3]]


def _objects_by_id(gt):
    return {o.id: o for o in (*gt.objects, *gt.structures)}


# ------------------------------------------------------------------------------------ config

def test_config_rejects_bad_values():
    with pytest.raises(InputError, match="level"):
        HouseConfig(level="castle")
    with pytest.raises(InputError, match="seed"):
        HouseConfig(seed=-1)
    with pytest.raises(InputError, match="wall_height_m"):
        HouseConfig(wall_height_m=(2.8, 2.6))
    assert HouseConfig(level="house", seed=42).scene_id == "house-00042"
    assert all(HouseConfig.help().values())


# ------------------------------------------------------------------------------- determinism

def test_same_seed_same_house_and_different_seed_differs():
    a = build_house(HouseConfig(level="multi-room", seed=5))
    b = build_house(HouseConfig(level="multi-room", seed=5))
    c = build_house(HouseConfig(level="multi-room", seed=6))
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
    assert np.array_equal(a.mesh.faces, b.mesh.faces)
    assert np.array_equal(a.mesh.colors, b.mesh.colors)
    assert np.array_equal(a.face_ids, b.face_ids)
    assert a.ground_truth == b.ground_truth
    assert a.ground_truth.scene_id == "multi-room-00005" and a.ground_truth.seed == 5
    assert len(a.mesh.vertices) != len(c.mesh.vertices) or \
        not np.array_equal(a.mesh.vertices, c.mesh.vertices)


def test_house_does_not_depend_on_hash_order():
    """Two interpreters with different hash seeds build byte-identical houses."""
    import os
    import subprocess
    import sys

    code = ("import hashlib, warnings; warnings.simplefilter('ignore')\n"
            "from clr3d_core.datagen.config import HouseConfig\n"
            "from clr3d_core.datagen.house import build_house\n"
            "h = build_house(HouseConfig(level='multi-room', seed=3))\n"
            "print(hashlib.sha1(h.mesh.vertices.tobytes() + h.mesh.faces.tobytes() + "
            "h.face_ids.tobytes() + repr(h.ground_truth).encode()).hexdigest())")
    digests = set()
    for hash_seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True)
        digests.add(out.stdout.strip())
    assert len(digests) == 1


# ----------------------------------------------------------------------------------- layout

@pytest.mark.parametrize("level", ["single-room", "multi-room", "house"])
def test_room_count_and_types_per_level(level):
    lo, hi = ROOM_COUNTS[level]
    counts = set()
    for seed in range(8):
        plan = build_floorplan(HouseConfig(level=level, seed=seed), np.random.default_rng(seed))
        assert lo <= len(plan.rooms) <= hi
        counts.add(len(plan.rooms))
        for r in plan.rooms:
            assert r.type in ("bedroom", "living room", "kitchen", "bathroom", "office",
                              "dining room")
            xs, ys = r.polygon[:, 0], r.polygon[:, 1]
            # rectilinear outline
            assert all(np.isclose(xs, np.roll(xs, -1)) | np.isclose(ys, np.roll(ys, -1)))
        if level == "single-room":
            side = np.ptp(plan.rooms[0].polygon, axis=0)
            assert (side >= 3.5 - 1e-9).all() and (side <= 6.0 + 1e-9).all()
        assert 2.6 <= plan.wall_height <= 2.8
    if level != "single-room":
        assert len(counts) > 1, "the number of rooms should vary with the seed"


def test_rooms_do_not_overlap_and_polygons_are_ccw():
    for level, seed in _cases():
        gt = _house(level, seed).ground_truth
        polys = [np.asarray(r.floor_polygon) for r in gt.rooms]
        for p in polys:
            x, y = p[:, 0], p[:, 1]
            assert np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) > 0   # CCW
        lo = np.min([p.min(0) for p in polys], 0)
        hi = np.max([p.max(0) for p in polys], 0)
        g = np.mgrid[lo[0] + 0.05:hi[0]:0.1, lo[1] + 0.05:hi[1]:0.1].reshape(2, -1).T
        inside = np.array([points_in_polygon(g, p) for p in polys])
        assert inside.sum(axis=0).max() <= 1
        area = sum(0.5 * abs(np.dot(p[:, 0], np.roll(p[:, 1], -1)) -
                             np.dot(np.roll(p[:, 0], -1), p[:, 1])) for p in polys)
        assert inside.sum() * 0.01 == pytest.approx(area, rel=0.03)


def test_lshapes_occur_and_trace_outline_is_ccw():
    loop = trace_outline({(0, 0), (1, 0), (0, 1)})
    assert len(loop) == 8 and loop[0][0] == (0, 0)
    shapes = set()
    for seed in range(12):
        plan = build_floorplan(HouseConfig(seed=seed), np.random.default_rng(seed))
        shapes.add(len(plan.rooms[0].polygon))
    assert shapes == {4, 6}


def _segment_hits_triangles(p0, p1, tris):
    """Whether the segment p0-p1 (3,) crosses any of ``tris`` (k, 3, 3) (Moller-Trumbore)."""
    d = p1 - p0
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = p0 - tris[:, 0]
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    v = (qv @ d) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    return bool((ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < 1)).any())


def test_doorways_connect_all_rooms_through_gaps_in_the_walls():
    for level, seed in _cases():
        cfg = HouseConfig(level=level, seed=seed)
        plan = build_floorplan(cfg, np.random.default_rng(seed))
        house = _house(level, seed)
        gt = house.ground_truth
        assert [r.type for r in plan.rooms] == [r.type for r in gt.rooms]
        graph = plan.door_graph()
        seen, todo = {0}, deque([0])
        while todo:
            for b in graph[todo.popleft()]:
                if b not in seen:
                    seen.add(b)
                    todo.append(b)
        assert seen == set(range(len(plan.rooms))), f"{cfg.scene_id}: rooms not connected"
        assert sum(s.label == "door" for s in gt.structures) == len(plan.doors)
        wall_faces = np.concatenate([house.mesh.faces[slice(*s.mesh_faces)]
                                     for s in gt.structures if s.label == "wall"])
        tris = house.mesh.vertices[wall_faces]
        for door in plan.doors:
            d = (door.end - door.start) / door.width
            n = np.array([-d[1], d[0]])
            for frac in (0.2, 0.5, 0.8):
                c = door.start + frac * (door.end - door.start)
                a = np.array([*(c - 0.3 * n), 1.0])
                b = np.array([*(c + 0.3 * n), 1.0])
                assert not _segment_hits_triangles(a, b, tris), f"{cfg.scene_id}: door blocked"
            # and the same line beside the doorway does meet a wall
            c = door.start - 0.15 * d
            assert _segment_hits_triangles(np.array([*(c - 0.3 * n), 1.0]),
                                           np.array([*(c + 0.3 * n), 1.0]), tris)


def test_windows_are_on_exterior_walls():
    for level, seed in _cases():
        plan = build_floorplan(HouseConfig(level=level, seed=seed), np.random.default_rng(seed))
        for w in plan.windows:
            outside = w.center + 0.3 * np.array([-(w.end - w.start)[1], (w.end - w.start)[0]]) \
                / w.width
            other = w.center - (outside - w.center)
            ins = [points_in_polygon(np.array([p]), r.polygon)[0] for r in plan.rooms
                   for p in (outside, other)]
            assert sum(ins) == 1, "a window must have one room on one side and outside on the other"


# ----------------------------------------------------------------------------- mesh and ids

def test_face_ids_mesh_faces_and_boxes_are_consistent():
    for level, seed in _cases():
        house = _house(level, seed)
        gt = house.ground_truth
        records = sorted((*gt.objects, *gt.structures), key=lambda o: o.mesh_faces[0])
        ids = [o.id for o in records]
        assert len(set(ids)) == len(ids) and min(ids) == 1 and max(ids) < 65536
        assert records[0].mesh_faces[0] == 0
        assert records[-1].mesh_faces[1] == len(house.mesh.faces) == len(house.face_ids)
        for a, b in zip(records[:-1], records[1:]):
            assert a.mesh_faces[1] == b.mesh_faces[0]
        assert house.face_ids.dtype == np.int32
        for o in records:
            s0, s1 = o.mesh_faces
            assert s1 > s0
            assert (house.face_ids[s0:s1] == o.id).all()
            v = house.mesh.vertices[np.unique(house.mesh.faces[s0:s1])]
            assert np.allclose(v.min(0), o.box_min, atol=1e-9)
            assert np.allclose(v.max(0), o.box_max, atol=1e-9)
        labels = {s.label for s in gt.structures}
        assert {"wall", "floor", "ceiling"} <= labels <= {"wall", "floor", "ceiling", "door",
                                                          "window"}
        for r in gt.rooms:
            mine = [s.label for s in gt.structures if s.room == r.id]
            assert mine.count("floor") == 1 and mine.count("ceiling") == 1
            assert mine.count("wall") >= 4
        assert abs(house.mesh.vertices[:, 2].min()) < 1e-9   # floor at z = 0


def test_objects_lie_inside_their_room():
    for level, seed in _cases():
        gt = _house(level, seed).ground_truth
        rooms = {r.id: np.asarray(r.floor_polygon) for r in gt.rooms}
        for o in gt.objects:
            lo, hi = np.asarray(o.box_min[:2]) + 1e-3, np.asarray(o.box_max[:2]) - 1e-3
            corners = np.array([lo, (hi[0], lo[1]), hi, (lo[0], hi[1]), (lo + hi) / 2])
            assert points_in_polygon(corners, rooms[o.room]).all(), f"{o.label} {o.id}"
            assert o.box_max[2] < gt.rooms[o.room].ceiling_z


def _floor_objects(gt, room):
    return [o for o in gt.objects if o.room == room and o.support is None
            and o.box_min[2] < 0.05 and o.box_max[2] - o.box_min[2] >= 0.03]


def test_no_unintended_overlap_of_floor_objects():
    for level, seed in _cases():
        gt = _house(level, seed).ground_truth
        for r in gt.rooms:
            objs = _floor_objects(gt, r.id)
            for a, b in itertools.combinations(objs, 2):
                fa = Footprint((np.add(a.box_min[:2], a.box_max[:2])) / 2,
                               np.subtract(a.box_max[:2], a.box_min[:2]) / 2, 0.0)
                fb = Footprint((np.add(b.box_min[:2], b.box_max[:2])) / 2,
                               np.subtract(b.box_max[:2], b.box_min[:2]) / 2, 0.0)
                assert not fa.overlaps(fb, tol=1e-3), f"{a.label} {a.id} overlaps {b.label} {b.id}"


def test_footprint_overlap_is_oriented():
    a = Footprint(np.zeros(2), np.array([1.0, 0.1]), 0.0)
    b = Footprint(np.array([0.0, 0.5]), np.array([1.0, 0.1]), np.pi / 4)
    assert a.overlaps(b)
    c = Footprint(np.array([1.3, 0.0]), np.array([0.3, 0.3]), 0.0)
    assert a.overlaps(Footprint(np.array([1.25, 0.0]), np.array([0.3, 0.3]), 0.0))
    assert not a.overlaps(c)        # touching only
    d = Footprint(np.array([1.3, 0.0]), np.array([0.3, 0.3]), np.pi / 4)
    assert a.overlaps(d)            # the turned square reaches x = 1.3 - 0.42


def test_small_objects_stand_on_their_support():
    for level, seed in _cases():
        for boxes in (True, False):
            gt = _house(level, seed, boxes).ground_truth
            by_id = _objects_by_id(gt)
            n_supported = 0
            for o in gt.objects:
                if o.support is None:
                    assert o.inside is None
                    continue
                n_supported += 1
                s = by_id[o.support]
                assert s.room == o.room
                centre = (np.asarray(o.box_min) + np.asarray(o.box_max)) / 2
                assert (s.box_min[:2] <= centre[:2]).all() and (centre[:2] <= s.box_max[:2]).all()
                assert o.box_min[2] > s.box_min[2] + 0.05
                if o.inside is not None:
                    assert o.inside == o.support
                    assert (np.asarray(o.box_max) <= np.asarray(s.box_max) + 0.02).all()
                elif boxes:       # box furniture: surfaces are the box tops
                    assert o.box_min[2] == pytest.approx(s.box_max[2], abs=1e-6)
            if level == "house":
                assert n_supported >= 5


def test_rooms_keep_free_walkable_floor():
    cfg = HouseConfig()
    for level, seed in _cases():
        gt = _house(level, seed).ground_truth
        free = free_floor_fractions(gt)
        assert set(free) == {r.id for r in gt.rooms}
        # the wall strip along the outline takes a few per cent of the grid polygon
        assert min(free.values()) >= cfg.min_free_fraction - 0.1, free


def test_rooms_have_typical_furniture_and_counts_vary():
    kinds = {"bedroom": "bed", "living room": "sofa", "kitchen": "counter", "bathroom": "toilet",
             "office": "desk", "dining room": "table"}
    found: dict[str, int] = {}
    chairs_per_room = set()
    for level, seed in _cases():
        gt = _house(level, seed).ground_truth
        for r in gt.rooms:
            labels = [o.label for o in gt.objects if o.room == r.id]
            found[r.type] = found.get(r.type, 0) + (kinds[r.type] in labels)
            if "chair" in labels:
                chairs_per_room.add(labels.count("chair"))
    assert sum(found.values()) >= 0.8 * sum(1 for lv, s in _cases()
                                             for _ in _house(lv, s).ground_truth.rooms)
    assert len(chairs_per_room) >= 3, chairs_per_room


def _gap(a, b):
    """Largest per-axis separation of two boxes in xy (negative: they overlap)."""
    return max(max(a.box_min[i] - b.box_max[i], b.box_min[i] - a.box_max[i]) for i in range(2))


def test_touching_chairs_and_pillows_occur():
    chairs_touch = pillows_touch = 0
    for level, seed in _cases():
        gt = _house(level, seed).ground_truth
        for r in gt.rooms:
            ch = [o for o in gt.objects if o.room == r.id and o.label == "chair"]
            pi = [o for o in gt.objects if o.room == r.id and o.label == "pillow"]
            chairs_touch += sum(-1e-3 <= _gap(a, b) <= 0.02
                                for a, b in itertools.combinations(ch, 2))
            pillows_touch += sum(-1e-3 <= _gap(a, b) <= 0.005
                                 for a, b in itertools.combinations(pi, 2))
    assert chairs_touch >= 2
    assert pillows_touch >= 1


def _back(house, o):
    """(2,) unit direction of the back (+y local) of a box-source object, from its marker."""
    s0, s1 = o.mesh_faces
    marker = house.mesh.vertices[house.mesh.faces[s1 - 12:s1]].reshape(-1, 3)[:, :2].mean(0)
    v = marker - (np.asarray(o.box_min[:2]) + np.asarray(o.box_max[:2])) / 2
    return v / np.linalg.norm(v)


_AGAINST_WALL = ("bed", "sofa", "dresser", "bookshelf", "tv stand", "counter", "refrigerator",
                 "wardrobe", "desk", "nightstand", "toilet", "sink", "cabinet")


def test_objects_turn_by_quarter_turns_and_face_where_they_should():
    from clr3d_core.datagen.floorplan import offset_inwards

    checked = {"wall": 0, "chair": 0, "tv": 0, "coffee table": 0}
    for level, seed in _cases():
        house = _house(level, seed, True)
        gt = house.ground_truth
        for o in gt.objects:
            back = _back(house, o)
            assert np.isclose(np.abs(back).max(), 1.0, atol=1e-6), "not a quarter turn"
            w, d, _ = _BOX_SIZES[o.label]
            ext = np.subtract(o.box_max[:2], o.box_min[:2])
            # the depth of the object lies along its back direction
            assert np.abs(back) @ ext == pytest.approx(d, rel=0.11)
        for r in gt.rooms:
            inner = offset_inwards(np.asarray(r.floor_polygon), 0.06)
            objs = [o for o in gt.objects if o.room == r.id]
            for o in objs:
                centre = (np.asarray(o.box_min[:2]) + np.asarray(o.box_max[:2])) / 2
                back = _back(house, o)
                half = np.abs(back) @ (np.subtract(o.box_max[:2], o.box_min[:2]) / 2)
                if o.label in _AGAINST_WALL and o.support is None:
                    probe = centre + back * (half + 0.04)
                    assert not points_in_polygon(probe[None], inner)[0], f"{o.label} off the wall"
                    checked["wall"] += 1
                if o.label == "chair":
                    tables = sorted((t for t in objs if t.label in ("table", "desk") and
                                     _gap(o, t) < 0.25), key=lambda t: _gap(o, t))
                    for t in tables[:1]:        # the chair belongs to the nearest one
                        tc = (np.asarray(t.box_min[:2]) + np.asarray(t.box_max[:2])) / 2
                        to_table = (tc - centre) / np.linalg.norm(tc - centre)
                        assert np.dot(-back, to_table) > 0.5, "chair turned away from its table"
                        checked["chair"] += 1
            sofas = [o for o in objs if o.label == "sofa"]
            for sofa in sofas:
                sc = (np.asarray(sofa.box_min[:2]) + np.asarray(sofa.box_max[:2])) / 2
                front = -_back(house, sofa)
                for o in objs:
                    oc = (np.asarray(o.box_min[:2]) + np.asarray(o.box_max[:2])) / 2
                    if o.label == "coffee table":
                        assert np.dot(oc - sc, front) > 0.5
                        checked["coffee table"] += 1
                    if o.label == "tv":
                        assert np.dot(-_back(house, o), sc - oc) > 0.5, "tv not facing the sofa"
                        checked["tv"] += 1
    assert all(v > 0 for v in checked.values()), checked


def _slice_points(vertices, faces, z0, step=0.02):
    """Points (k, 2) along the cut of the triangles with the plane z = z0."""
    tri = vertices[faces]                                   # (m, 3, 3)
    d = tri[:, :, 2] - z0
    cut = (d.min(1) < 0) & (d.max(1) > 0)
    tri, d = tri[cut], d[cut]
    pts = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        cross = (d[:, a] < 0) != (d[:, b] < 0)
        t = np.where(cross, d[:, a] / np.where(cross, d[:, a] - d[:, b], 1.0), np.nan)
        pts.append(tri[:, a, :2] + t[:, None] * (tri[:, b, :2] - tri[:, a, :2]))
    pts = np.stack(pts, 1)                                   # (m, 3, 2) two valid per row
    out = []
    for row in pts:
        p = row[~np.isnan(row[:, 0])]
        if len(p) < 2:
            continue
        n = max(2, int(np.linalg.norm(p[1] - p[0]) / step) + 2)
        out.append(p[0] + np.linspace(0, 1, n)[:, None] * (p[1] - p[0]))
    return np.concatenate(out) if out else np.zeros((0, 2))


def test_every_room_is_reachable_on_free_floor():
    """Slice the mesh at a few heights, grow the obstacles by the agent radius: the free floor
    of every room is mostly one connected region (doorways open, corridors left between
    furniture)."""
    from scipy import ndimage

    cell, radius = 0.05, HouseConfig().agent_radius_m
    for level, seed in [("single-room", 1), ("multi-room", 0), ("multi-room", 1), ("house", 0),
                        ("house", 2)]:
        house = _house(level, seed)
        gt = house.ground_truth
        blockers = [o for o in (*gt.structures, *gt.objects) if o.label not in ("floor", "ceiling")]
        faces = np.concatenate([house.mesh.faces[slice(*o.mesh_faces)] for o in blockers])
        pts = np.concatenate([_slice_points(house.mesh.vertices, faces, z)
                              for z in (0.1, 0.4, 0.7, 1.2)])
        polys = [np.asarray(r.floor_polygon) for r in gt.rooms]
        lo = np.min([p.min(0) for p in polys], 0) - 0.2
        hi = np.max([p.max(0) for p in polys], 0) + 0.2
        nx, ny = np.ceil((hi - lo) / cell).astype(int)
        obstacle = np.zeros((nx, ny), dtype=bool)
        ij = np.floor((pts - lo) / cell).astype(int)
        obstacle[ij[:, 0], ij[:, 1]] = True
        gx, gy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        centres = lo + (np.stack([gx.ravel(), gy.ravel()], 1) + 0.5) * cell
        room_of = np.full(nx * ny, -1)
        for r, p in zip(gt.rooms, polys):
            room_of[points_in_polygon(centres, p)] = r.id
        room_of = room_of.reshape(nx, ny)
        inside = ndimage.binary_dilation(room_of >= 0, iterations=2)
        free = inside & (ndimage.distance_transform_edt(~obstacle) * cell > radius)
        labels, n = ndimage.label(free)
        assert n >= 1
        main = np.argmax(np.bincount(labels[free])) if free.any() else 0
        for r in gt.rooms:
            mine = free & (room_of == r.id)
            assert mine.any(), f"{gt.scene_id}: room {r.id} has no walkable floor"
            reach = labels[mine] == main
            # pockets behind furniture may stay out of reach, most of the floor may not
            assert reach.mean() > 0.6, f"{gt.scene_id}: only {reach.mean():.0%} of room {r.id} " \
                "is reachable"
            assert reach.sum() * cell ** 2 > 0.5


def test_placer_refuses_obstacles_that_cut_a_room_in_two():
    from clr3d_core.datagen.placement import RoomPlacer

    seed = next(s for s in range(20) if len(build_floorplan(
        HouseConfig(seed=s), np.random.default_rng(s)).rooms[0].polygon) == 4)
    cfg = HouseConfig(seed=seed)
    rng = np.random.default_rng(seed)
    plan = build_floorplan(cfg, rng)
    placer = RoomPlacer(plan, 0, cfg, BOXES, rng, [])
    inner = plan.rooms[0].inner_polygon
    lo, hi = inner.min(0), inner.max(0)
    centre = (lo + hi) / 2
    barrier = Footprint(centre, np.array([(hi - lo)[0] / 2, 0.1]), 0.0)
    assert placer.fits(barrier)                  # geometrically it would fit ...
    assert not placer.walkable_with([barrier])   # ... but nobody could cross the room
    assert placer.walkable_with([Footprint(centre, np.array([0.3, 0.3]), 0.0)])
    block = Footprint(centre, (hi - lo) / 2 - 0.7, 0.0)    # wide corridors all round
    assert placer.walkable_with([block])
    strict = HouseConfig(seed=seed, min_free_fraction=0.7)
    assert not RoomPlacer(plan, 0, strict, BOXES, rng, []).walkable_with([block])


def test_free_floor_fraction_from_ground_truth():
    from clr3d_core.scene.structures import GroundTruth, ObjectRecord, RoomRecord

    room = RoomRecord(0, "office", ((0, 0), (4, 0), (4, 4), (0, 4)))
    desk = ObjectRecord(1, "desk", 0, (0.0, 0.0, 0.0), (2.0, 2.0, 0.75))
    rug = ObjectRecord(2, "rug", 0, (2.0, 2.0, 0.0), (4.0, 4.0, 0.01))
    cup = ObjectRecord(3, "cup", 0, (2.0, 0.0, 0.75), (4.0, 2.0, 0.85), support=1)
    gt = GroundTruth("t", "single-room", (room,), (desk, rug, cup))
    assert free_floor_fractions(gt)[0] == pytest.approx(0.75, abs=0.01)
