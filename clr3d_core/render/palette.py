"""Fixed colours of the renderer: label palette, structure tones, heat ramp and depth ramp.

Every colour is deterministic: label ``k`` has the same colour in every picture, scene and run,
so a legend read once stays true. Colours are (3,) uint8 RGB.
"""

from __future__ import annotations

import colorsys

import numpy as np

UNLABELLED_RGB = (150, 150, 150)
"""Grey of surfaces without a label (id -1) and of hidden-but-drawn things."""

BACKGROUND_RGB = (28, 30, 36)
"""Where a ray hits nothing."""

# 20 well-separated colours (hand-picked from distinct hue families, light and dark variants);
# labels 0..19 take them in order, later labels continue with golden-ratio hue steps.
_BASE = np.array([
    (230, 25, 75), (60, 180, 75), (255, 200, 25), (0, 130, 200), (245, 130, 48),
    (145, 30, 180), (70, 240, 240), (240, 50, 230), (170, 210, 60), (250, 170, 190),
    (0, 128, 128), (200, 160, 255), (170, 110, 40), (255, 250, 160), (128, 0, 0),
    (120, 255, 190), (128, 128, 0), (255, 215, 180), (0, 0, 128), (100, 100, 255),
], dtype=np.uint8)

STRUCTURE_RGB = {
    "wall": (196, 190, 178), "floor": (140, 120, 100), "ceiling": (225, 225, 230),
    "door": (120, 80, 50), "window": (130, 180, 220),
}
"""Muted tones of the building's own concepts, so that objects stand out against them."""


def label_color(label: int) -> tuple[int, int, int]:
    """The colour of label id ``label`` (>= 0); ``UNLABELLED_RGB`` for a negative id."""
    k = int(label)
    if k < 0:
        return UNLABELLED_RGB
    if k < len(_BASE):
        return tuple(int(c) for c in _BASE[k])
    hue = (k * 0.6180339887) % 1.0
    value = 0.95 if k % 2 else 0.7
    return tuple(int(round(255 * c)) for c in colorsys.hsv_to_rgb(hue, 0.75, value))


def label_colors(labels: np.ndarray) -> np.ndarray:
    """(n,) int label ids -> (n, 3) uint8 colours (see :func:`label_color`)."""
    labels = np.asarray(labels, dtype=np.int64).reshape(-1)
    uniq, inv = np.unique(labels, return_inverse=True)
    table = np.array([label_color(k) for k in uniq], dtype=np.uint8).reshape(-1, 3)
    return table[inv]


def concept_color(index: int, name: str) -> tuple[int, int, int]:
    """The colour of concept ``index`` named ``name``: a structure tone for wall, floor, ceiling,
    door and window, else the label palette's colour of ``index``."""
    return STRUCTURE_RGB.get(name, label_color(index)) if index >= 0 else UNLABELLED_RGB


def heat_colors(heat: np.ndarray) -> np.ndarray:
    """(...,) float heat in [0, 1] -> (..., 3) float32 RGB on a red (0) to yellow (1) ramp."""
    h = np.clip(np.asarray(heat, dtype=np.float32), 0.0, 1.0)
    return np.stack([np.full_like(h, 255.0), 255.0 * h, np.zeros_like(h)], axis=-1)


# depth ramp: (position in [0, 1], RGB) from near (dark blue) to far (yellow)
_DEPTH_STOPS = np.array([[0.0, 48, 18, 59], [0.25, 50, 110, 230], [0.5, 30, 200, 160],
                         [0.75, 200, 220, 50], [1.0, 250, 250, 170]])


def depth_ramp(t: np.ndarray) -> np.ndarray:
    """(...,) float position in [0, 1] (0 near, 1 far) -> (..., 3) uint8 on the depth ramp."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    rgb = np.stack([np.interp(t, _DEPTH_STOPS[:, 0], _DEPTH_STOPS[:, c]) for c in (1, 2, 3)],
                   axis=-1)
    return np.rint(rgb).astype(np.uint8)
