"""Image and depth metrics of rendered views against the frames they should reproduce."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import FieldConfig
from .frames import FrameData


def psnr(pred: np.ndarray, target: np.ndarray) -> float:
    """PSNR in dB of ``pred`` against ``target``, both float in [0, 1] of the same shape."""
    mse = float(np.mean((np.asarray(pred, np.float64) - np.asarray(target, np.float64)) ** 2))
    return float("inf") if mse == 0 else -10.0 * np.log10(mse)


@dataclass(frozen=True)
class ViewMetrics:
    """Mean PSNR (dB) over frames and median absolute depth error (metres) over valid pixels.

    ``depth_err_median_m`` is NaN when the frames have no depth; both are NaN for no frames.
    """

    psnr: float
    depth_err_median_m: float
    n_frames: int

    def to_dict(self, prefix: str) -> dict:
        return {f"psnr_{prefix}": _num(self.psnr),
                f"depth_err_{prefix}_m" if prefix != "heldout" else "depth_err_median_m":
                    _num(self.depth_err_median_m),
                f"n_{prefix}": self.n_frames}


def _num(x: float):
    return None if not np.isfinite(x) else round(float(x), 4)


def view_metrics(renders, data: FrameData, indices) -> ViewMetrics:
    """Compare ``renders`` (a list of (rgb (H, W, 3) [0, 1], depth (H, W)) per frame) with the
    frames ``indices`` of ``data``."""
    indices = list(indices)
    if not indices:
        return ViewMetrics(float("nan"), float("nan"), 0)
    scores, errs = [], []
    for (rgb, depth), i in zip(renders, indices):
        scores.append(psnr(rgb, data.images[i].astype(np.float32) / 255.0))
        if data.depth is not None:
            gt = data.depth[i]
            ok = gt > 0
            errs.append(np.abs(depth[ok] - gt[ok]))
    err = float(np.median(np.concatenate(errs))) if errs and sum(map(len, errs)) else float("nan")
    return ViewMetrics(float(np.mean(scores)), err, len(indices))


def evaluate_field(field, data: FrameData, indices, cfg: FieldConfig, guide=None) -> ViewMetrics:
    """Render the frames ``indices`` of ``data`` with ``field`` and score them."""
    from .views import SurfaceGuide, render_camera

    indices = list(indices)
    if not indices:
        return ViewMetrics(float("nan"), float("nan"), 0)
    if guide is None:
        guide = SurfaceGuide(field)
    h, w = data.hw
    renders = []
    for i in indices:
        out = render_camera(field, data.K[i], data.c2w[i], h, w, cfg, guide)
        renders.append((out.rgb, out.depth))
    return view_metrics(renders, data, indices)
