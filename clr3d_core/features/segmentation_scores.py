"""2D segmentation by text embeddings, and its scores (mIoU, pixel accuracy).

A feature map segments an image against a vocabulary: each pixel takes the label whose text
embedding has the highest dot product with the pixel's feature. Maps coarser than the image are
scored at full image resolution (the per-label scores are resampled bilinearly, then argmax).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .labelled_frames import IGNORE, LabelledFrame


def label_map(features: np.ndarray, text: np.ndarray, out_hw: tuple[int, int]) -> np.ndarray:
    """Per-pixel argmax over labels.

    features : (h, w, D) float pixel features.
    text : (K, D) float text embeddings of the K labels.
    out_hw : (H, W) size of the returned map.
    Returns (H, W) int64 label indices in 0..K-1.
    """
    import torch
    from torch.nn import functional as F

    f = torch.as_tensor(np.asarray(features, np.float32))
    t = torch.as_tensor(np.asarray(text, np.float32))
    scores = torch.einsum("hwd,kd->khw", f, t)[None]
    if tuple(scores.shape[-2:]) != tuple(out_hw):
        scores = F.interpolate(scores, size=tuple(out_hw), mode="bilinear", align_corners=False)
    return scores[0].argmax(0).numpy().astype(np.int64)


def confusion(pred: np.ndarray, target: np.ndarray, n: int) -> np.ndarray:
    """(n, n) int64 counts [true, predicted] over pixels whose target is not IGNORE."""
    keep = target != IGNORE
    idx = target[keep].astype(np.int64) * n + pred[keep].astype(np.int64)
    return np.bincount(idx, minlength=n * n).reshape(n, n)


@dataclass(frozen=True)
class SegmentationScores:
    """Scores of a 2D segmentation.

    miou : mean IoU over the labels present in the ground truth.
    pixel_accuracy : fraction of labelled pixels with the right label.
    per_category : label -> IoU (labels present in the ground truth only).
    """

    miou: float
    pixel_accuracy: float
    per_category: dict[str, float] = field(default_factory=dict)
    frames: int = 0

    def to_dict(self) -> dict:
        return {"miou": self.miou, "pixel_accuracy": self.pixel_accuracy,
                "per_category": dict(self.per_category), "frames": self.frames}


def scores_from_confusion(conf: np.ndarray, vocabulary: Sequence[str],
                          frames: int = 0) -> SegmentationScores:
    """mIoU, pixel accuracy and per-label IoU of a confusion matrix [true, predicted]."""
    conf = np.asarray(conf, np.float64)
    tp = np.diag(conf)
    truth, predicted = conf.sum(1), conf.sum(0)
    present = truth > 0
    iou = tp / np.maximum(truth + predicted - tp, 1)
    per = {vocabulary[i]: round(float(iou[i]), 4) for i in np.flatnonzero(present)}
    miou = float(iou[present].mean()) if present.any() else 0.0
    acc = float(tp.sum() / max(conf.sum(), 1))
    return SegmentationScores(miou, acc, per, frames)


def score_frames(features_of: Callable[[LabelledFrame], np.ndarray], text: np.ndarray,
                 vocabulary: Sequence[str], frames: Sequence[LabelledFrame]) -> SegmentationScores:
    """Segment every frame against ``vocabulary`` and score it.

    features_of : a frame (its (H, W, 3) uint8 image and camera) -> (h, w, D) pixel features
        (any h, w).
    text : (K, D) embeddings of ``vocabulary`` (K labels).
    """
    return score_and_pool(features_of, text, vocabulary, frames)[0]


def score_and_pool(features_of: Callable[[LabelledFrame], np.ndarray], text: np.ndarray,
                   vocabulary: Sequence[str], frames: Sequence[LabelledFrame]
                   ) -> tuple[SegmentationScores, dict[str, np.ndarray]]:
    """:func:`score_frames`, plus each label's mean pixel feature.

    Returns the scores and label -> (D,) float32 unit mean feature of the pixels carrying that
    label (pooled at the feature map's resolution, labels sampled at cell centres).
    """
    n = len(vocabulary)
    conf = np.zeros((n, n), np.int64)
    sums: np.ndarray | None = None
    for f in frames:
        feats = np.asarray(features_of(f), np.float32)
        target = f.label_index(vocabulary)
        pred = label_map(feats, text, f.image.shape[:2])
        conf += confusion(pred, target, n)
        h, w, d = feats.shape
        H, W = target.shape
        rows = np.minimum(((np.arange(h) + 0.5) * H / h).astype(int), H - 1)
        cols = np.minimum(((np.arange(w) + 0.5) * W / w).astype(int), W - 1)
        cell = target[rows][:, cols].reshape(-1)
        keep = cell != IGNORE
        if sums is None:
            sums = np.zeros((n, d), np.float64)
        np.add.at(sums, cell[keep], feats.reshape(-1, d)[keep])
    pooled = {}
    if sums is not None:
        norms = np.linalg.norm(sums, axis=1)
        for i in np.flatnonzero(norms > 0):
            pooled[vocabulary[i]] = (sums[i] / norms[i]).astype(np.float32)
    return scores_from_confusion(conf, vocabulary, len(frames)), pooled
