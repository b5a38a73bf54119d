"""Room types from the categories a room holds: a naive Bayes model learnt from ground truth.

A room is typed by which object categories were found in it, present or absent. For room type
``t`` seen in ``n_t`` training rooms, ``k_{t,c}`` of which hold category ``c``, the chance that
such a room holds ``c`` is ``p = (k_{t,c} + 1) / (n_t + 2)`` (Laplace), and the chance that the
pipeline *finds* ``c`` there is ``q = false_rate + (1 - false_rate - miss_rate) p``: segmentation
reads objects that are not there (a false bed among dining chairs) and misses some that are
(a cup, a book), so no single category settles or rules out a type. A room whose found
categories are ``F`` scores, for each type::

    log(n_t / n) + sum_{c in F} log q_{t,c} + sum_{c not in F} log(1 - q_{t,c})

over the categories the model knows, and takes the type of highest score. A room holding no
category the model knows stays ``"room"``.

The rooms of one scene are typed together (:meth:`RoomTypeModel.infer_rooms`): no type is given
to more rooms than the most rooms of that type one training layout held (``most``: a house of
the generator has one living room, kitchen and dining room, and up to three bedrooms), and
under that limit the types maximise the sum of the rooms' scores (an assignment problem, each
type offering ``most`` slots). A dining room that a false sofa makes look like a living room
then stays a dining room when the house's real living room scores higher as one. A model without
``most`` (files written before it) limits nothing.

Why absence matters: with the catalog's lists of where each category may appear
(:mod:`.rooms`, the fallback when no model is shipped), a dining room of a table, chairs,
plants and pictures ties with a living room, which may hold all of them too; a living room
nearly always has a sofa, and here its absence counts. On the prepared rooms of the decision
sets' training and validation scenes (``dec_multi``, ``dec_single``, ``t_sr``; 59 rooms matched
to the ground-truth room their polygon's centroid lies in) the catalog vote typed 51 right and
the shipped model 56 (``false_rate`` 0.05 and ``miss_rate`` 0.3 were set before measuring; a
prototype learnt from 700 layouts typed 57-58 with either rate anywhere in 0.02-0.1 and
0.1-0.5). Two of its misses are a false sofa or bed read among dining chairs, the third a
sliver of a room holding one picture.

The model file (``assets/models/room_types.json``, made by ``clr3d train room-types``) holds
``rooms`` (type -> training rooms), ``present`` (type -> category -> rooms holding it),
``most`` (type -> most rooms of it in one layout), the two rates and a ``training`` record.
"""

from __future__ import annotations

import json
import math
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError

MODEL_NAME = "room_types.json"
MODEL_ENV = "CLR3D_ROOM_TYPES"


