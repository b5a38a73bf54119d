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
    link_gap: int = option(1, "default method: nodes this many empty voxels apart, and one more, "
                              "belong to one cluster (each node is dilated by (link_gap + 1) / 2 "
                              "voxels; 0: 26-connectivity; odd values only)")
    merge_gap: float = option(
        0.3, "default method: a partial fragment (see part_fraction) joins the nearest fragment "
             "of its label up to this far away, metres between nearest nodes, when the two "
             "together still fit one instance of the category (a table top and its pedestal, "
             "a chair cut by a strip of unseen voxels); 0 turns the rule off")
    hidden_gap: float = option(
        0.6, "default method: a partial fragment also joins one up to this far away, metres, "
             "when the gap between them lies under other objects (a rug under a table, a chair "
             "under a table top): the cameras never saw that gap empty, while a gap seen as "
             "free floor separates two objects; below merge_gap: off")
    hidden_share: float = option(
        0.8, "default method: share of the gap (points along the segment between the nearest "
             "nodes) that must lie below a node of another label for the gap to be hidden")
    part_fraction: float = option(
        0.6, "default method: a fragment whose footprint is below this times the category's "
             "median single-instance footprint is partial: it may merge (merge_gap)")
    min_voxels: int = option(6, "default method: clusters with fewer nodes are dropped as noise")
    noise_area_fraction: float = option(0.3, "default method: clusters whose footprint is smaller "
                                             "than this fraction of the category's smallest usual "
                                             "single-instance footprint are dropped as noise")
    keep_area: float = option(
        0.1, "default method: clusters with at least this footprint, square metres, are never "
             "dropped as noise (a large object seen only in part)")
    floor_sheet_height: float = option(
        0.12, "default method: nodes of a label lying flat on the floor (at most two lattice "
              "levels, the highest at most this far above the floor, metres, and no taller "
              "than sheet_share times the category's tallest usual height) are floor under a "
              "wrong label, not an object: a whole such cluster (the shadow under a table read "
              "as 'table') is dropped as noise, and such columns at the edge of a cluster (a "
              "strip of floor along a dresser read as 'dresser') are cut off before it is "
              "measured; below the lowest shelf an object stands on (0.12-0.13 m in the "
              "generator's catalog); not for categories whose height the prior does not know; "
              "0 turns both rules off")
    sheet_share: float = option(
        0.25, "default method: floor-level nodes (floor_sheet_height) are judged only for "
              "categories at least 1 / sheet_share times taller (SizePrior.tall): a rug is as "
              "flat as its category, a cup on a low shelf seen as two lattice levels is half a "
              "tall cup")
    split_margin: float = option(1.25, "default method: a cluster is one instance while its "
                                       "footprint is at most this times the largest typical "
                                       "single-instance footprint of its category (and its long "
                                       "side within extent_margin); larger ones are split, "
                                       "into round(footprint / median footprint) parts or, "
                                       "when the prior knows the median long side (SizePrior."
                                       "side), as many as the cluster's long side holds if "
                                       "more (pillows in a row)")
    extent_margin: float = option(
        1.35, "default method: a cluster whose footprint's long side exceeds this times the "
              "category's longest usual single-instance side is not one instance (two pillows "
              "end to end), and fragments whose union would be longer do not merge; wider than "
              "split_margin because a long side learnt from a few instances is often exceeded")
    label_spread: float = option(
        0.5, "default method: fused labels spread about this many voxels beyond an object's "
             "surface (a field's surfaces are a few voxels thick, and the label votes of pixels "
             "at an object's outline blur into it), so a cluster's footprint is compared with "
             "the prior's single-instance footprints grown by this many voxels on every side; "
             "0 for exact voxels (the mesh source)")
    cut_fraction: float = option(
        0.35, "default method: two parts of a split whose touching nodes (26-neighbours of the "
             "other part, both sides counted) exceed this fraction of the smaller part are one "
             "object and join again: touching instances meet along a small contact (a seat "
             "edge, the seam of two pillows) while the halves of one object share its whole "
             "cross-section; 0 turns the rule off")
    cut_min_nodes: int = option(
        100, "default method: the cut_fraction rule only judges parts of at least this many "
             "nodes: a smaller part (a cup, a book) is mostly boundary, so the share of its "
             "nodes that touch a neighbour says nothing about a cut")
    small_cells: int = option(
        50, "default method: categories whose median single-instance footprint covers fewer "
            "lattice cells than this (books, cups, pictures) split a cluster into the fewest "
            "parts that each fit one instance, not into round(area / median) parts: their "
            "footprint is mostly its boundary ring, so areas of touching instances do not add up")
    max_split: int = option(12, "default method: most instances one cluster is split into")
    height_margin: float = option(
        1.35, "default method, categories whose prior knows their tallest usual height "
              "(SizePrior.tall) only: two fragments one above the other (see stack_overlap) "
              "merge only while their union is at most this times that height (grown by "
              "label_spread voxels at top and bottom): a lamp's base and shade are one lamp's "
              "height, two books on two shelves are not; and a fragment taller than that "
              "whose nodes leave empty z layers (bridged by link_gap: a shelf board between "
              "two books) is cut at those layers; 0 turns both rules off")
    stack_overlap: float = option(
        0.5, "default method: two fragments of one label lie one above the other (a floor "
             "lamp's shade over its base, a plant's leaves over its pot, the pole or stem "
             "between them too thin to be seen) when this share of the smaller one's footprint "
             "cells lies inside the other's footprint; they merge when the union fits one "
             "instance by footprint, long side and height (height_margin: that also bounds "
             "the gap between them)")
    part_floor: float = option(
        1.0, "default method: a size-prior split (not of small categories) into "
             "round(area / median) parts that leaves a part below this times the category's "
             "smallest usual single-instance footprint (grown by label_spread) cut through an "
             "object: the cluster is split into one part fewer while those parts all still fit "
             "one instance (a ring of six chairs whose footprint reads seven); 0 turns it off")
    gap_split: bool = option(
        True, "default method: a fragment that does not fit one instance and whose nodes fall "
              "apart into several 26-connected pieces without link_gap's bridging, each at "
              "least the category's smallest usual single-instance footprint "
              "(SizePrior.least), is split along those empty gaps first (bowls packed on a "
              "table a voxel apart, which k-means on a footprint that reads two bowls would "
              "cut in two); each piece is then split further only when it alone does not fit "
              "one instance, and the pieces count as whole instances, never partial fragments "
              "that merge_gap joins again; False: k-means only")
    seam_score: float = option(
        1.5, "default method, voxels with colours only (the field source): a fragment whose "
             "footprint is a row (see seam_run) is cut across at the colour seam between two "
             "objects end to end (counters in a kitchen run) when the seam's score, the colour "
             "step between the two sides level by level over the colour spread within them, is "
             "at least this and both sides are whole objects of the row (see "
             "clr3d_core.segment.seams); 0 turns the rule off")
    seam_run: float = option(
        2.0, "default method: a fragment is a row for seam_score when its footprint's long "
             "side is at least this times its short side")
    seam_depth: float = option(
        0.3, "default method: categories whose usual depth (median footprint over median long "
             "side in the size prior) is below this, metres, are never cut by seam_score: a "
             "tv's or a picture's face shows an image, whose colours step where it does")
    seam_part: float = option(
        0.5, "default method: each side of a seam_score cut needs a footprint of at least this "
             "times the category's smallest usual single-instance footprint")
    min_confidence: float = option(
        0.4, "default method, voxels with a label confidence only (the lseg source): instances "
             "whose nodes' mean probability of their own label is below this are dropped as not "
             "there (see clr3d_core.segment.confidence: how 0.4 was chosen and what it does); "
             "0 turns the rule off; labels from semantic masks or a mesh have no confidence and "
             "are never dropped")
    keep_most_confident: bool = option(
        True, "with min_confidence: the most confident instance of each label is kept whatever "
              "its confidence, so only its less sure duplicates are dropped (a roughly placed "
              "only table still answers where the table is)")
    label_overlap: float = option(
        0.4, "default method: two instances of different labels whose boxes overlap by at "
             "least this IoU are one object read under two labels (a dresser's drawers read as "
             "a desk): the one with fewer nodes joins the other and takes its label (see "
             "clr3d_core.segment.overlap); 0 turns the rule off")
    skip_labels: tuple[str, ...] = option(STRUCTURE_LABELS, "labels not segmented into object "
                                                            "instances (the building's structure)")
    wall_labels: tuple[str, ...] = option(("wall",), "labels that are barriers between rooms")
    door_labels: tuple[str, ...] = option(
        ("door",), "labels that are barriers only in a wall's line: a door node blocks its cell "
                   "where a wall node higher than wall_band[1] lies within wall_gap (the lintel "
                   "over a doorway, or the wall a misread door is part of); a door leaf standing "
                   "open into a room has only ceiling above it and blocks nothing, so it cannot "
                   "cut a corner of the room off as a room of its own")
    floor_labels: tuple[str, ...] = option(("floor",), "labels of the walkable floor")
    ceiling_labels: tuple[str, ...] = option(
        ("ceiling",), "labels of the ceiling: cells under a ceiling node more than "
                      "wall_band[1] above the floor count as floor, since a room the cameras "
                      "only looked into shows its ceiling but hardly any of its floor; () turns "
                      "this off")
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
        if self.extent_margin <= 0:
            raise InputError(f"extent_margin must be positive, got {self.extent_margin}")
        if self.merge_gap < 0 or self.part_fraction < 0 or self.hidden_gap < 0:
            raise InputError("merge_gap, hidden_gap and part_fraction must not be negative")
        if self.height_margin < 0 or self.part_floor < 0:
            raise InputError("height_margin and part_floor must not be negative")
        if not 0 < self.stack_overlap <= 1:
            raise InputError(f"stack_overlap must be in (0, 1], got {self.stack_overlap}")
        if not 0 < self.hidden_share <= 1:
            raise InputError(f"hidden_share must be in (0, 1], got {self.hidden_share}")
        if not 0 <= self.label_overlap <= 1:
            raise InputError(f"label_overlap must be in [0, 1], got {self.label_overlap}")
        if min(self.seam_score, self.seam_part, self.seam_depth) < 0 or self.seam_run < 1:
            raise InputError(f"seam_score, seam_part and seam_depth must not be negative and "
                             f"seam_run must be at least 1, got {self.seam_score}, "
                             f"{self.seam_part}, {self.seam_depth} and {self.seam_run}")
        if not 0 <= self.min_confidence < 1:
            raise InputError(f"min_confidence must be in [0, 1), got {self.min_confidence}")
        if self.floor_sheet_height < 0 or not 0 < self.sheet_share <= 1:
            raise InputError(f"floor_sheet_height must not be negative and sheet_share must be "
                             f"in (0, 1], got {self.floor_sheet_height} and {self.sheet_share}")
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

    @classmethod
    def for_source(cls, source: str, **settings) -> "SegmentConfig":
        """The config for voxels of label source ``source`` (``field`` or ``mesh``, see
        :mod:`.sources`): ground-truth mesh voxels are exact, so no fused-label spread is
        allowed for (``label_spread`` 0)."""
        exact = {"label_spread": 0.0} if source == "mesh" else {}
        return cls(**{**exact, **settings})

    @staticmethod
    def help() -> dict[str, str]:
        """Field name -> help text."""
        return {f.name: f.metadata["help"] for f in fields(SegmentConfig)
                if f.default is not MISSING}
