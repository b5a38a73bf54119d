"""One object under two labels: instances whose boxes overlap too much to be two objects.

Learnt labels read parts of one object as a neighbouring category: a dresser's drawers as a
desk, a cabinet's doors as a bookshelf, a sofa's seat as a bed. Each such part becomes an
instance of its own that lies inside the object's box, so "is there a desk?" and "how many
desks?" see a desk that is not there. Two distinct objects hardly ever share much of their
boxes: on 77 generated scenes (single rooms and multi-room scenes of four datasets) no two
ground-truth objects overlapped by more than 0.09 box IoU (a laptop on a coffee table),
while perceived boxes, widened by labels that bleed across a contact, reached 0.33 (a lamp on
a nightstand). So instances of different labels whose boxes overlap by at least
``SegmentConfig.label_overlap`` IoU are taken as one object (:func:`merge_overlapping`): the
one with fewer nodes joins the other and takes its label, the largest overlap first, until no
such pair is left.

How it was chosen (the instances of :func:`~.instances.segment_instances` on the lseg labels of
28 generated training and validation scenes, 16 single rooms and 12 multi-room scenes, each
matched to the ground-truth object its box overlaps most): of the 13 pairs of instances of
different labels that overlapped by at least 0.4, all 13 were one ground-truth object; the one with more nodes had
the right label in 8 of them, the smaller one in 2, neither in 3. At 0.25 there were 27 pairs,
3 of them two real objects. Together with the cut of floor read under an object's label
(:mod:`.instances`), exact-count accuracy on those scenes rose from 0.524 to 0.607 (single
rooms) and from 0.362 to 0.415 (multi-room scenes).
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from .config import SegmentConfig
from .structures import Instance

log = logging.getLogger(__name__)


def box_iou(a_min: np.ndarray, a_max: np.ndarray, b_min: np.ndarray, b_max: np.ndarray
            ) -> np.ndarray:
    """(n, m) 3D IoU of boxes a (n, 3) min / max corners and boxes b (m, 3)."""
    a_min, a_max = np.asarray(a_min, float).reshape(-1, 3), np.asarray(a_max, float).reshape(-1, 3)
    b_min, b_max = np.asarray(b_min, float).reshape(-1, 3), np.asarray(b_max, float).reshape(-1, 3)
    lo = np.maximum(a_min[:, None], b_min[None])
    hi = np.minimum(a_max[:, None], b_max[None])
    inter = np.clip(hi - lo, 0, None).prod(-1)
    va = np.clip(a_max - a_min, 0, None).prod(-1)
    vb = np.clip(b_max - b_min, 0, None).prod(-1)
    union = va[:, None] + vb[None] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def merge_overlapping(instances: list[Instance], points: np.ndarray, voxel: float,
                      cfg: SegmentConfig) -> tuple[list[Instance], int]:
    """Merge instances of different labels that overlap by at least ``cfg.label_overlap`` box
    IoU (module docstring); the pair with the largest overlap first, the instance with fewer
    nodes joining the other (ties: the lower id stays).

    instances : ids 0..n-1; points : (M, 3) world positions of the nodes their ``nodes`` index;
    voxel : lattice cell, metres (boxes are node-centre extents, grown by half a cell).
    Returns (instances renumbered 0..k-1 in their order, number merged away). Off (everything
    back as it was) for the ``dbscan`` method and ``label_overlap`` 0.
    """
    if cfg.method != "default" or cfg.label_overlap <= 0 or len(instances) < 2:
        return list(instances), 0
    items = list(instances)
    merged = 0
    while True:
        lo = np.array([i.box_min for i in items]) - voxel / 2.0
        hi = np.array([i.box_max for i in items]) + voxel / 2.0
        iou = box_iou(lo, hi, lo, hi)
        labels = np.array([i.label for i in items])
        iou[labels[:, None] == labels[None, :]] = 0.0
        a, b = np.unravel_index(int(np.argmax(iou)), iou.shape)
        if iou[a, b] < cfg.label_overlap:
            break
        keep, gone = sorted((items[a], items[b]), key=lambda i: (-i.n_voxels, i.id))
        nodes = np.union1d(keep.nodes, gone.nodes)
        pts = points[nodes]
        log.debug("%s instance %d joins %s instance %d (box IoU %.2f)", gone.label, gone.id,
                  keep.label, keep.id, iou[a, b])
        joined = replace(keep, nodes=nodes, box_min=tuple(float(v) for v in pts.min(0)),
                         box_max=tuple(float(v) for v in pts.max(0)))
        items = [joined if i is keep else i for i in items if i is not gone]
        merged += 1
    if merged:
        log.info("merged %d instances into overlapping instances of another label", merged)
    return [replace(inst, id=k) for k, inst in enumerate(items)], merged
