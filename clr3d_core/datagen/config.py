"""Configuration of the procedural house generator (:func:`~clr3d_core.datagen.house.build_house`).

Levels follow the 3DMV-VQA benchmark: a single room, 2-3 adjacent rooms joined by doorways, or a
whole house of 4-8 rooms. Every length is in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from ..errors import InputError
from ..options import option

LEVELS = ("single-room", "multi-room", "house")
"""Scene levels, smallest first."""

ROOM_TYPES = ("bedroom", "living room", "kitchen", "bathroom", "office", "dining room")
"""Room types; each has its typical furniture (see :mod:`clr3d_core.datagen.furnish`)."""

ROOM_COUNTS = {"single-room": (1, 1), "multi-room": (2, 3), "house": (4, 8)}
"""Inclusive range of the number of rooms per level."""


@dataclass(frozen=True)
class HouseConfig:
    """How one procedural house is generated; the same config always gives the same house."""

    level: str = option("single-room", '"single-room", "multi-room" (2-3 adjacent rooms joined by '
                                       'doorways) or "house" (4-8 rooms).')
    seed: int = option(0, "Seed of the one random generator threaded through every step.")
    grid_m: float = option(0.5, "Floor-plan grid cell; room sides are multiples of it.")
    single_room_side_m: tuple[float, float] = option(
        (3.5, 6.0), "Range of a side of a single room (level single-room).")
    room_side_m: tuple[float, float] = option(
        (3.0, 5.0), "Range of a side of a bedroom, kitchen or office in multi-room scenes and "
                    "houses.")
    large_room_side_m: tuple[float, float] = option(
        (3.5, 6.0), "Range of a side of a living or dining room in multi-room scenes and houses.")
    bathroom_side_m: tuple[float, float] = option((2.0, 3.0), "Range of a side of a bathroom.")
    l_shape_probability: float = option(
        0.25, "Chance that a large enough room is L-shaped (a corner notch is cut off).")
    wall_height_m: tuple[float, float] = option((2.6, 2.8), "Range of the wall (ceiling) height.")
    wall_thickness_m: float = option(
        0.12, "Thickness of a wall; a shared wall is split half to each room.")
    door_width_m: float = option(0.9, "Clear width of a doorway.")
    door_height_m: float = option(2.05, "Clear height of a doorway.")
    extra_door_probability: float = option(
        0.3, "In houses, chance of an extra doorway between rooms that already connect otherwise.")
    window_width_m: tuple[float, float] = option((0.9, 1.6), "Range of a window's width.")
    window_height_m: float = option(1.2, "Height of a window opening.")
    window_sill_m: float = option(0.9, "Height of a window's sill above the floor.")
    max_windows_per_room: int = option(2, "Most windows on the exterior walls of one room.")
    furniture_density: float = option(
        1.0, "Scales how many optional floor objects a room gets (1 = typical, 0 = only the core "
             "furniture of the room type).")
    small_object_density: float = option(
        1.0, "Scales how many small objects are put on and inside furniture.")
    agent_radius_m: float = option(
        0.2, "Radius of the camera agent; free floor narrower than twice this is not walkable.")
    min_free_fraction: float = option(
        0.4, "Smallest fraction of a room's floor that must stay free of floor objects.")
    door_clearance_m: float = option(
        1.0, "Depth of the zone kept clear in front of each doorway, on both sides.")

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
