"""The registry of procedural object categories.

Each :class:`CategorySpec` in :data:`CATEGORIES` names a label (the exact string used in ground
truth and questions), a builder ``build(rng) -> ObjectModel`` (deterministic given the generator
state), where the object goes and in which rooms it typically appears.

Placement kinds:

* ``"floor"`` stands on the floor; ``against_wall`` says its back (+y) usually touches a wall.
* ``"wall"`` hangs on a wall: the model's flat back is the plane y = +size[1] / 2 and its lowest
  point is z = 0 like every model; ``mount_height`` is the typical height (metres above the floor)
  of the object's *centre* when hung, so the placer lifts it by ``mount_height - size[2] / 2``.
* ``"surface"`` stands on a :class:`~clr3d_core.datagen.structures.Surface` of another object (a
  table top, a counter, inside a shelf).
* ``"bed"`` lies on a ``"bed"`` surface (pillows on beds and sofas).

Some categories come in variants for more than one placement (a lamp is a table lamp on a surface
or a floor lamp; a plant is a small pot plant or a floor plant; a tv stands on a stand or hangs on
a wall; a clock hangs on a wall or stands on a desk). ``CategorySpec.placement`` is the primary
placement and ``build`` its builder; ``variants`` maps every other placement to its builder;
``placements`` lists them all. :func:`build_object` picks the builder by placement.
"""

from __future__ import annotations

import functools
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from . import casework, decor, electronics, fixtures, furniture, smallobjects
from .structures import ObjectModel

Builder = Callable[[np.random.Generator], ObjectModel]

PLACEMENTS = ("floor", "wall", "surface", "bed")
ROOM_TYPES = ("bedroom", "living room", "kitchen", "bathroom", "office", "dining room")


@dataclass(frozen=True)
class CategorySpec:
    """One object category of the generator.

    label : the category name used in ground truth and questions.
    build : ``build(rng) -> ObjectModel`` for the primary placement, deterministic given ``rng``.
    placement : the primary placement ("floor", "wall", "surface" or "bed").
    against_wall : whether a floor object usually stands with its back (+y) to a wall.
    rooms : room types where it typically appears (from :data:`ROOM_TYPES`).
    help : one line describing what the object looks like (from its builders' docstrings).
    variants : other placement -> its builder (a floor lamp for "lamp", ...).
    mount_height : typical height (metres) of the centre of the hung object; required when
        "wall" is among its placements.
    """

    label: str
    build: Builder
    placement: str
    against_wall: bool
    rooms: tuple[str, ...]
    help: str
    variants: Mapping[str, Builder] = field(default_factory=lambda: types.MappingProxyType({}),
                                            hash=False)
    mount_height: float | None = None

    def __post_init__(self) -> None:
        bad = [p for p in (self.placement, *self.variants) if p not in PLACEMENTS]
        if bad:
            raise ValueError(f"category {self.label!r}: unknown placement(s) {bad}; "
                             f"use {PLACEMENTS}")
        rooms = [r for r in self.rooms if r not in ROOM_TYPES]
        if rooms:
            raise ValueError(f"category {self.label!r}: unknown room type(s) {rooms}; "
                             f"use {ROOM_TYPES}")
        if self.placement in self.variants:
            raise ValueError(f"category {self.label!r}: variant repeats the primary placement")
        if "wall" in self.placements and self.mount_height is None:
            raise ValueError(f"category {self.label!r}: wall placement needs a mount_height")
        object.__setattr__(self, "variants", types.MappingProxyType(dict(self.variants)))

    @property
    def placements(self) -> tuple[str, ...]:
        """Every placement this category supports, the primary one first."""
        return (self.placement, *self.variants)

    def builder(self, placement: str | None = None) -> Builder:
        """The builder for ``placement`` (None: the primary one)."""
        if placement is None or placement == self.placement:
            return self.build
        try:
            return self.variants[placement]
        except KeyError:
            raise ValueError(f"category {self.label!r} has no {placement!r} variant; it "
                             f"supports {list(self.placements)}") from None


def _spec(label: str, build: Builder, placement: str, rooms: tuple[str, ...],
          against_wall: bool = False, variants: Mapping[str, Builder] | None = None,
          mount_height: float | None = None) -> CategorySpec:
    """A spec whose help text is the builders' docstring summaries (each builder documents its
    shape)."""
    def summary(fn: Builder) -> str:
        return " ".join((fn.__doc__ or label).strip().split("\n\n")[0].split())

    text = summary(build) + "".join(f" As {p!r} variant: {summary(fn)}" for p,
                                    fn in (variants or {}).items())
    return CategorySpec(label, build, placement, against_wall, rooms, text, variants or {},
                        mount_height)


_LIVING = ("living room",)

