"""The radiance field: a density grid and a colour grid on one :class:`GridGeometry`.

* **Density** is post-activated (DVGO): the raw grid is interpolated trilinearly first, then
  ``sigma = softplus(raw + shift)``, in units of 1 / voxel length; a step of ``s`` voxels has
  ``alpha = 1 - exp(-sigma * s)``. ``shift = log(1 / (1 - alpha_init) - 1)`` so that a raw value
  of 0 gives ``alpha_init`` over one voxel.
* **Colour** is either a direct RGB grid (``sigmoid`` of 3 interpolated channels) or DVGO's
  low-dimensional grid + small MLP of the features and the view direction; the MLP output is
  added to the first three channels before the sigmoid, so an MLP field can be initialised like
  an RGB one (the MLP's last layer starts at zero).
* **Occupancy** is a boolean per node: samples whose 8 corners are all unoccupied are skipped.

Tables are flat ``(n_nodes, C)`` float32 tensors in the row order of :mod:`.grid`.
"""

from __future__ import annotations

import math

import numpy as np

from .config import FieldConfig
from .grid import Corners, GridGeometry, lookup, nearest_rows, upsample_table

_N_FREQ = 4  # view-direction positional-encoding frequencies of the colour MLP


def _torch():
    import torch

    return torch


def softplus_shift(alpha_init: float) -> float:
    """DVGO's shift: ``softplus(0 + shift)`` gives ``alpha_init`` over one voxel."""
    return math.log(1.0 / (1.0 - alpha_init) - 1.0)


def inverse_softplus(y):
    """Inverse of softplus for a tensor ``y`` > 0."""
    torch = _torch()
    return y + torch.log(-torch.expm1(-y))


