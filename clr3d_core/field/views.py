"""Rendering whole cameras: RGB, depth and accumulated opacity images.

Marching every ray through a room is slow on a CPU, so a camera is rendered in two passes: the
field's iso-surface (:func:`~clr3d_core.field.mesh.extract_mesh`) is ray-cast with Open3D to find
where each ray meets the surface, then the volume is rendered in a band around that depth
(:func:`~clr3d_core.field.render.render_band`). Rays that miss the iso-surface are marched whole
(:func:`~clr3d_core.field.render.render_march`). ``guided=False`` marches every ray.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from .config import FieldConfig
from .frames import camera_rays

log = logging.getLogger(__name__)


@dataclass
class CameraImages:
    """rgb (H, W, 3) float32 in [0, 1]; depth (H, W) float32 metres along camera z; acc (H, W)."""

    rgb: np.ndarray
    depth: np.ndarray
    acc: np.ndarray


class SurfaceGuide:
    """Ray-casts the iso-surface of a field to place the rendering band (built once per field).

    A field without an iso-surface yet (``mesh`` None) guides nothing: every ray is marched.
    """

    def __init__(self, field, level: float | None = None) -> None:
        import open3d as o3d

        from ..errors import SceneError
        from .mesh import DEFAULT_LEVEL, extract_mesh

        self._scene = None
        try:
            self.mesh = extract_mesh(field, DEFAULT_LEVEL if level is None else level)
        except SceneError as exc:
            log.info("rendering without a surface guide: %s", exc)
            self.mesh = None
            return
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(o3d.core.Tensor(self.mesh.vertices.astype(np.float32)),
                                  o3d.core.Tensor(self.mesh.faces.astype(np.uint32)))

    def hit_depth(self, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """(R,) float32 depth ``t`` of the first surface hit (inf on a miss); dirs unnormalised."""
        import open3d as o3d

        if self._scene is None:
            return np.full(len(origins), np.inf, np.float32)
        rays = np.concatenate([origins, dirs], 1).astype(np.float32)
        ans = self._scene.cast_rays(o3d.core.Tensor(rays))
        return ans["t_hit"].numpy()


def render_camera(field, K: np.ndarray, c2w: np.ndarray, height: int, width: int,
                  cfg: FieldConfig, guide: SurfaceGuide | None = None, guided: bool = True,
                  chunk: int = 16384) -> CameraImages:
    """Render one pinhole camera (K (3, 3), OpenCV c2w (4, 4)) of ``height`` x ``width`` pixels.

    ``guide`` is reused between cameras of the same field; one is built when ``guided`` and none
    is given.
    """
    import torch

    from .render import render_band, render_march

    if guided and guide is None:
        guide = SurfaceGuide(field)
    dev = field.density.device
    o, d = camera_rays(K, c2w, height, width)
    n = len(o)
    rgb = torch.zeros(n, 3)
    depth = torch.zeros(n)
    acc = torch.zeros(n)
    if guided:
        hit = torch.from_numpy(guide.hit_depth(o.numpy(), d.numpy()))
        hit_mask = torch.isfinite(hit)
    else:
        hit = torch.full((n,), float("inf"))
        hit_mask = torch.zeros(n, dtype=torch.bool)
    step_m = cfg.step_ratio * field.geometry.voxel_size
    with torch.no_grad():
        for mask, banded in ((hit_mask, True), (~hit_mask, False)):
            idx = mask.nonzero().squeeze(1)
            per = chunk if banded else max(chunk // 16, 256)
            for start in range(0, len(idx), per):
                sel = idx[start:start + per]
                oo, dd = o[sel].to(dev), d[sel].to(dev)
                if banded:
                    out = render_band(field, oo, dd, hit[sel].to(dev), cfg.band,
                                      cfg.band_samples, False, cfg.background,
                                      cfg.fast_alpha_threshold)
                else:
                    out = render_march(field, oo, dd, step_m, cfg.near, cfg.far, False,
                                       cfg.background, cfg.fast_alpha_threshold)
                rgb[sel] = out.rgb.cpu()
                depth[sel] = out.depth.cpu()
                acc[sel] = out.acc.cpu()
    return CameraImages(rgb.reshape(height, width, 3).numpy(), depth.reshape(height, width).numpy(),
                        acc.reshape(height, width).numpy())
