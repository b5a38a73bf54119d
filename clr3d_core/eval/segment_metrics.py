"""Scores of a segmentation against ground truth: counts, instance AP@0.5, room IoU.

Boxes are axis-aligned, world frame, metres. A predicted instance's box is the box of its voxel
nodes grown by half a voxel on every side (a node stands for the cube around it). Instance AP
ranks the predictions of a category by their number of voxels (the methods give no confidence).
"""

from __future__ import annotations

import numpy as np

from ..segment.overlap import box_iou

__all__ = ["average_precision", "box_iou", "boxes_touch", "match_detections",
           "rasterise_polygon", "room_ious"]


def boxes_touch(b_min: np.ndarray, b_max: np.ndarray, tol: float) -> bool:
    """Whether any two of the boxes (n, 3) come within ``tol`` metres of each other on every
    axis (they touch or overlap)."""
    b_min, b_max = np.asarray(b_min, float), np.asarray(b_max, float)
    for i in range(len(b_min)):
        for j in range(i + 1, len(b_min)):
            if np.all(b_min[i] <= b_max[j] + tol) and np.all(b_min[j] <= b_max[i] + tol):
                return True
    return False


def match_detections(iou: np.ndarray, order: np.ndarray, thresh: float = 0.5) -> np.ndarray:
    """(n_pred,) bool true positives: predictions in ``order`` greedily take the unmatched ground
    truth of highest IoU (``iou`` (n_pred, n_gt)) when it reaches ``thresh``."""
    tp = np.zeros(iou.shape[0], bool)
    taken = np.zeros(iou.shape[1], bool)
    for p in order:
        if iou.shape[1] == 0:
            break
        cand = np.where(taken, -1.0, iou[p])
        g = int(cand.argmax())
        if cand[g] >= thresh:
            tp[p] = True
            taken[g] = True
    return tp


def average_precision(scores: np.ndarray, tp: np.ndarray, n_gt: int) -> float | None:
    """All-point interpolated AP of detections (``scores``, ``tp`` flags) against ``n_gt``
    ground-truth instances; None when there is no ground truth."""
    if n_gt == 0:
        return None
    if len(scores) == 0:
        return 0.0
    order = np.argsort(-np.asarray(scores), kind="stable")
    hits = np.asarray(tp, float)[order]
    ctp = np.cumsum(hits)
    recall = ctp / n_gt
    precision = ctp / np.arange(1, len(hits) + 1)
    mrec = np.r_[0.0, recall, 1.0]
    mpre = np.r_[0.0, precision, 0.0]
    for i in range(len(mpre) - 2, -1, -1):
        mpre[i] = max(mpre[i], mpre[i + 1])
    idx = np.flatnonzero(mrec[1:] != mrec[:-1])
    return float(np.sum((mrec[idx + 1] - mrec[idx]) * mpre[idx + 1]))


def rasterise_polygon(polygon, origin, cell: float, shape) -> np.ndarray:
    """(nx, ny) bool cells whose centres (``origin + (i, j) * cell``) lie inside ``polygon``
    (n, 2) world xy."""
    from skimage.draw import polygon as draw_polygon

    p = (np.asarray(polygon, float) - np.asarray(origin)) / cell
    mask = np.zeros(shape, bool)
    rr, cc = draw_polygon(p[:, 0], p[:, 1], shape)
    mask[rr, cc] = True
    return mask


def room_ious(plan, gt_rooms) -> tuple[np.ndarray, list[float]]:
    """Room IoU of a floor plan against ground-truth rooms.

    Returns (n_pred, n_gt) IoU matrix on the plan's raster and, per ground-truth room, the IoU of
    the predicted room matched to it one-to-one (Hungarian on IoU; 0 when unmatched).
    """
    from scipy.optimize import linear_sum_assignment

    gt_masks = [rasterise_polygon(r.floor_polygon, plan.origin, plan.cell_size, plan.rooms.shape)
                for r in gt_rooms]
    n_pred = int(plan.rooms.max(initial=-1)) + 1
    iou = np.zeros((n_pred, len(gt_masks)))
    for p in range(n_pred):
        pm = plan.rooms == p
        for g, gm in enumerate(gt_masks):
            union = (pm | gm).sum()
            iou[p, g] = (pm & gm).sum() / union if union else 0.0
    per_gt = [0.0] * len(gt_masks)
    if n_pred and gt_masks:
        rows, cols = linear_sum_assignment(-iou)
        for r, c in zip(rows, cols):
            per_gt[c] = float(iou[r, c])
    return iou, per_gt
