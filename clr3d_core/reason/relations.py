"""Spatial relations between instances, and the registry of relation back-ends.

A relation is named (``RELATIONS``); it has a number of *anchors* besides its subject:

========== ======= ================================================================
name       anchors meaning (subject ``x``)
========== ======= ================================================================
inside     1       x is inside anchor ``a`` (a book inside a bookshelf)
above      1       x is higher than a and overlaps it seen from above
below      1       x is lower than a and overlaps it seen from above
on_top_of  1       x rests on a's top face (a cup on a table)
close      1       x is near a
far        1       x is far from a
large      0       x is a large object
small      0       x is a small object
between    2       x lies between anchors a and b
left       2       viewing ``a`` from ``b``: x is on the left
right      2       viewing ``a`` from ``b``: x is on the right
========== ======= ================================================================

A back-end evaluates relations on :class:`~clr3d_core.reason.sceneview.Instance` s. It returns a
**signed score**: the relation holds iff the score is > 0. The geometric back-end (the reference
that questions are generated from) returns a signed distance to the decision threshold in metres,
so ``|score|`` says how clear-cut the decision is; learned back-ends return a logit. Comparatives
(closer, larger, more to the left) and superlatives (closest, largest, leftmost) use a back-end's
``measure``: the larger the measure, the more the relation holds (``COMPARATIVES`` lists which
relations have such forms).

Back-ends are chosen by name from a registry (:func:`register_relation_backend`,
:func:`get_relation_backend`); "geometric" is registered here, learned relation modules register
themselves where they are defined.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..errors import InputError
from ..options import option
from .sceneview import Instance


@dataclass(frozen=True)
class RelationSpec:
    """name: the program word; anchors: how many anchor instances; phrase: English wording."""

    name: str
    anchors: int
    phrase: str
    comparative: str | None = None
    superlative: str | None = None


RELATIONS: dict[str, RelationSpec] = {s.name: s for s in (
    RelationSpec("inside", 1, "inside"),
    RelationSpec("above", 1, "above"),
    RelationSpec("below", 1, "below"),
    RelationSpec("on_top_of", 1, "on top of"),
    RelationSpec("close", 1, "close to", "closer to", "closest to"),
    RelationSpec("far", 1, "far from", "farther from", "farthest from"),
    RelationSpec("large", 0, "large", "larger", "largest"),
    RelationSpec("small", 0, "small", "smaller", "smallest"),
    RelationSpec("between", 2, "between"),
    RelationSpec("left", 2, "on the left", "more to the left", "leftmost"),
    RelationSpec("right", 2, "on the right", "more to the right", "rightmost"),
)}
"""The 11 relations, by program name."""

CONTACT_RELATIONS = ("inside", "above", "below", "on_top_of")
"""Relations decided on a centimetre scale (contact, containment), the others on decimetres."""

COMPARATIVES = tuple(n for n, s in RELATIONS.items() if s.comparative)
"""Relations with comparative and superlative forms (RELATION_MORE, RELATION_MOST)."""


def relation_spec(name: str) -> RelationSpec:
    """The spec of relation ``name``; :class:`InputError` listing the known ones otherwise."""
    try:
        return RELATIONS[name]
    except KeyError:
        raise InputError(f"unknown relation {name!r}; known relations: "
                         f"{', '.join(RELATIONS)}") from None


@dataclass(frozen=True)
class GeometricConfig:
    """Thresholds of the geometric relation definitions (metres)."""

    inside_tolerance_m: float = option(
        0.03, "How far x's box may stick out of a's box and still be inside it.")
    contact_tolerance_m: float = option(
        0.05, "Largest vertical gap (or overlap) between x's bottom and a's top for x to rest on a "
              "(on_top_of), and how far x's bottom may dip below a's top for above.")
    close_m: float = option(1.0, "Box-to-box distance at or below which x is close to a.")
    far_m: float = option(3.0, "Box-to-box distance at or above which x is far from a.")
    large_m: float = option(0.8, "Size (cube root of box volume) at or above which x is large.")
    small_m: float = option(0.3, "Size (cube root of box volume) at or below which x is small.")
    between_width_m: float = option(0.5, "Largest distance of x's centre from the segment joining "
                                         "the two anchors' centres (seen from above) for between.")


def box_distance(x: Instance, a: Instance) -> float:
    """Euclidean distance between two axis-aligned boxes (0 when they touch or overlap), metres."""
    gap = np.maximum(0.0, np.maximum(np.asarray(a.box_min) - np.asarray(x.box_max),
                                     np.asarray(x.box_min) - np.asarray(a.box_max)))
    return float(np.linalg.norm(gap))


def box_size(x: Instance) -> float:
    """Cube root of the box volume, metres: the side of a cube of the same volume."""
    return float(np.prod(np.maximum(x.extent, 0.0))) ** (1.0 / 3.0)


def _overlap(x: Instance, a: Instance, axis: int) -> float:
    """Signed overlap of the two boxes' intervals along ``axis`` (negative: the gap)."""
    return min(x.box_max[axis], a.box_max[axis]) - max(x.box_min[axis], a.box_min[axis])


