"""The segmentation stage's configuration (one frozen dataclass, help text per field)."""

from __future__ import annotations

from dataclasses import MISSING, dataclass, fields, replace

from ..errors import InputError
from ..options import option

METHODS = ("default", "dbscan")
"""Instance methods: ``dbscan`` is the paper's GET_INSTANCE; ``default`` splits touching
instances with a per-category size prior (see :mod:`clr3d_core.segment.instances`)."""

STRUCTURE_LABELS = ("wall", "floor", "ceiling", "door", "window")


@dataclass(frozen=True)
class SegmentConfig:
    """How instances and rooms are found in labelled voxels."""

    method: str = option("default", "instance method: 'default' (DBSCAN components split by a "
                                    "per-category size prior, small clusters dropped) or 'dbscan' "
                                    "(the paper's GET_INSTANCE, nothing else)")
    density_threshold: float = option(0.5, "nodes with density at or below this are ignored when a "
                                           "density is given (paper: 0.5)")
    dbscan_eps: float = option(
        1.5, "DBSCAN radius in voxels, L1 metric on voxel indices (paper: 1.5)")
    dbscan_min_samples: int = option(2, "DBSCAN core-point neighbourhood size, the point itself "
                                        "included (paper: 2)")
    link_gap: int = option(1, "default method: nodes up to this many empty voxels apart belong to "
                              "one cluster (0: 26-connectivity; odd values only)")
    min_voxels: int = option(6, "default method: clusters with fewer nodes are dropped as noise")
    noise_area_fraction: float = option(0.3, "default method: clusters whose footprint is smaller "
                                             "than this fraction of the category's smallest usual "
                                             "single-instance footprint are dropped as noise")
    keep_area: float = option(
        0.1, "default method: clusters with at least this footprint, square metres, are never "
             "dropped as noise (a large object seen only in part)")
    split_margin: float = option(1.25, "default method: a cluster is split only when its footprint "
                                       "exceeds this times the largest typical single-instance "
                                       "footprint of its category")
    max_split: int = option(12, "default method: most instances one cluster is split into")
    skip_labels: tuple[str, ...] = option(STRUCTURE_LABELS, "labels not segmented into object "
                                                            "instances (the building's structure)")
    wall_labels: tuple[str, ...] = option(
        ("wall", "door"), "labels that are barriers between rooms")
    floor_labels: tuple[str, ...] = option(("floor",), "labels of the walkable floor")
    floor_height: float = option(
        0.3, "nodes of other (non-barrier) labels up to this height above the floor, metres, also "
             "mark floor cells: rugs, and the feet and bases of furniture that hide the floor")
    wall_band: tuple[float, float] = option((0.15, 1.9), "height range above the floor, metres, in "
                                                         "which wall voxels block the floor plan")
    door_width: float = option(0.9, "widest doorway, metres: free floor is eroded by half of it "
                                    "(plus one cell) so that doorways never join two rooms")
    wall_gap: float = option(0.16, "gaps in the wall raster up to this width, metres, are closed "
                                   "(the unseen inside of a wall between its two faces)")
    seal_gap: float = option(1.0, "holes in the floor are filled when the walls and floor around "
                                  "them close up to openings this wide, metres (unseen wall and "
                                  "floor near the cameras)")
    hole_floor_fraction: float = option(0.3, "an enclosed hole counts as floor only when at least "
                                             "this share of its rim is floor, not wall")
    min_room_area: float = option(1.0, "rooms with less floor area, square metres, are dropped")
    room_expand: float = option(
        0.08, "rooms grow this far, metres, into the walls around them (the ground-truth outline "
              "runs along the wall's centre line)")
    cell_size: float | None = option(None, "floor-plan cell size, metres (default: the voxel size)")

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"unknown segmentation method {self.method!r}; choose one of "
                             f"{', '.join(METHODS)}")
        if self.dbscan_eps <= 0 or self.dbscan_min_samples < 1:
            raise InputError("dbscan_eps must be positive and dbscan_min_samples at least 1")
        if self.link_gap < 0 or (self.link_gap > 0 and self.link_gap % 2 == 0):
            raise InputError(f"link_gap must be 0 or odd, got {self.link_gap}")
        if self.min_voxels < 1 or self.max_split < 1:
            raise InputError("min_voxels and max_split must be at least 1")
        if self.door_width <= 0 or self.min_room_area < 0:
            raise InputError("door_width must be positive and min_room_area not negative")
        if self.cell_size is not None and self.cell_size <= 0:
            raise InputError(f"cell_size must be positive, got {self.cell_size}")
        if not self.wall_band[0] < self.wall_band[1]:
            raise InputError(f"wall_band must be (low, high) with low < high, got "
                             f"{self.wall_band}")

    def replace(self, **changes) -> "SegmentConfig":
        return replace(self, **changes)

    @staticmethod
    def help() -> dict[str, str]:
        """Field name -> help text."""
        return {f.name: f.metadata["help"] for f in fields(SegmentConfig)
                if f.default is not MISSING}
