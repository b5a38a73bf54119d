"""Tiny hand-built ground-truth scene graphs for the reasoning and question tests.

Three rooms side by side (metres, z up, floor z = 0):

* room 0, living room, x 0-6, y 0-5: sofa (1), tv on the far wall (2), coffee table between them
  (3) with a cup on it (4), a lamp right of the sofa (5), a bookshelf (6) with two books inside
  (7, 8), a plant in the corner (9);
* room 1, kitchen, x 6-10, y 0-5: table (10) with three chairs around it (11, 12, 13), a cup on
  the table (14), a refrigerator (15);
* room 2, bedroom, x 0-6, y 5-9: bed (16) with a pillow on it (19), a lamp (17), a chair (18).
"""

from clr3d_core.scene.structures import GroundTruth, ObjectRecord, RoomRecord


def _o(i, label, room, lo, hi, support=None, inside=None):
    return ObjectRecord(i, label, room, tuple(map(float, lo)), tuple(map(float, hi)),
                        support=support, inside=inside)


OBJECTS = (
    _o(1, "sofa", 0, (0.5, 0.3, 0.0), (2.5, 1.2, 0.8)),
    _o(2, "tv", 0, (1.0, 4.5, 0.5), (2.2, 4.6, 1.2)),
    _o(3, "coffee table", 0, (1.0, 2.0, 0.0), (2.0, 2.8, 0.45)),
    _o(4, "cup", 0, (1.4, 2.3, 0.45), (1.5, 2.4, 0.57), support=3),
    _o(5, "lamp", 0, (3.4, 1.5, 0.0), (3.8, 1.9, 1.6)),
    _o(6, "bookshelf", 0, (5.2, 2.0, 0.0), (5.9, 2.4, 1.8)),
    _o(7, "book", 0, (5.3, 2.1, 0.9), (5.5, 2.3, 1.15), inside=6),
    _o(8, "book", 0, (5.6, 2.1, 0.9), (5.8, 2.3, 1.15), inside=6),
    _o(9, "plant", 0, (0.2, 4.2, 0.0), (0.6, 4.6, 0.9)),
    _o(10, "table", 1, (7.0, 1.5, 0.0), (8.6, 2.5, 0.75)),
    _o(11, "chair", 1, (7.3, 0.8, 0.0), (7.8, 1.3, 0.9)),
    _o(12, "chair", 1, (8.0, 0.8, 0.0), (8.5, 1.3, 0.9)),
    _o(13, "chair", 1, (7.5, 2.7, 0.0), (8.0, 3.2, 0.9)),
    _o(14, "cup", 1, (7.5, 1.8, 0.75), (7.6, 1.9, 0.87), support=10),
    _o(15, "refrigerator", 1, (9.2, 4.0, 0.0), (9.9, 4.8, 1.9)),
    _o(16, "bed", 2, (0.5, 6.0, 0.0), (2.5, 8.2, 0.6)),
    _o(17, "lamp", 2, (3.0, 8.3, 0.0), (3.4, 8.7, 1.5)),
    _o(18, "chair", 2, (4.5, 6.0, 0.0), (5.0, 6.5, 0.9)),
    _o(19, "pillow", 2, (1.0, 7.6, 0.6), (1.6, 8.0, 0.75), support=16),
)

ROOMS = (
    RoomRecord(0, "living room", ((0, 0), (6, 0), (6, 5), (0, 5))),
    RoomRecord(1, "kitchen", ((6, 0), (10, 0), (10, 5), (6, 5))),
    RoomRecord(2, "bedroom", ((0, 5), (6, 5), (6, 9), (0, 9))),
)


def three_rooms() -> GroundTruth:
    """The whole three-room scene."""
    return GroundTruth("three-rooms", "multi-room", ROOMS, OBJECTS)


def living_room() -> GroundTruth:
    """Room 0 alone (a single-room scene)."""
    return GroundTruth("living-room", "single-room", ROOMS[:1],
                       tuple(o for o in OBJECTS if o.room == 0))