@dataclass(frozen=True)
class RoomTypeModel:
    """Room counts per type and, per type, rooms holding each category (module docstring)."""

    rooms: dict[str, int]
    present: dict[str, dict[str, int]]
    most: dict[str, int] = field(default_factory=dict)
    false_rate: float = 0.05
    miss_rate: float = 0.3
    training: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.rooms or any(n <= 0 for n in self.rooms.values()):
            raise InputError("a room-type model needs a positive room count for every type")
        if set(self.present) - set(self.rooms) or any(
                not 0 <= k <= self.rooms[t] for t, cats in self.present.items()
                for k in cats.values()):
            raise InputError("a room-type model's 'present' counts must name its types and lie "
                             "between 0 and the type's room count")
        if set(self.most) - set(self.rooms) or any(n < 1 for n in self.most.values()):
            raise InputError("a room-type model's 'most' must name its types, each with at "
                             "least 1 room")
        if not (0 <= self.false_rate and 0 <= self.miss_rate
                and self.false_rate + self.miss_rate < 1):
            raise InputError(f"false_rate and miss_rate must be >= 0 with a sum below 1, got "
                             f"{self.false_rate} and {self.miss_rate}")

    @property
    def categories(self) -> frozenset[str]:
        """Every category some training room held."""
        return frozenset(c for cats in self.present.values() for c in cats)

    def scores(self, labels: Iterable[str]) -> dict[str, float]:
        """Type -> log score of a room where ``labels`` were found (module docstring)."""
        known = self.categories
        found = set(labels) & known
        total = sum(self.rooms.values())
        out = {}
        for t, n in self.rooms.items():
            s = math.log(n / total)
            for c in known:
                p = (self.present.get(t, {}).get(c, 0) + 1) / (n + 2)
                q = self.false_rate + (1.0 - self.false_rate - self.miss_rate) * p
                s += math.log(q) if c in found else math.log(1.0 - q)
            out[t] = s
        return out

    def infer(self, labels: Iterable[str], generic: str) -> str:
        """The likeliest type of a room where ``labels`` were found; ``generic`` when none of
        them is a category the model knows."""
        labels = list(labels)
        if not set(labels) & self.categories:
            return generic
        scores = self.scores(labels)
        return max(sorted(scores), key=scores.__getitem__)

    def infer_rooms(self, rooms: Sequence[Iterable[str]], generic: str) -> list[str]:
        """The types of the rooms of one scene, ``rooms[k]`` the labels found in room ``k``:
        jointly likeliest with no type on more rooms than ``most`` allows (module docstring);
        ``generic`` for a room with no category the model knows. A scene with more rooms
        than the limits allow in all has each room typed by itself (:meth:`infer`)."""
        from scipy.optimize import linear_sum_assignment

        rooms = [list(labels) for labels in rooms]
        known = [k for k, labels in enumerate(rooms) if set(labels) & self.categories]
        out = [generic] * len(rooms)
        if not known:
            return out
        slots = [t for t in sorted(self.rooms)
                 for _ in range(min(self.most.get(t, len(known)), len(known)))]
        if len(slots) < len(known):  # more rooms than any training layout: no limit fits
            return [self.infer(labels, generic) for labels in rooms]
        scores = [self.scores(rooms[k]) for k in known]
        cost = np.array([[-sc[t] for t in slots] for sc in scores])
        rows, cols = linear_sum_assignment(cost)
        for r, c in zip(rows, cols):
            out[known[r]] = slots[c]
        return out

    def to_dict(self) -> dict:
        return {"rooms": dict(self.rooms), "present": {t: dict(c) for t, c in
                                                       self.present.items()},
                "most": dict(self.most), "false_rate": self.false_rate, "miss_rate": self.miss_rate,
                "training": dict(self.training)}

    @staticmethod
    def load(path: str | Path) -> "RoomTypeModel":
        """The model in JSON file ``path``; InputError naming it when unreadable."""
        path = Path(path)
        try:
            d = json.loads(path.read_text())
            return RoomTypeModel({str(t): int(n) for t, n in d["rooms"].items()},
                                 {str(t): {str(c): int(k) for c, k in cats.items()}
                                  for t, cats in d["present"].items()},
                                 {str(t): int(n) for t, n in d.get("most", {}).items()},
                                 float(d.get("false_rate", RoomTypeModel.false_rate)),
                                 float(d.get("miss_rate", RoomTypeModel.miss_rate)),
                                 dict(d.get("training", {})))
        except InputError as exc:
            raise InputError(str(exc), path) from exc
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise InputError(f"not a room-type model ({exc}); expected {{'rooms': {{type: n}}, "
                             f"'present': {{type: {{category: n}}}}}}", path) from exc


def learn_room_types(truths: Iterable) -> RoomTypeModel:
    """A model from ground-truth scene graphs (:class:`~clr3d_core.scene.GroundTruth`, or
    anything with ``rooms`` (``id``, ``type``) and ``objects`` (``label``, ``room``))."""
    rooms: Counter = Counter()
    present: dict[str, Counter] = defaultdict(Counter)
    most: Counter = Counter()
    for gt in truths:
        for t, n in Counter(room.type for room in gt.rooms).items():
            most[t] = max(most[t], n)
        for room in gt.rooms:
            rooms[room.type] += 1
            for label in {o.label for o in gt.objects if o.room == room.id}:
                present[room.type][label] += 1
    if not rooms:
        raise InputError("no room to learn room types from")
    return RoomTypeModel(dict(rooms), {t: dict(c) for t, c in present.items()}, dict(most))


def shipped_model_path() -> Path:
    """The shipped model ``assets/models/room_types.json`` (``$CLR3D_ROOM_TYPES`` when set;
    found like the shipped weights, :func:`~clr3d_core.features.lseg.shipped_weights_path`)."""
    from ..features.lseg import shipped_weights_path

    return shipped_weights_path(MODEL_NAME, MODEL_ENV)


def shipped_model() -> RoomTypeModel | None:
    """The shipped model, None when the file is missing (rooms are then typed by the catalog
    vote of :mod:`.rooms`)."""
    path = shipped_model_path()
    return RoomTypeModel.load(path) if path.is_file() else None


def room_types_key() -> dict:
    """``{"room_types": digest}`` of the shipped model file for cache keys; ``{}`` without one."""
    from ..storage import file_digest

    path = shipped_model_path()
    return {"room_types": file_digest(path)} if path.is_file() else {}