def _view_frame(target: Instance, viewer: Instance) -> tuple[np.ndarray, np.ndarray, float]:
    """Viewer centre (2,), unit viewing direction (2,) in xy, and the distance viewer->target."""
    origin = viewer.center[:2]
    d = target.center[:2] - origin
    n = float(np.linalg.norm(d))
    return origin, (d / n if n > 1e-9 else np.array([1.0, 0.0])), n


def lateral_offset(x: Instance, target: Instance, viewer: Instance) -> tuple[float, float]:
    """Where x is seen from ``viewer`` looking at ``target`` (xy plane, z up).

    Returns ``(left, forward)`` in metres: ``left`` is the signed distance of x's centre from
    the line of sight, positive on the left (the positive side of the z cross product
    ``direction x (x - viewer)``); ``forward`` is the distance along the line of sight.
    """
    origin, u, _ = _view_frame(target, viewer)
    v = x.center[:2] - origin
    return float(u[0] * v[1] - u[1] * v[0]), float(u @ v)


class RelationBackend(Protocol):
    """Evaluates relations; ``metric`` is true when scores are metres to the threshold."""

    name: str
    metric: bool

    def score(self, relation: str, x: Instance, anchors: tuple[Instance, ...]) -> float:
        """Signed score; the relation holds iff > 0."""
        ...

    def measure(self, relation: str, x: Instance, anchors: tuple[Instance, ...]) -> float:
        """Degree for comparatives and superlatives (larger = more); see ``COMPARATIVES``."""
        ...