def _build_module():
    torch = _torch()
    nn = torch.nn

    class RadianceField(nn.Module):
        """Density + colour grids (see the module docstring).

        Parameters
        ----------
        geometry : where the grids sit (``n_nodes`` rows each).
        cfg : the field configuration (colour mode, alpha_init, ...).
        """

        def __init__(self, geometry: GridGeometry, cfg: FieldConfig) -> None:
            super().__init__()
            self.geometry = geometry
            self.colour_mode = cfg.colour_mode
            self.shift = softplus_shift(cfg.alpha_init)
            n = geometry.n_nodes
            c = 3 if cfg.colour_mode == "rgb" else cfg.colour_dim
            self.density = nn.Parameter(torch.zeros(n, 1))
            self.colour = nn.Parameter(torch.zeros(n, c))
            self.register_buffer("occupancy", torch.ones(n, dtype=torch.bool))
            self.mlp = None
            if cfg.colour_mode == "mlp":
                in_dim = c + 3 + 3 * 2 * _N_FREQ
                self.mlp = nn.Sequential(nn.Linear(in_dim, cfg.mlp_width), nn.ReLU(inplace=True),
                                         nn.Linear(cfg.mlp_width, cfg.mlp_width),
                                         nn.ReLU(inplace=True), nn.Linear(cfg.mlp_width, 3))
                nn.init.zeros_(self.mlp[-1].weight)
                nn.init.zeros_(self.mlp[-1].bias)

        # --- density -------------------------------------------------------------------------
        def sigma(self, raw):
            """Activated density (1 / voxel length) of interpolated raw values."""
            return torch.nn.functional.softplus(raw + self.shift)

        def alpha(self, c: Corners, step_voxels):
            """(n,) alpha of samples at corners ``c`` over steps of ``step_voxels`` (n,) voxels."""
            raw = lookup(self.density, c)[:, 0]
            a = 1.0 - torch.exp(-self.sigma(raw) * step_voxels)
            return torch.where(c.inside, a, torch.zeros_like(a))

        def node_sigma(self):
            """(nx, ny, nz) activated density at the nodes (no gradient)."""
            with torch.no_grad():
                return self.sigma(self.density[:, 0]).reshape(self.geometry.shape)

        # --- colour --------------------------------------------------------------------------
        def rgb(self, c: Corners, viewdirs=None):
            """(n, 3) colour in [0, 1] of samples at corners ``c``; ``viewdirs`` (n, 3) unit."""
            feat = lookup(self.colour, c)
            logits = feat[:, :3]
            if self.mlp is not None:
                if viewdirs is None:
                    viewdirs = torch.zeros(len(feat), 3, device=feat.device)
                logits = logits + self.mlp(torch.cat([feat, _encode_dirs(viewdirs)], 1))
            return torch.sigmoid(logits)

        # --- occupancy -----------------------------------------------------------------------
        def occupied(self, c: Corners):
            """(n,) bool: some corner of the sample is an occupied node."""
            return self.occupancy[c.rows].any(dim=1)

        def occupied_at(self, points):
            """(n,) bool: world points (n, 3) inside the grid whose nearest node is occupied.

            This is what rendering skips by, before any corner is computed. The mask is
            dilated by one node (:meth:`update_occupancy`), and every corner of a point is
            within one node of its nearest node, so no point with a corner above the
            threshold is skipped.
            """
            rows, inside = nearest_rows(self.geometry, points)
            return inside & self.occupancy[rows]

        def update_occupancy(self, threshold: float, dilate: int = 1) -> float:
            """Mark nodes whose one-voxel alpha exceeds ``threshold`` (dilated); returns the
            occupied fraction."""
            with torch.no_grad():
                alpha = 1.0 - torch.exp(-self.node_sigma())
                occ = (alpha > threshold).float()[None, None]
                if dilate > 0:
                    occ = torch.nn.functional.max_pool3d(occ, 2 * dilate + 1, 1, dilate)
                self.occupancy.copy_(occ.reshape(-1) > 0)
                return float(self.occupancy.float().mean())

        # --- coarse-to-fine ------------------------------------------------------------------
        def _metric_density(self, raw, old_voxel: float, new_voxel: float):
            """Raw values on a grid of spacing ``new_voxel`` with the same density per metre as
            ``raw`` had at spacing ``old_voxel`` (sigma is per voxel length, so halving the
            voxel halves sigma; keeping raw unchanged would double every opacity)."""
            if new_voxel == old_voxel:
                return raw
            sigma = self.sigma(raw) * (new_voxel / old_voxel)
            return inverse_softplus(sigma.clamp_min(1e-30)) - self.shift

        def upsample(self) -> None:
            """Halve the voxel size over the same box (tables interpolated trilinearly; the
            density per metre, hence every rendering, is kept)."""
            old = self.geometry
            with torch.no_grad():
                raw = upsample_table(self.density, old)
                self.density = nn.Parameter(self._metric_density(raw, old.voxel_size,
                                                                 old.voxel_size / 2.0))
                self.colour = nn.Parameter(upsample_table(self.colour, old))
                occ = upsample_table(self.occupancy.float()[:, None], old)[:, 0] > 0
            self.geometry = old.upsampled()
            self.occupancy = occ

        def regrid(self, geometry: GridGeometry) -> None:
            """Move the field onto another grid (tables resampled trilinearly, density per
            metre kept; nodes outside the old box become empty)."""
            from .grid import corners

            new_d, new_c, new_o = [], [], []
            pts = torch.as_tensor(geometry.node_points(), dtype=torch.float32,
                                  device=self.density.device)
            with torch.no_grad():
                for start in range(0, len(pts), 1 << 20):
                    c = corners(self.geometry, pts[start:start + (1 << 20)])
                    d = lookup(self.density, c)
                    d[~c.inside] = -20.0
                    new_d.append(d)
                    new_c.append(lookup(self.colour, c))
                    new_o.append(self.occupied(c) & c.inside)
            with torch.no_grad():
                raw = self._metric_density(torch.cat(new_d), self.geometry.voxel_size,
                                           geometry.voxel_size)
            self.density = nn.Parameter(raw)
            self.colour = nn.Parameter(torch.cat(new_c))
            self.occupancy = torch.cat(new_o)
            self.geometry = geometry

        def occupied_bounds(self, threshold: float) -> np.ndarray | None:
            """(2, 3) world box of the nodes whose one-voxel alpha exceeds ``threshold``."""
            with torch.no_grad():
                alpha = 1.0 - torch.exp(-self.node_sigma())
                ijk = (alpha > threshold).nonzero()
            if len(ijk) == 0:
                return None
            g = self.geometry
            ijk = ijk.cpu().numpy()
            return np.asarray(g.origin) + np.stack([ijk.min(0), ijk.max(0)]) * g.voxel_size

        def total_variation(self):
            """Mean squared difference of neighbouring nodes of density and colour (scalar)."""
            shape = self.geometry.shape
            total = 0.0
            for table in (self.density, self.colour):
                v = table.reshape(*shape, table.shape[1])
                total = total + sum(torch.diff(v, dim=a).pow(2).mean() for a in range(3))
            return total

        def add_total_variation_grad(self, weight: float, slab_values: int = 1 << 21) -> None:
            """Add ``weight`` times the gradient of :meth:`total_variation` to the tables'
            ``.grad``, computed directly in slabs along x of about ``slab_values`` values (no
            autograd graph: on a house-sized grid the graph's full-size temporaries cost more
            than rendering the rays)."""
            nx, ny, nz = self.geometry.shape
            with torch.no_grad():
                for table in (self.density, self.colour):
                    c = table.shape[1]
                    if table.grad is None:
                        table.grad = torch.zeros_like(table)
                    v = table.detach().view(nx, ny, nz, c)
                    g = table.grad.view(nx, ny, nz, c)
                    per_axis = [2.0 * weight / ((n - 1) * (nx * ny * nz // n) * c)
                                for n in (nx, ny, nz)]
                    slab = max(1, slab_values // (ny * nz * c))
                    for x0 in range(0, nx, slab):
                        x1 = min(x0 + slab, nx)
                        vs, gs = v[x0:x1], g[x0:x1]
                        for a, n in ((1, ny), (2, nz)):
                            d = torch.diff(vs, dim=a).mul_(per_axis[a])
                            gs.narrow(a, 1, n - 1).add_(d)
                            gs.narrow(a, 0, n - 1).sub_(d)
                        x1 = min(x1, nx - 1)
                        if x1 > x0:
                            d = (v[x0 + 1:x1 + 1] - v[x0:x1]).mul_(per_axis[0])
                            g[x0 + 1:x1 + 1].add_(d)
                            g[x0:x1].sub_(d)

    return RadianceField


def _encode_dirs(d):
    torch = _torch()
    freqs = 2.0 ** torch.arange(_N_FREQ, device=d.device, dtype=d.dtype)
    x = (d[:, :, None] * freqs).reshape(len(d), -1)
    return torch.cat([d, torch.sin(x), torch.cos(x)], 1)


_CLASS = None


def radiance_field_class():
    """The ``torch.nn.Module`` class of the field (built on first use: torch is imported lazily)."""
    global _CLASS
    if _CLASS is None:
        _CLASS = _build_module()
    return _CLASS


def make_field(geometry: GridGeometry, cfg: FieldConfig, device: str = "cpu"):
    """A new :class:`RadianceField` with all-zero raw grids (alpha_init everywhere, grey)."""
    return radiance_field_class()(geometry, cfg).to(device)


def set_density_from_sigma(field, sigma: np.ndarray) -> None:
    """Set the raw density so that the activated density equals ``sigma`` ((n_nodes,) > 0)."""
    torch = _torch()
    s = torch.as_tensor(sigma, dtype=torch.float32, device=field.density.device).clamp(1e-6, 1e4)
    with torch.no_grad():
        field.density[:, 0] = inverse_softplus(s) - field.shift
