"""A frozen field's density as one dense volume, for fast lookups without gradients.

Training needs gradients with respect to the flat tables (:func:`~clr3d_core.field.grid.lookup`);
stages that only read a fitted field (feature fusion) do not, and one ``grid_sample`` of the
raw density volume per batch of points costs a fraction of the 8-corner gather and the subset
copies of the training path.

The volume follows :mod:`clr3d_core.field.grid`: a ``(nx, ny, nz)`` table in C order becomes a
``(1, 1, nx, ny, nz)`` tensor, so ``grid_sample``'s ``(x, y, z)`` grid coordinates are the node
indices ``(iz, iy, ix)`` scaled to ``[-1, 1]`` with ``align_corners=True`` (node 0 at -1, node
``n - 1`` at +1) — the same trilinear interpolation between nodes as the training lookup.
Samples are skipped as rendering skips them (``RadianceField.occupied_at``): outside the grid
box, or with their nearest node unoccupied, alpha is 0.
"""

from __future__ import annotations

from .grid import nearest_rows
from .render import _transmittance


class DensityVolume:
    """Raw density and occupancy of ``field`` on ``device`` (a snapshot: later training is not
    seen).

    Parameters
    ----------
    field : a :class:`~clr3d_core.field.model.RadianceField`.
    device : where lookups run (default: the field's device).
    """

    def __init__(self, field, device=None) -> None:
        import torch

        g = field.geometry
        self.geometry = g
        self.shift = float(field.shift)
        dev = torch.device(device) if device is not None else field.density.device
        with torch.no_grad():
            raw = field.density.detach()[:, 0].to(dev, torch.float32)
            self.density = raw.reshape(1, 1, *g.shape).contiguous()
            self.occupancy = field.occupancy.to(dev).clone()
        self.device = dev
        self._origin = torch.tensor(g.origin, dtype=torch.float32, device=dev)
        self._upper = torch.tensor([s - 1 for s in g.shape], dtype=torch.float32, device=dev)

    def alpha(self, points, step_voxels):
        """(n,) alpha of samples at world ``points`` (n, 3) over ``step_voxels`` (n,) voxels."""
        import torch
        import torch.nn.functional as F

        rows, inside = nearest_rows(self.geometry, points)
        u = (points - self._origin) / self.geometry.voxel_size
        grid = (u * (2.0 / self._upper) - 1.0).flip(1).reshape(1, -1, 1, 1, 3)
        raw = F.grid_sample(self.density, grid, mode="bilinear", padding_mode="border",
                            align_corners=True).reshape(-1)
        a = -torch.expm1(-F.softplus(raw + self.shift) * step_voxels)
        return torch.where(inside & self.occupancy[rows], a, torch.zeros_like(a))

    def weights(self, origins, dirs, t, step_m):
        """(R, S) rendering weights of samples ``t`` (R, S) along rays ``origins``, ``dirs``
        (R, 3) standing for metric lengths ``step_m`` (R, S); the same compositing as
        :func:`~clr3d_core.field.render.composite`."""
        r, s = t.shape
        pts = (origins[:, None, :] + dirs[:, None, :] * t[..., None]).reshape(-1, 3)
        alpha = self.alpha(pts, step_m.reshape(-1) / self.geometry.voxel_size).view(r, s)
        return alpha * _transmittance(alpha)[:, :-1]

    def nearest_rows(self, points):
        """(n,) int64 flat-table rows of the node nearest to each world point (clamped to the
        grid)."""
        return nearest_rows(self.geometry, points)[0]
