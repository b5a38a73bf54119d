"""Configuration of the procedural house generator (:func:`~clr3d_core.datagen.house.build_house`).

Levels follow the 3DMV-VQA benchmark: a single room, 2-3 adjacent rooms joined by doorways, or a
whole house of 4-8 rooms. Every length is in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from ..errors import InputError

LEVELS = ("single-room", "multi-room", "house")
"""Scene levels, smallest first."""

ROOM_TYPES = ("bedroom", "living room", "kitchen", "bathroom", "office", "dining room")
"""Room types; each has its typical furniture (see :mod:`clr3d_core.datagen.furnish`)."""

ROOM_COUNTS = {"single-room": (1, 1), "multi-room": (2, 3), "house": (4, 8)}
"""Inclusive range of the number of rooms per level."""


def _help(text: str, default):
    return field(default=default, metadata={"help": text})


@dataclass(frozen=True)
class HouseConfig:
    """How one procedural house is generated; the same config always gives the same house."""

    level: str = _help('"single-room", "multi-room" (2-3 adjacent rooms joined by doorways) or '
                       '"house" (4-8 rooms).', "single-room")
    seed: int = _help("Seed of the one random generator threaded through every step.", 0)
    grid_m: float = _help("Floor-plan grid cell; room sides are multiples of it.", 0.5)
    single_room_side_m: tuple[float, float] = _help(
        "Range of a side of a single room (level single-room).", (3.5, 6.0))
    room_side_m: tuple[float, float] = _help(
        "Range of a side of a bedroom, kitchen or office in multi-room scenes and houses.",
        (3.0, 5.0))
    large_room_side_m: tuple[float, float] = _help(
        "Range of a side of a living or dining room in multi-room scenes and houses.", (3.5, 6.0))
    bathroom_side_m: tuple[float, float] = _help("Range of a side of a bathroom.", (2.0, 3.0))
    l_shape_probability: float = _help(
        "Chance that a large enough room is L-shaped (a corner notch is cut off).", 0.25)
    wall_height_m: tuple[float, float] = _help("Range of the wall (ceiling) height.", (2.6, 2.8))
    wall_thickness_m: float = _help(
        "Thickness of a wall; a shared wall is split half to each room.", 0.12)
    door_width_m: float = _help("Clear width of a doorway.", 0.9)
    door_height_m: float = _help("Clear height of a doorway.", 2.05)
    extra_door_probability: float = _help(
        "In houses, chance of an extra doorway between rooms that already connect otherwise.", 0.3)
    window_width_m: tuple[float, float] = _help("Range of a window's width.", (0.9, 1.6))
    window_height_m: float = _help("Height of a window opening.", 1.2)
    window_sill_m: float = _help("Height of a window's sill above the floor.", 0.9)
    max_windows_per_room: int = _help("Most windows on the exterior walls of one room.", 2)
    furniture_density: float = _help(
        "Scales how many optional floor objects a room gets (1 = typical, 0 = only the core "
        "furniture of the room type).", 1.0)
    small_object_density: float = _help(
        "Scales how many small objects are put on and inside furniture.", 1.0)
    agent_radius_m: float = _help(
        "Radius of the camera agent; free floor narrower than twice this is not walkable.", 0.2)
    min_free_fraction: float = _help(
        "Smallest fraction of a room's floor that must stay free of floor objects.", 0.4)
    door_clearance_m: float = _help(
        "Depth of the zone kept clear in front of each doorway, on both sides.", 1.0)

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise InputError(f"HouseConfig.level must be one of {', '.join(LEVELS)}, "
                             f"not {self.level!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"HouseConfig.seed must be a non-negative integer, not {self.seed!r}")
        for name in ("single_room_side_m", "room_side_m", "large_room_side_m", "bathroom_side_m",
                     "wall_height_m",
                     "window_width_m"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise InputError(f"HouseConfig.{name} must be a range 0 < min <= max, "
                                 f"not {(lo, hi)}")
        if self.grid_m <= 0:
            raise InputError(f"HouseConfig.grid_m must be positive, not {self.grid_m}")
        if min(self.single_room_side_m[0], self.room_side_m[0], self.large_room_side_m[0],
               self.bathroom_side_m[0]) < \
                self.door_width_m + 4 * self.wall_thickness_m:
            raise InputError("HouseConfig: the smallest room side must be wider than a doorway "
                             "plus its wall margins")
        if not 0 < self.wall_thickness_m < 0.5:
            raise InputError(f"HouseConfig.wall_thickness_m must be in (0, 0.5), "
                             f"not {self.wall_thickness_m}")
        if not 0 < self.door_height_m < self.wall_height_m[0]:
            raise InputError("HouseConfig.door_height_m must be below the lowest wall height")
        if self.window_sill_m + self.window_height_m >= self.wall_height_m[0]:
            raise InputError("HouseConfig: window sill plus window height must stay below the "
                             "lowest wall height")
        for name in ("l_shape_probability", "extra_door_probability", "min_free_fraction"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise InputError(f"HouseConfig.{name} must be in [0, 1], not {v}")
        for name in ("furniture_density", "small_object_density", "agent_radius_m",
                     "door_clearance_m"):
            if getattr(self, name) < 0:
                raise InputError(f"HouseConfig.{name} must not be negative")
        if self.max_windows_per_room < 0:
            raise InputError("HouseConfig.max_windows_per_room must not be negative")

    @property
    def scene_id(self) -> str:
        """Identifier of the generated scene, e.g. ``"house-00042"``."""
        return f"{self.level}-{self.seed:05d}"

    @staticmethod
    def help() -> dict[str, str]:
        """Field name -> help text."""
        return {f.name: f.metadata["help"] for f in fields(HouseConfig)}
