"""Instances and rooms from labelled voxels (paper §4.3: GET_INSTANCE, GET_ROOM_INSTANCE).

Modules: :mod:`.structures` (``VoxelLabels`` in; ``Instance``, ``Room``, ``FloorPlan``,
``Segmentation`` out), :mod:`.config` (``SegmentConfig``), :mod:`.dbscan` (the paper's method),
:mod:`.instances` (both instance methods, the noise rule), :mod:`.confidence` (dropping instances
whose learnt labels are unsure), :mod:`.overlap` (one object read under two labels), :mod:`.prior` (per-category footprint sizes, long sides and
heights; ``default_prior`` is the shipped one), :mod:`.rooms` (floor-plan partition),
:mod:`.segmentation` (everything in one call), :mod:`.sources` (labelled voxels from a scene:
the field with fused labels, or the ground-truth mesh), :mod:`.picture` (the floor-plan image).
"""

from .config import METHODS, SegmentConfig
from .instances import segment_instances, split_count
from .prior import SizePrior, default_prior, footprint_area
from .rooms import assign_rooms, floor_plan, rooms_from_plan
from .segmentation import segment
from .structures import FloorPlan, Instance, Room, Segmentation, VoxelLabels

__all__ = [
    "FloorPlan", "Instance", "METHODS", "Room", "SegmentConfig", "Segmentation", "SizePrior",
    "VoxelLabels", "assign_rooms", "default_prior", "floor_plan", "footprint_area",
    "rooms_from_plan", "segment", "segment_instances", "split_count",
]
