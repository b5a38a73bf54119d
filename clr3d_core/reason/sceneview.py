"""What the executor reasons over: a *scene view* of instances, rooms and concept matching.

The executor (:mod:`clr3d_core.reason.executor`) never reads a scene folder or a field itself; it
asks a :class:`SceneView` for the instances and rooms and whether an instance matches a concept
word. :class:`GroundTruthView` builds one from a ground-truth scene graph (a concept matches when
it equals the label); a grounding module supplies another (instances segmented from voxels,
concepts matched by text embeddings) with the same protocol.

Conventions: world frame, metres, z up (see :mod:`clr3d_core.scene.structures`). Boxes are
axis-aligned ``(min xyz, max xyz)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import SceneError
from ..scene.structures import GroundTruth


def normalize_concept(word: str) -> str:
    """A concept word in its canonical spelling: lower case, single spaces, no underscores."""
    return " ".join(str(word).replace("_", " ").replace("-", " ").lower().split())


@dataclass(frozen=True)
class Instance:
    """One object instance of a scene view.

    box_min, box_max : (3,) float64 world-frame corners of its axis-aligned box, metres.
    room : id of the room it is in, or -1 when unknown.
    label : its best concept word (what ``QUERY`` answers).
    points : optional (n, 3) float64 world-frame points (occupied voxel centres) of the instance.
    surface : optional height, metres (world z), of the surface things rest on, when it is
        lower than the box top (a perceived table whose labels rise above its top with what
        stands on it); None: the box top (:attr:`top`).
    """

    id: int
    label: str
    room: int
    box_min: tuple[float, float, float]
    box_max: tuple[float, float, float]
    points: np.ndarray | None = field(default=None, compare=False, repr=False)
    surface: float | None = field(default=None, compare=False)

    @property
    def top(self) -> float:
        """Height, metres, that things resting on the instance stand at: ``surface`` when
        known, else the box top."""
        return float(self.box_max[2]) if self.surface is None else float(self.surface)

    @property
    def center(self) -> np.ndarray:
        """(3,) float64 box centre, world frame."""
        return (np.asarray(self.box_min, float) + np.asarray(self.box_max, float)) / 2.0

    @property
    def extent(self) -> np.ndarray:
        """(3,) float64 box side lengths, metres."""
        return np.asarray(self.box_max, float) - np.asarray(self.box_min, float)


@dataclass(frozen=True)
class Room:
    """One room: ``floor_polygon`` is (n, 2) xy metres, counter-clockwise; ``type`` e.g. kitchen."""

    id: int
    type: str
    floor_polygon: tuple[tuple[float, float], ...] = ()


@runtime_checkable
class SceneView(Protocol):
    """The scene as the executor sees it.

    A view of a perceived scene may also define ``likeness(instance, concept) -> float``, how
    much the instance looks like the (normalised) concept (0: not at all); the executor uses it
    to resolve "the <concept>" when no instance matches (presupposition, see
    :mod:`clr3d_core.reason.executor`). Ground-truth views do not.
    """

    def instances(self) -> Sequence[Instance]:
        """Every instance questions may be about, in a fixed order."""
        ...

    def rooms(self) -> Sequence[Room]:
        """Every room (one room for a single-room scene)."""
        ...

    def matches(self, instance: Instance, concept: str) -> bool:
        """Whether ``instance`` is an instance of the (normalised) ``concept`` word."""
        ...

    def room_matches(self, room: Room, room_type: str) -> bool:
        """Whether ``room`` is of the (normalised) ``room_type``."""
        ...


SEEN_FRAMES = 0.001
"""An object the capture shows less than this (its ``seen`` in ``scene.json``: pixels over all
frames / pixels of one frame; 0.001 is 66 pixels at 256x256) is left out of the ground-truth
scene graph that questions are asked about and answered on: no method finds what the cameras
never saw."""


def captured(obj, min_seen: float = SEEN_FRAMES) -> bool:
    """Whether the capture saw the :class:`~clr3d_core.scene.structures.ObjectRecord` ``obj``
    enough to ask about it (``seen`` unrecorded, or at least ``min_seen`` frames)."""
    return obj.seen is None or obj.seen >= min_seen


class GroundTruthView:
    """A :class:`SceneView` over a ground-truth scene graph.

    Instances are the ``gt.objects`` the capture saw (``seen`` unrecorded or at least
    ``min_seen``; structures such as walls are not asked about); a concept matches when it
    equals the normalised label, or an alias of it given in ``aliases`` (alias word -> label),
    which the "unseen concepts" split uses for synonyms.
    """

    def __init__(self, gt: GroundTruth, aliases: dict[str, str] | None = None,
                 min_seen: float = SEEN_FRAMES) -> None:
        if not isinstance(gt, GroundTruth):
            raise SceneError(f"expected a GroundTruth scene graph, got {type(gt).__name__}")
        ids = [o.id for o in gt.objects]
        if len(set(ids)) != len(ids):
            raise SceneError(f"scene {gt.scene_id!r}: object ids are not unique")
        self.gt = gt
        self.aliases = {normalize_concept(k): normalize_concept(v)
                        for k, v in (aliases or {}).items()}
        self._instances = tuple(
            Instance(o.id, normalize_concept(o.label), int(o.room), tuple(map(float, o.box_min)),
                     tuple(map(float, o.box_max)))
            for o in gt.objects if captured(o, min_seen))
        rooms = tuple(Room(r.id, normalize_concept(r.type), tuple(map(tuple, r.floor_polygon)))
                      for r in gt.rooms)
        if not rooms:
            rooms = (Room(0, "room"),)
        self._rooms = rooms

    def instances(self) -> Sequence[Instance]:
        return self._instances

    def rooms(self) -> Sequence[Room]:
        return self._rooms

    def matches(self, instance: Instance, concept: str) -> bool:
        c = normalize_concept(concept)
        return instance.label == self.aliases.get(c, c)

    def room_matches(self, room: Room, room_type: str) -> bool:
        c = normalize_concept(room_type)
        return room.type == self.aliases.get(c, c)
