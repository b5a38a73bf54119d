"""The whole stage in one call: instances, rooms, and each instance's room."""

from __future__ import annotations

from ..jobs import CancelToken
from .config import SegmentConfig
from .confidence import drop_unsure
from .instances import segment_instances
from .overlap import merge_overlapping
from .prior import SizePrior
from .rooms import assign_rooms, floor_plan, rooms_from_plan
from .structures import Segmentation, VoxelLabels


def segment(voxels: VoxelLabels, cfg: SegmentConfig | None = None,
            prior: SizePrior | None = None, cancel: CancelToken | None = None) -> Segmentation:
    """Segment labelled voxels into object instances and rooms.

    Parameters
    ----------
    voxels : labelled voxel nodes (world frame, one lattice; see :class:`VoxelLabels`).
    cfg : the :class:`SegmentConfig` (method, DBSCAN parameters, noise rule, room partition).
    prior : per-category footprint sizes for the default method (built-in typical sizes if None;
        the product passes :func:`~clr3d_core.segment.prior.default_prior`, the shipped one),
        re-expressed for the voxels' cell (:meth:`~clr3d_core.segment.prior.SizePrior.at_voxel`).
        Where the voxels carry a label confidence, the default method then drops instances
        below ``cfg.min_confidence`` but the most confident one of each label
        (:func:`~clr3d_core.segment.confidence.drop_unsure`); last, instances of different
        labels whose boxes overlap by ``cfg.label_overlap`` IoU become one
        (:func:`~clr3d_core.segment.overlap.merge_overlapping`).

    Returns
    -------
    Segmentation with instances (ids 0..n-1, ``room`` set when a floor plan exists) and rooms
    (ids 0..r-1; none when no floor voxel is labelled).
    """
    cfg = SegmentConfig() if cfg is None else cfg
    instances, dropped = segment_instances(voxels, cfg, prior, cancel=cancel)
    instances, unsure = drop_unsure(voxels, instances, cfg)
    dropped += unsure
    instances, _ = merge_overlapping(instances, voxels.points, voxels.voxel_size, cfg)
    plan = floor_plan(voxels, cfg)
    if plan is None:
        return Segmentation(cfg.method, tuple(instances), (), None, dropped)
    instances = assign_rooms(plan, voxels, instances)
    rooms = rooms_from_plan(plan, instances)
    return Segmentation(cfg.method, tuple(instances), tuple(rooms), plan, dropped)
