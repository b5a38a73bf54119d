"""The exploring agent and the ray caster on tiny hand-built houses (a box room, two rooms)."""

import numpy as np
import pytest

from clr3d_core.datagen import parts
from clr3d_core.datagen.agent import (AgentConfig, DepthRule, Explorer, PathFinder,
                                      build_occupancy, camera_pose, keep_depth, navigable_points)
from clr3d_core.datagen.raycast import RaycastRenderer, ShadingConfig, camera_rays
from clr3d_core.datagen.structures import House, PartMesh
from clr3d_core.scene.structures import GroundTruth, Intrinsics, ObjectRecord, RoomRecord

H = 2.6  # ceiling height


def _house(pieces, rooms, n_objects):
    """pieces: (id, label, lo, hi, colour); the first ``n_objects`` are objects."""
    meshes, ids, records, start = [], [], [], 0
    for iid, label, lo, hi, col in pieces:
        m = parts.box(lo, hi, col)
        meshes.append(m)
        ids.append(np.full(len(m.faces), iid, np.int32))
        records.append(ObjectRecord(iid, label, 0, tuple(map(float, lo)), tuple(map(float, hi)),
                                    col, (start, start + len(m.faces))))
        start += len(m.faces)
    gt = GroundTruth("test-00000", "single-room", tuple(rooms), tuple(records[:n_objects]),
                     tuple(records[n_objects:]), seed=0)
    return House(PartMesh.concat(meshes), np.concatenate(ids), gt)


def _walls(x0, x1, y0, y1, first_id, skip=()):
    t = 0.1
    w = [("wall", (x0 - t, y0 - t, 0), (x0, y1 + t, H)),
         ("wall", (x1, y0 - t, 0), (x1 + t, y1 + t, H)),
         ("wall", (x0, y0 - t, 0), (x1, y0, H)), ("wall", (x0, y1, 0), (x1, y1 + t, H))]
    return [(first_id + i, lab, lo, hi, (0.8, 0.8, 0.75)) for i, (lab, lo, hi) in enumerate(w)
            if i not in skip]


def make_box_room():
    """A 4 m x 3 m room, 2.6 m high, with two boxes: id 10 (low) and id 11 (tall)."""
    pieces = [(10, "box", (0.5, 0.5, 0), (1.1, 1.0, 0.8), (0.9, 0.2, 0.2)),
              (11, "cabinet", (2.8, 1.8, 0), (3.5, 2.6, 1.2), (0.2, 0.3, 0.9)),
              (1, "floor", (0, 0, -0.1), (4, 3, 0), (0.6, 0.5, 0.4)),
              (2, "ceiling", (0, 0, H), (4, 3, H + 0.1), (0.95, 0.95, 0.95))]
    pieces += _walls(0, 4, 0, 3, 3)
    room = RoomRecord(0, "bedroom", ((0, 0), (4, 0), (4, 3), (0, 3)), 0.0, H)
    return _house(pieces, [room], 2)


def make_two_rooms():
    """Rooms [0, 3.5] x [0, 3] and [3.6, 7] x [0, 3] joined by a 1 m doorway at y in [1, 2]."""
    pieces = [(10, "box", (0.5, 0.5, 0), (1.0, 1.0, 0.7), (0.9, 0.2, 0.2)),
              (1, "floor", (0, 0, -0.1), (7, 3, 0), (0.6, 0.5, 0.4)),
              (2, "ceiling", (0, 0, H), (7, 3, H + 0.1), (0.95, 0.95, 0.95))]
    pieces += _walls(0, 7, 0, 3, 3, skip=())
    gray = (0.7, 0.7, 0.7)
    pieces += [(20, "wall", (3.5, 0, 0), (3.6, 1.0, H), gray),
               (21, "wall", (3.5, 2.0, 0), (3.6, 3.0, H), gray),
               (22, "wall", (3.5, 1.0, 2.05), (3.6, 2.0, H), gray)]
    rooms = [RoomRecord(0, "kitchen", ((0, 0), (3.5, 0), (3.5, 3), (0, 3)), 0.0, H),
             RoomRecord(1, "office", ((3.6, 0), (7, 0), (7, 3), (3.6, 3)), 0.0, H)]
    return _house(pieces, rooms, 1)


@pytest.fixture(scope="module")
def box_room():
    return make_box_room()


@pytest.fixture(scope="module")
def two_rooms():
    return make_two_rooms()


def _square(n=48):
    return Intrinsics(n / 2, n / 2, (n - 1) / 2, (n - 1) / 2, n, n)


# ------------------------------------------------------------------------------------ ray caster

def test_rays_have_unit_camera_z_and_follow_opencv_axes():
    c2w = camera_pose(np.array([1.0, 2.0, 1.5]), yaw=0.0, pitch=0.0)  # looks along +x
    rays = camera_rays(c2w, _square(4))
    assert np.allclose(rays[..., :3], [1.0, 2.0, 1.5])
    d = rays[..., 3:]
    assert np.allclose(d @ c2w[:3, 2], 1.0, atol=1e-6)  # z component 1 in the camera frame
    assert d[0, -1, 1] < d[0, 0, 1]  # image right is world -y when looking along +x
    assert d[0, 0, 2] > d[-1, 0, 2]  # image top looks up


