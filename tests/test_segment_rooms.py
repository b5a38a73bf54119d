"""Room partition on synthetic floor plans, room polygons and instance-to-room assignment."""

import numpy as np
import pytest

from clr3d_core.segment import SegmentConfig, SizePrior, segment
from segment_scenes import box_shell, room_pair, voxels_from

NAMES = ("chair", "bed", "wall", "floor", "door")
PRIOR = SizePrior({"chair": 0.25, "bed": 3.0}, {"chair": 0.3, "bed": 3.5})


def _polygon_area(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def test_two_rooms_joined_by_a_doorway_stay_two_rooms():
    furniture = [(box_shell((0.8, 0.8, 0), (1.28, 1.28, 0.88)), "chair"),
                 (box_shell((4.0, 0.6, 0), (5.4, 2.6, 0.5)), "bed")]
    seg = segment(voxels_from(room_pair(0.9) + furniture, NAMES), SegmentConfig(), PRIOR)
    assert len(seg.rooms) == 2
    for room in seg.rooms:
        # each room is 3 x 3 m between wall centre lines; the outline runs close to them
        assert room.area == pytest.approx(9.0, rel=0.12)
        assert _polygon_area(room.polygon) == pytest.approx(room.area, rel=0.05)  # CCW: > 0
    by_label = {i.label: i for i in seg.instances}
    chair_room = seg.plan.room_at(np.array([[1.0, 1.0]]))[0]
    bed_room = seg.plan.room_at(np.array([[4.5, 1.5]]))[0]
    assert chair_room != bed_room
    assert by_label["chair"].room == chair_room and by_label["bed"].room == bed_room
    assert seg.rooms[chair_room].instance_ids == (by_label["chair"].id,)


def test_floor_hidden_under_furniture_does_not_make_a_hole():
    parts = room_pair(0.9)
    floor = parts[0][0]
    under = (floor[:, 0] > 3.8) & (floor[:, 0] < 5.6) & (floor[:, 1] > 0.5) & (floor[:, 1] < 2.7)
    parts[0] = (floor[~under], "floor")
    seg = segment(voxels_from(parts, NAMES), SegmentConfig(), PRIOR)
    assert len(seg.rooms) == 2
    assert min(r.area for r in seg.rooms) == pytest.approx(9.0, rel=0.12)


def test_an_open_plan_stays_one_room():
    seg = segment(voxels_from(room_pair(wall_gap_open=True), NAMES), SegmentConfig(), PRIOR)
    assert len(seg.rooms) == 1
    assert seg.rooms[0].area == pytest.approx(18.0, rel=0.12)


def test_no_floor_means_no_rooms():
    vox = voxels_from([(box_shell((0, 0, 0), (0.48, 0.48, 0.88)), "chair")], NAMES)
    seg = segment(vox, SegmentConfig(), PRIOR)
    assert seg.rooms == () and seg.plan is None
    assert [i.room for i in seg.instances] == [-1]


def test_floor_unseen_near_the_camera_behind_a_wall_gap_is_still_room():
    """The capture point's surroundings are never seen (the camera looks ahead), and part of an
    outer wall is missing: the hole is still filled because the gap is narrower than the seal."""
    parts = room_pair(0.9)
    floor = parts[0][0]
    near_cam = np.hypot(floor[:, 0] - 1.5, floor[:, 1] - 1.5) < 1.4
    under_wall = floor[:, 0] < 0.14
    parts[0] = (floor[~near_cam & ~under_wall], "floor")
    west = parts[3][0]  # the wall at x in [0, 0.12]
    parts[3] = (west[(west[:, 1] < 1.2) | (west[:, 1] > 1.8)], "wall")
    rug = box_shell((3.6, 0.6, 0.02), (5.4, 2.4, 0.02), solid=True)
    parts += [(rug, "rug")]
    names = NAMES + ("rug",)
    vox = voxels_from([(rug, "rug")] + parts, names)  # the rug wins the shared floor voxels
    seg = segment(vox, SegmentConfig(), PRIOR)
    assert len(seg.rooms) == 2
    assert sorted(r.area for r in seg.rooms) == pytest.approx([9.0, 9.0], rel=0.12)
    # with no seal the unseen floor leaks out through the gap: the room loses it
    leaky = segment(vox, SegmentConfig(seal_gap=0.1), PRIOR)
    assert sum(r.area for r in leaky.rooms) < sum(r.area for r in seg.rooms) - 4.0


def test_a_room_seen_only_through_its_doorway_is_found_by_its_ceiling():
    """The cameras stayed in the west room and looked through the doorway: of the east room's
    floor only a strip by the door was seen, but its ceiling was. Ceiling nodes lower than the
    wall band's top (a wardrobe's top read as ceiling) mark no floor."""
    parts = room_pair(0.9)
    floor = parts[0][0]
    parts[0] = (floor[(floor[:, 0] < 3.6)], "floor")
    ceiling = box_shell((0.12, 0.12, 2.6), (5.88, 2.88, 2.6), solid=True)
    low_ceiling = box_shell((6.5, 0.5, 1.2), (8.5, 2.5, 1.2), solid=True)
    names = NAMES + ("ceiling",)
    vox = voxels_from(parts + [(ceiling, "ceiling"), (low_ceiling, "ceiling")], names)
    seg = segment(vox, SegmentConfig(), PRIOR)
    assert len(seg.rooms) == 2
    assert sorted(r.area for r in seg.rooms) == pytest.approx([9.0, 9.0], rel=0.12)
    assert max(float(np.asarray(r.polygon)[:, 0].max()) for r in seg.rooms) < 6.3
    floor_only = segment(vox, SegmentConfig(ceiling_labels=()), PRIOR)
    assert len(floor_only.rooms) == 1 and floor_only.rooms[0].area < 12.0


def _blocked(plan, x, y):
    i, j = np.rint((np.array([x, y]) - np.asarray(plan.origin)) / plan.cell_size).astype(int)
    return bool(plan.walls[i, j])


def test_a_door_blocks_only_under_its_lintel_and_an_open_leaf_blocks_nothing():
    """A closed door fills the doorway of the shared wall (the wall goes on above it); a second
    door's leaf stands open into the east room, with only air above it."""
    parts = room_pair(0.9)
    closed = box_shell((2.95, 1.05, 0.0), (3.05, 1.95, 2.0), solid=True)
    leaf = box_shell((3.1, 0.6, 0.0), (4.1, 0.64, 2.0))
    vox = voxels_from(parts + [(closed, "door"), (leaf, "door")], NAMES)
    plan = segment(vox, SegmentConfig(), PRIOR).plan
    assert _blocked(plan, 3.0, 1.5) and _blocked(plan, 3.0, 0.5)
    assert not any(_blocked(plan, x, 0.62) for x in (3.4, 3.7, 4.0))
    as_walls = segment(vox, SegmentConfig(wall_labels=("wall", "door"), door_labels=()), PRIOR)
    assert all(_blocked(as_walls.plan, x, 0.62) for x in (3.4, 3.7, 4.0))


def test_an_outdoor_notch_between_two_wings_is_not_a_room():
    """Two walled rooms 0.9 m apart: the seal closes the notch between them, but its rim is all
    wall, so it is not unseen floor."""
    parts = []
    for x0 in (0.0, 3.9):
        parts.append((box_shell((x0, 0, 0), (x0 + 3, 3, 0), solid=True), "floor"))
        for a, b, c, d in ((0, 0, 3, 0.12), (0, 2.88, 3, 3), (0, 0, 0.12, 3), (2.88, 0, 3, 3)):
            parts.append((box_shell((x0 + a, b, 0), (x0 + c, d, 2.6)), "wall"))
    seg = segment(voxels_from(parts, NAMES), SegmentConfig(), PRIOR)
    assert len(seg.rooms) == 2
    assert sorted(r.area for r in seg.rooms) == pytest.approx([9.0, 9.0], rel=0.12)
    loose = segment(voxels_from(parts, NAMES), SegmentConfig(hole_floor_fraction=0.0), PRIOR)
    assert len(loose.rooms) == 3