class GeometricRelations:
    """The reference definitions on z-up axis-aligned boxes (metres).

    With thresholds from :class:`GeometricConfig` (defaults in brackets), for subject box X and
    anchor box A:

    * **inside**: X lies within A, each face sticking out by at most ``inside_tolerance_m``
      (0.03). Score: the smallest inward face depth plus the tolerance.
    * **on_top_of**: X's bottom is within ``contact_tolerance_m`` (0.05) of A's top, and X's
      centre seen from above lies over A's footprint. Score: the smaller of the two margins
      (the gap margin, and the distance of X's centre inside the footprint's border).
    * **above**: X's bottom is no lower than A's top minus ``contact_tolerance_m`` and the
      footprints overlap in x and in y. Score: the smallest of the height margin and the two
      overlaps. **below** (X below A) is above(A, X).
    * A's "top" in on_top_of, above and below is the surface things rest on
      (:attr:`~clr3d_core.reason.sceneview.Instance.top`): the box top, unless a perceived
      instance knows a lower surface (a table whose labels rise with the books on it).
    * **close**: box-to-box distance <= ``close_m`` (1.0); score ``close_m - d``.
      **far**: distance >= ``far_m`` (3.0); score ``d - far_m``. Measures: ``-d`` and ``d``.
    * **large**: size (cube root of box volume) >= ``large_m`` (0.8); **small**: size <=
      ``small_m`` (0.3). Measures: size and ``-size``.
    * **between** (anchors A, B): seen from above, X's centre projects onto the segment joining
      A's and B's centres strictly inside it and lies within ``between_width_m`` (0.5) of it.
      Score: the smallest of the distances of the projection to either end and
      ``between_width_m`` minus the distance to the segment.
    * **left / right** (anchors T, V: viewing T from V): the viewer stands at V's centre looking
      at T's centre (xy plane, z up); X's centre is in front of the viewer (forward > 0) and on
      the positive side of the cross product (left) or the negative side (right). Score: the
      smaller of the forward distance and the signed lateral offset (see :func:`lateral_offset`).
      Measures: the lateral offset (left) and its negative (right).
    """

    name = "geometric"
    metric = True

    def __init__(self, cfg: GeometricConfig | None = None) -> None:
        self.cfg = cfg or GeometricConfig()

    def score(self, relation: str, x: Instance, anchors: tuple[Instance, ...]) -> float:
        spec = relation_spec(relation)
        if len(anchors) != spec.anchors:
            raise InputError(f"relation {relation!r} takes {spec.anchors} anchor(s), "
                             f"got {len(anchors)}")
        c = self.cfg
        if relation == "inside":
            (a,) = anchors
            depth = min(min(x.box_min[i] - a.box_min[i], a.box_max[i] - x.box_max[i])
                        for i in range(3))
            return depth + c.inside_tolerance_m
        if relation == "on_top_of":
            (a,) = anchors
            gap = c.contact_tolerance_m - abs(x.box_min[2] - a.top)
            cx, cy = x.center[:2]
            border = min(cx - a.box_min[0], a.box_max[0] - cx, cy - a.box_min[1],
                         a.box_max[1] - cy)
            return min(gap, border)
        if relation in ("above", "below"):
            (a,) = anchors
            hi, lo = (x, a) if relation == "above" else (a, x)
            height = hi.box_min[2] - lo.top + c.contact_tolerance_m
            return min(height, _overlap(x, a, 0), _overlap(x, a, 1))
        if relation == "close":
            return c.close_m - box_distance(x, anchors[0])
        if relation == "far":
            return box_distance(x, anchors[0]) - c.far_m
        if relation == "large":
            return box_size(x) - c.large_m
        if relation == "small":
            return c.small_m - box_size(x)
        if relation == "between":
            a, b = (o.center[:2] for o in anchors)
            ab = b - a
            length = float(np.linalg.norm(ab))
            if length < 1e-9:
                return -math.inf
            t = float((x.center[:2] - a) @ ab) / length  # metres along the segment
            perp = abs(float(ab[0] * (x.center[1] - a[1]) - ab[1] * (x.center[0] - a[0]))) / length
            return min(t, length - t, c.between_width_m - perp)
        if relation in ("left", "right"):
            left, forward = lateral_offset(x, anchors[0], anchors[1])
            return min(forward, left if relation == "left" else -left)
        raise InputError(f"the geometric back-end has no definition of {relation!r}")

    def measure(self, relation: str, x: Instance, anchors: tuple[Instance, ...]) -> float:
        if relation not in COMPARATIVES:
            raise InputError(f"relation {relation!r} has no comparative form; those that do: "
                             f"{', '.join(COMPARATIVES)}")
        if len(anchors) != RELATIONS[relation].anchors:
            raise InputError(f"relation {relation!r} takes {RELATIONS[relation].anchors} "
                             f"anchor(s), got {len(anchors)}")
        if relation == "close":
            return -box_distance(x, anchors[0])
        if relation == "far":
            return box_distance(x, anchors[0])
        if relation == "large":
            return box_size(x)
        if relation == "small":
            return -box_size(x)
        left, _ = lateral_offset(x, anchors[0], anchors[1])
        return left if relation == "left" else -left


BackendFactory = Callable[[], RelationBackend]
_BACKENDS: dict[str, tuple[BackendFactory, str]] = {}


def register_relation_backend(name: str, factory: BackendFactory, doc: str) -> None:
    """Make a relation back-end selectable by ``name``; ``doc`` says what it is (one line)."""
    _BACKENDS[name] = (factory, doc)


def relation_backends() -> dict[str, str]:
    """Registered back-end names -> one-line descriptions."""
    return {name: doc for name, (_, doc) in _BACKENDS.items()}


def get_relation_backend(backend: "str | RelationBackend") -> RelationBackend:
    """The back-end registered as ``backend`` (a back-end object is returned as is)."""
    if not isinstance(backend, str):
        return backend
    try:
        factory, _ = _BACKENDS[backend]
    except KeyError:
        raise InputError(f"unknown relation back-end {backend!r}; registered: "
                         f"{', '.join(_BACKENDS)}") from None
    return factory()


register_relation_backend(
    "geometric", GeometricRelations,
    "reference definitions on z-up axis-aligned boxes (GeometricRelations); questions are "
    "generated from it")


def _learned_backend() -> RelationBackend:
    """The learned relation modules (imported only when asked for: they need torch)."""
    from .relation_nets import LearnedRelations

    return LearnedRelations()


register_relation_backend(
    "learned", _learned_backend,
    "the paper's learned relation modules: one small 3D conv net per relation over the "
    "instances' voxel grids (relation_nets.LearnedRelations; weights assets/models/relations.pt, "
    "made by 'clr3d train relations')")