def test_depth_is_analytic_distance_to_wall(box_room):
    r = RaycastRenderer(box_room.mesh, box_room.face_ids)
    # stand at x = 2.0, look at the wall x = 4 along +x; a slight pitch keeps the boxes out
    k = _square(32)
    view = r.render(camera_pose(np.array([2.0, 0.7, 1.5]), 0.0, 0.0), k)
    centre = view.depth[15:17, 15:17]
    assert np.allclose(centre, 2.0, atol=1e-4)
    # depth is along camera z: a wall seen off-centre is still 2.0 m deep
    wall = view.ids == 4  # the wall at x = 4 (second wall: id 3 + 1)
    assert wall.sum() > 100
    assert np.allclose(view.depth[wall], 2.0, atol=1e-4)
    # looking along -y from y = 2 at the wall y = 0 with a pitch down: analytic per-pixel depth
    pitch = np.radians(-20)
    c2w = camera_pose(np.array([2.0, 2.0, 1.5]), -np.pi / 2, pitch)
    view = r.render(c2w, k)
    wall = view.ids == 5
    assert wall.sum() > 50
    v, u = np.nonzero(wall)
    d_cam = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones(len(u))], axis=1)
    d_world = d_cam @ c2w[:3, :3].T
    t = (0.0 - 2.0) / d_world[:, 1]  # ray hits plane y = 0
    assert np.allclose(view.depth[wall], t, atol=1e-4)


def test_ids_match_the_hit_object(box_room):
    r = RaycastRenderer(box_room.mesh, box_room.face_ids)
    k = _square(32)
    box = box_room.ground_truth.objects[1]  # the cabinet, id 11
    eye = np.array([1.5, 1.0, 1.5])
    target = box.center
    yaw = np.arctan2(target[1] - eye[1], target[0] - eye[0])
    pitch = np.arctan2(target[2] - eye[2], np.linalg.norm(target[:2] - eye[:2]))
    view = r.render(camera_pose(eye, yaw, pitch), k)
    assert view.ids[16, 16] == 11
    # every pixel's id is the id of the face that contains its hit point
    pts = _backproject(view.depth, camera_pose(eye, yaw, pitch), k)
    gt = box_room.ground_truth
    records = {o.id: o for o in (*gt.objects, *gt.structures)}
    for oid in np.unique(view.ids):
        p = pts[view.ids == oid]
        assert np.all(p >= np.asarray(records[oid].box_min) - 1e-3)
        assert np.all(p <= np.asarray(records[oid].box_max) + 1e-3)


def _backproject(depth, c2w, k):
    v, u = np.mgrid[0:k.height, 0:k.width]
    d = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u, float)], -1)
    return (d * depth[..., None]) @ c2w[:3, :3].T + c2w[:3, 3]


def test_colour_is_shaded_albedo_in_range(box_room):
    shading = ShadingConfig()
    r = RaycastRenderer(box_room.mesh, box_room.face_ids, shading)
    view = r.render(camera_pose(np.array([2.0, 1.5, 1.5]), 0.3, np.radians(-35)), _square(32))
    assert view.color.dtype == np.uint8 and view.color.shape == (32, 32, 3)
    floor = view.ids == 1
    assert floor.any()
    # the floor faces up: lit by ambient + diffuse * n.l, dimmed by the distance falloff only
    albedo = np.array([0.6, 0.5, 0.4]) * 255
    light = np.asarray(shading.light_direction) / np.linalg.norm(shading.light_direction)
    full = shading.ambient + shading.diffuse * light[2]
    c = view.color[floor].astype(float)
    assert np.all(c <= albedo * full + 1)
    assert np.all(c >= albedo * full / (1 + (5.0 / shading.falloff_m) ** 2) - 1)
    # the ceiling faces down, away from the light: ambient only, darker than its albedo
    up = r.render(camera_pose(np.array([2.0, 1.5, 1.5]), 0.3, np.radians(60)), _square(32))
    ceil = up.ids == 2
    assert ceil.any()
    assert np.all(up.color[ceil] <= 0.95 * 255 * shading.ambient + 1)


# ------------------------------------------------------------------------------------ the agent

def test_keep_rule():
    d = np.full((8, 8), 2.0)
    d[0, 0] = 3.5
    assert keep_depth(d)
    assert not keep_depth(np.full((8, 8), 0.9))          # mean below 1 m
    near = d.copy(); near[1, 1] = 0.15
    assert not keep_depth(near)                          # something closer than 0.2 m
    far = d.copy(); far[2, 2] = 4.5
    assert not keep_depth(far)                           # max beyond 4 m
    assert not keep_depth(np.full((8, 8), 1.2))          # max below 1.5 m
    holes = d.copy(); holes[:, :5] = 0
    assert not keep_depth(holes)                         # mostly void
    assert keep_depth(holes, DepthRule(min_valid_fraction=0.0))
    assert not keep_depth(np.zeros((4, 4)))