CATEGORIES: dict[str, CategorySpec] = {s.label: s for s in (
    # seating, tables, beds
    _spec("chair", furniture.build_chair, "floor", ("dining room", "office", "living room",
                                                    "bedroom",
                                                    "kitchen")),
    _spec("stool", furniture.build_stool, "floor", ("kitchen", "living room", "dining room")),
    _spec("table", furniture.build_table, "floor", ("dining room", "kitchen", "living room")),
    _spec("coffee table", furniture.build_coffee_table, "floor", _LIVING),
    _spec("desk", furniture.build_desk, "floor", ("office", "bedroom"), against_wall=True),
    _spec("sofa", furniture.build_sofa, "floor", ("living room", "office"), against_wall=True),
    _spec("bed", furniture.build_bed, "floor", ("bedroom",), against_wall=True),
    # storage
    _spec("nightstand", casework.build_nightstand, "floor", ("bedroom",), against_wall=True),
    _spec("dresser", casework.build_dresser, "floor", ("bedroom",), against_wall=True),
    _spec("cabinet", casework.build_cabinet, "floor", ("kitchen", "bathroom", "living room",
                                                       "office",
                                                       "dining room"), against_wall=True),
    _spec("wardrobe", casework.build_wardrobe, "floor", ("bedroom",), against_wall=True),
    _spec("bookshelf", casework.build_bookshelf, "floor", ("living room", "office", "bedroom"),
          against_wall=True),
    _spec("tv stand", casework.build_tv_stand, "floor", _LIVING + ("bedroom",), against_wall=True),
    # fixtures
    _spec("toilet", fixtures.build_toilet, "floor", ("bathroom",), against_wall=True),
    _spec("sink", fixtures.build_sink, "floor", ("bathroom", "kitchen"), against_wall=True),
    _spec("bathtub", fixtures.build_bathtub, "floor", ("bathroom",), against_wall=True),
    _spec("refrigerator", fixtures.build_refrigerator, "floor", ("kitchen",), against_wall=True),
    _spec("counter", fixtures.build_counter, "floor", ("kitchen",), against_wall=True),
    _spec("stove", fixtures.build_stove, "floor", ("kitchen",), against_wall=True),
    _spec("washing machine", fixtures.build_washing_machine, "floor", ("bathroom", "kitchen"),
          against_wall=True),
    # decor
    _spec("lamp", decor.build_table_lamp, "surface", ("bedroom", "living room", "office"),
          variants={"floor": decor.build_floor_lamp}),
    _spec("plant", decor.build_floor_plant, "floor", ("living room", "office", "dining room",
                                                      "bedroom"),
          variants={"surface": decor.build_small_plant}),
    _spec("pillow", decor.build_pillow, "bed", ("bedroom", "living room")),
    _spec("picture", decor.build_picture, "wall", ("living room", "bedroom", "dining room",
                                                   "office"),
          mount_height=1.5),
    _spec("mirror", decor.build_mirror, "wall", ("bathroom", "bedroom"), mount_height=1.45),
    _spec("rug", decor.build_rug, "floor", ("living room", "bedroom", "dining room")),
    _spec("clock", decor.build_wall_clock, "wall", ("kitchen", "living room", "office",
                                                    "dining room"),
          variants={"surface": decor.build_desk_clock}, mount_height=1.9),
    # electronics
    _spec("tv", electronics.build_tv, "surface", ("living room", "bedroom"),
          variants={"wall": electronics.build_wall_tv}, mount_height=1.3),
    _spec("monitor", electronics.build_monitor, "surface", ("office",)),
    _spec("laptop", electronics.build_laptop, "surface", ("office", "bedroom", "living room")),
    _spec("microwave", electronics.build_microwave, "surface", ("kitchen",)),
    # small objects
    _spec("cup", smallobjects.build_cup, "surface", ("kitchen", "dining room", "office",
                                                     "living room")),
    _spec("book", smallobjects.build_book, "surface", ("living room", "office", "bedroom")),
    _spec("trash can", smallobjects.build_trash_can, "floor", ("kitchen", "bathroom", "office"),
          against_wall=True),
    _spec("vase", smallobjects.build_vase, "surface", ("living room", "dining room")),
    _spec("bowl", smallobjects.build_bowl, "surface", ("kitchen", "dining room")),
)}


def build_object(label: str, rng: np.random.Generator, placement: str | None = None) -> ObjectModel:
    """Build one instance of category ``label``.

    placement : which variant (see :attr:`CategorySpec.placements`); None builds the primary one.
    Raises ValueError naming the known labels when ``label`` is unknown, or the supported
    placements when the category has no such variant.
    """
    try:
        spec = CATEGORIES[label]
    except KeyError:
        raise ValueError(f"unknown object category {label!r}; known: "
                         f"{sorted(CATEGORIES)}") from None
    return spec.builder(placement)(rng)


def categories_for(placement: str) -> list[str]:
    """Labels that have a builder for ``placement`` ("floor", "wall", "surface" or "bed"), in
    registry order."""
    if placement not in PLACEMENTS:
        raise ValueError(f"unknown placement {placement!r}; use one of {PLACEMENTS}")
    return [label for label, spec in CATEGORIES.items() if placement in spec.placements]


@functools.lru_cache(maxsize=1)
def top_surface_categories() -> frozenset[str]:
    """Labels whose models have a ``"top"`` surface (a table top, a counter, a dresser's top:
    objects stand on it, open above), read from one model of each placement built with a fixed
    seed (the builders give every model of a category the same kinds of surface)."""
    return frozenset(label for label, spec in CATEGORIES.items() for placement in spec.placements
                     if any(s.kind == "top" for s in
                            build_object(label, np.random.default_rng(0), placement).surfaces))
