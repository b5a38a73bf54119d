"""Room types of segmented rooms, inferred from the objects found in them.

Segmentation finds rooms as floor regions between walls; it does not know a kitchen from a
bedroom. With a room-type model (:mod:`.room_types`, learnt from ground truth and shipped as
``assets/models/room_types.json``) a room takes the type its found categories, present and
absent, make likeliest, the scene's rooms typed together (no more living rooms than a house
has). Without one, each generator category lists the room types it typically
appears in (:data:`clr3d_core.datagen.catalog.CATEGORIES`, ``rooms``): an instance votes
``1 / len(rooms)`` for each of its category's room types, and a room takes the type with the
most votes. A room with no votes (no instance of a known category, or a tie between types)
stays ``"room"``.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence

from .room_types import RoomTypeModel

GENERIC_ROOM = "room"


def infer_room_types(rooms: Sequence[Iterable[str]], model: RoomTypeModel | None = None
                     ) -> list[str]:
    """The types of the rooms of one scene, ``rooms[k]`` the object labels found in room ``k``
    (``"room"`` where nothing tells): by ``model`` when given, jointly
    (:meth:`RoomTypeModel.infer_rooms`), else room by room by the catalog vote."""
    if model is not None:
        return model.infer_rooms(rooms, GENERIC_ROOM)
    return [infer_room_type(labels) for labels in rooms]


def infer_room_type(labels: Iterable[str], model: RoomTypeModel | None = None) -> str:
    """The room type the object ``labels`` of one room point to, or ``"room"``: by ``model``
    when given, else by the catalog vote (module docstring)."""
    from ..datagen.catalog import CATEGORIES

    if model is not None:
        return model.infer(labels, GENERIC_ROOM)
    votes: dict[str, float] = defaultdict(float)
    for label in labels:
        spec = CATEGORIES.get(label)
        if spec is None or not spec.rooms:
            continue
        for room_type in spec.rooms:
            votes[room_type] += 1.0 / len(spec.rooms)
    if not votes:
        return GENERIC_ROOM
    ranked = sorted(votes.items(), key=lambda kv: -kv[1])
    if len(ranked) > 1 and abs(ranked[0][1] - ranked[1][1]) < 1e-9:
        return GENERIC_ROOM
    return ranked[0][0]