def test_free_floor_keeps_clear_of_walls_and_objects(box_room):
    cfg = AgentConfig()
    grid = build_occupancy(box_room, cfg)
    cells = np.argwhere(grid.free)
    xy = grid.cell_centers(cells)
    assert len(xy) > 0
    assert np.all((xy > 0.25 - 1e-6) & (xy < np.array([4, 3]) - 0.25 + 1e-6))
    for o in box_room.ground_truth.objects:
        lo, hi = np.asarray(o.box_min[:2]), np.asarray(o.box_max[:2])
        gap = np.linalg.norm(np.maximum(np.maximum(lo - xy, xy - hi), 0), axis=1)
        assert gap.min() >= cfg.body_radius_m - cfg.cell_m
    # navigable points are spread at least the spacing apart
    pts = navigable_points(grid, 0.5, seed=3)[0]
    assert len(pts) > 5
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts)) * 9
    assert dist.min() >= 0.5


def test_paths_go_through_the_doorway(two_rooms):
    grid = build_occupancy(two_rooms)
    assert set(np.unique(grid.room[grid.free])) >= {0, 1}
    path = PathFinder(grid).path(np.array([1.5, 2.5]), np.array([6.0, 0.5]))
    assert path is not None
    assert np.all(grid.is_free(path))
    crossing = path[(path[:, 0] > 3.45) & (path[:, 0] < 3.65)]
    assert len(crossing) and np.all((crossing[:, 1] > 1.0) & (crossing[:, 1] < 2.0))


def test_explorer_keeps_only_valid_views_at_camera_height(two_rooms):
    r = RaycastRenderer(two_rooms.mesh, two_rooms.face_ids)
    k = _square(24)
    ex = Explorer(two_rooms, r, AgentConfig(), seed=1)
    kept = list(ex.views(40, k))
    assert len(kept) == 40
    grid = ex.grid
    rooms_seen = set()
    for pose, view in kept:
        assert keep_depth(view.depth)
        pos = pose.c2w[:3, 3]
        assert pos[2] == pytest.approx(1.5)
        assert grid.is_free(pos[None, :2])[0]
        assert abs(pose.c2w[2, 0]) < 1e-9  # no roll: camera x stays horizontal
        rooms_seen.add(int(grid.room[tuple(grid.cell_of(pos[None, :2])[0])]))
    assert rooms_seen == {0, 1}  # spread over both rooms
    # views at one point share its position and are 30 degrees apart in yaw
    by_point = {}
    for pose, _ in kept:
        if pose.kind == "point":
            by_point.setdefault(pose.capture_point, []).append(pose.c2w)
    assert any(len(v) >= 2 for v in by_point.values())
    for i, mats in by_point.items():
        assert np.allclose([m[:3, 3] for m in mats], ex.points[i])
        yaws = np.degrees([np.arctan2(m[1, 2], m[0, 2]) for m in mats])
        steps = np.round((yaws - yaws[0]) / 30.0, 6)
        assert np.allclose(steps, np.round(steps))
        pitches = np.degrees([np.arcsin(m[2, 2]) for m in mats])
        assert np.all(np.abs(pitches) <= 10 + 1e-9)
    # path views carry the index of the point they leave from and look along the path
    path_views = [pose for pose, _ in kept if pose.kind == "path"]
    assert path_views
    for pose, _ in kept:
        assert 0 <= pose.capture_point < len(ex.points)
    for pose in path_views:
        i = pose.capture_point
        assert i + 1 < len(ex.points)
        a, b = ex.points[i][:2], ex.points[i + 1][:2]
        route = ex._paths.path(a, b)
        assert np.min(np.linalg.norm(route - pose.c2w[:2, 3], axis=1)) < 0.05


def test_explorer_is_deterministic_for_a_seed(box_room):
    k = _square(16)
    runs = []
    for seed in (5, 5, 6):
        r = RaycastRenderer(box_room.mesh, box_room.face_ids)
        runs.append([p.c2w for p, _ in Explorer(box_room, r, seed=seed).views(15, k)])
    assert np.array_equal(np.array(runs[0]), np.array(runs[1]))
    assert not np.array_equal(np.array(runs[0]), np.array(runs[2]))


def test_planning_camera_sees_a_subset_of_the_pixels(box_room):
    # the agent skips rendering a view whose cheap planning depth already breaks the rule;
    # that is sound only because the planning rays are some of the full camera's rays
    r = RaycastRenderer(box_room.mesh, box_room.face_ids)
    ex = Explorer(box_room, r)
    full = Intrinsics(64.0, 64.0, 63.5, 47.5, 128, 96)
    plan = ex._plan_intrinsics(full)
    assert plan.width < full.width
    c2w = camera_pose(np.array([2.0, 1.5, 1.5]), 0.7, 0.1)
    s, o = full.width // ex.cfg.plan_width, (full.width // ex.cfg.plan_width) // 2
    sub = camera_rays(c2w, full)[o::s, o::s]
    assert np.allclose(camera_rays(c2w, plan), sub, atol=1e-6)
    assert np.allclose(r.depth(c2w, plan), r.depth(c2w, full)[o::s, o::s], atol=1e-5)
