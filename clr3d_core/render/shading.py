"""Stateless picture operations of the renderer: headlight shading, dimming, outlines, heat.

Pictures are (H, W, 3) float32 RGB in [0, 255] until the renderer rounds them to uint8; masks
are (H, W) bool.
"""

from __future__ import annotations

import numpy as np

from .palette import heat_colors


def headlight(normals: np.ndarray, directions: np.ndarray, ambient: float,
              diffuse: float) -> np.ndarray:
    """(H, W) float32 brightness ``ambient + diffuse * |n . d|`` of a light at the camera.

    normals : (H, W, 3) unit face normals, world frame; directions : (H, W, 3) ray directions
    (any length). Faces are lit from whichever side the camera sees.
    """
    d = directions / np.maximum(np.linalg.norm(directions, axis=-1, keepdims=True), 1e-12)
    cos = np.abs(np.einsum("hwc,hwc->hw", normals, d))
    return (ambient + diffuse * cos).astype(np.float32)


def dimmed(image: np.ndarray, brightness: float, saturation: float) -> np.ndarray:
    """``image`` (H, W, 3) float with its saturation scaled by ``saturation`` (0 grey, 1 as is)
    and its brightness by ``brightness``."""
    grey = 0.299 * image[..., 0] + 0.587 * image[..., 1] + 0.114 * image[..., 2]
    mixed = grey[..., None] + (image - grey[..., None]) * saturation
    return mixed * brightness


def label_edges(labels: np.ndarray, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Where a label image changes, as a band about ``2 * radius`` pixels wide.

    labels : (H, W) int64, -1 for "no label". Returns the (H, W) bool band of pixels within
    ``radius`` of a change next to a labelled pixel, and (H, W) int64 the label each band pixel
    belongs to (the largest label in its neighbourhood; -1 off the band).
    """
    from scipy import ndimage

    r = max(int(radius), 1)
    band = np.zeros(labels.shape, bool)
    owner = np.full(labels.shape, -1, np.int64)
    rows, cols = np.nonzero(labels >= 0)
    if len(rows) == 0:
        return band, owner
    # only the labelled pixels' bounding box (grown by the radius) can hold the band
    r0, r1 = max(rows.min() - r, 0), min(rows.max() + r + 1, labels.shape[0])
    c0, c1 = max(cols.min() - r, 0), min(cols.max() + r + 1, labels.shape[1])
    crop = labels[r0:r1, c0:c1]
    hi = ndimage.maximum_filter(crop, size=2 * r + 1, mode="nearest")
    lo = ndimage.minimum_filter(crop, size=2 * r + 1, mode="nearest")
    inner = (hi != lo) & (hi >= 0)
    band[r0:r1, c0:c1] = inner
    owner[r0:r1, c0:c1] = np.where(inner, hi, -1)
    return band, owner


def heat_overlay(image: np.ndarray, heat: np.ndarray, alpha: float) -> np.ndarray:
    """``image`` (H, W, 3) float blended with the red-yellow ramp of ``heat`` (H, W) in [0, 1];
    the overlay's opacity is ``alpha * heat`` (no heat leaves the picture as it is)."""
    a = (alpha * np.clip(heat, 0.0, 1.0))[..., None].astype(np.float32)
    return image * (1.0 - a) + heat_colors(heat) * a
