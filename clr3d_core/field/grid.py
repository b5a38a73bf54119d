"""The voxel grid: its geometry, and a fused trilinear lookup into a flat table.

Conventions (written once, here; every grid in ``clr3d_core`` follows them):

* **Index order xyz**: a grid of ``shape = (nx, ny, nz)`` is stored as a flat table of
  ``nx * ny * nz`` rows; node ``(ix, iy, iz)`` is row ``(ix * ny + iy) * nz + iz`` (C order of an
  ``(nx, ny, nz)`` array — no axis flip anywhere).
* **Nodes, align_corners=True**: values live on lattice nodes. Node ``i`` sits at the world point
  ``origin + i * voxel_size``; the grid covers ``[origin, origin + (shape - 1) * voxel_size]``
  exactly. Between nodes values are interpolated trilinearly; outside that box a lookup returns
  the ``outside`` value given by the caller (density: empty).
* **Units**: world frame, metres (see :mod:`clr3d_core.scene.structures`), ``voxel_size`` is the
  node spacing in metres, the same along x, y and z.

Upsampling for coarse-to-fine keeps the box: ``n`` nodes become ``2 n - 1``, so every old node is
a new node and the spacing halves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridGeometry:
    """Where a voxel grid sits in the world (see the module docstring for the conventions).

    origin : (3,) world position of node (0, 0, 0), metres.
    voxel_size : node spacing, metres.
    shape : (nx, ny, nz) node counts, each >= 2.
    """

    origin: tuple[float, float, float]
    voxel_size: float
    shape: tuple[int, int, int]

    @staticmethod
    def from_bounds(bounds: np.ndarray, voxel_size: float) -> "GridGeometry":
        """The grid of spacing ``voxel_size`` that covers ``bounds`` ((2, 3) min/max corners)."""
        bounds = np.asarray(bounds, dtype=np.float64).reshape(2, 3)
        extent = np.maximum(bounds[1] - bounds[0], voxel_size)
        shape = np.maximum(np.ceil(extent / voxel_size).astype(int) + 1, 2)
        return GridGeometry(tuple(float(v) for v in bounds[0]), float(voxel_size),
                            tuple(int(s) for s in shape))

    @property
    def n_nodes(self) -> int:
        nx, ny, nz = self.shape
        return nx * ny * nz

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64 min and max corners of the covered box, metres."""
        o = np.asarray(self.origin)
        return np.stack([o, o + (np.asarray(self.shape) - 1) * self.voxel_size])

    def upsampled(self) -> "GridGeometry":
        """The grid with half the spacing over the same box (``n`` -> ``2 n - 1`` nodes)."""
        return GridGeometry(self.origin, self.voxel_size / 2.0,
                            tuple(2 * s - 1 for s in self.shape))

    def node_points(self) -> np.ndarray:
        """(n_nodes, 3) float64 world positions of all nodes, in flat-table row order."""
        axes = [self.origin[a] + np.arange(self.shape[a]) * self.voxel_size for a in range(3)]
        gx, gy, gz = np.meshgrid(*axes, indexing="ij")
        return np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)

    def flat_index(self, ijk: np.ndarray) -> np.ndarray:
        """(n,) int64 table rows of integer node indices ``ijk`` (n, 3)."""
        ijk = np.asarray(ijk, dtype=np.int64)
        _, ny, nz = self.shape
        return (ijk[:, 0] * ny + ijk[:, 1]) * nz + ijk[:, 2]

    def unflat_index(self, rows: np.ndarray) -> np.ndarray:
        """(n, 3) int64 node indices of flat-table ``rows`` (n,)."""
        return np.stack(np.unravel_index(np.asarray(rows, dtype=np.int64), self.shape), axis=1)

    def to_dict(self) -> dict:
        return {"origin": list(self.origin), "voxel_size": self.voxel_size,
                "shape": list(self.shape)}

    @staticmethod
    def from_dict(d: dict) -> "GridGeometry":
        return GridGeometry(tuple(float(v) for v in d["origin"]), float(d["voxel_size"]),
                            tuple(int(s) for s in d["shape"]))


class Corners:
    """The 8 surrounding nodes and trilinear weights of a batch of points, computed once.

    Computing corners is shared by every table looked up at the same points (density, colour,
    features, occupancy): that is the "fused lookup".

    rows : (n, 8) int64 flat-table rows.
    weights : (n, 8) float32 trilinear weights (sum to 1).
    inside : (n,) bool, whether the point lies in the grid box.
    """

    __slots__ = ("rows", "weights", "inside")

    def __init__(self, rows, weights, inside) -> None:
        self.rows = rows
        self.weights = weights
        self.inside = inside

    def subset(self, mask) -> "Corners":
        """The corners of the points selected by ``mask`` ((n,) bool or index tensor)."""
        return Corners(self.rows[mask], self.weights[mask], self.inside[mask])


def corners(geometry: GridGeometry, points):
    """Trilinear corners of ``points`` : (n, 3) float32 torch tensor, world frame.

    Returns a :class:`Corners`. Points outside the box are clamped to it (``inside`` says which
    were outside, so callers can override their value).
    """
    import torch

    shape = torch.tensor(geometry.shape, device=points.device)
    origin = torch.tensor(geometry.origin, dtype=points.dtype, device=points.device)
    u = (points - origin) / geometry.voxel_size
    inside = ((u >= 0) & (u <= (shape - 1).to(u.dtype))).all(dim=1)
    u = torch.minimum(u.clamp_min(0), (shape - 1).to(u.dtype))
    base = torch.minimum(u.floor().long(), shape - 2)
    f = (u - base.to(u.dtype)).float()
    ny, nz = geometry.shape[1], geometry.shape[2]
    row0 = (base[:, 0] * ny + base[:, 1]) * nz + base[:, 2]
    offsets = torch.tensor([(dx * ny + dy) * nz + dz for dx in (0, 1) for dy in (0, 1)
                            for dz in (0, 1)], device=points.device)
    rows = row0[:, None] + offsets[None, :]
    fx, fy, fz = f[:, 0:1], f[:, 1:2], f[:, 2:3]
    wx = torch.cat([1 - fx, fx], 1)[:, :, None, None]
    wy = torch.cat([1 - fy, fy], 1)[:, None, :, None]
    wz = torch.cat([1 - fz, fz], 1)[:, None, None, :]
    weights = (wx * wy * wz).reshape(-1, 8)
    return Corners(rows, weights, inside)


def nearest_rows(geometry: GridGeometry, points):
    """Flat-table rows (n,) int64 of the node nearest to each world point (n, 3) float32 torch
    tensor, clamped to the grid, and (n,) bool whether the point lies in the grid box."""
    import torch

    upper = torch.tensor([s - 1 for s in geometry.shape], dtype=points.dtype,
                         device=points.device)
    origin = torch.tensor(geometry.origin, dtype=points.dtype, device=points.device)
    u = (points - origin) / geometry.voxel_size
    inside = ((u >= 0) & (u <= upper)).all(dim=1)
    ijk = torch.minimum(torch.round(u).clamp_min(0), upper).long()
    _, ny, nz = geometry.shape
    return (ijk[:, 0] * ny + ijk[:, 1]) * nz + ijk[:, 2], inside


def _lookup_function():
    import torch

    class _Trilinear(torch.autograd.Function):
        """out[p] = sum_k w[p, k] * table[rows[p, k]]; gradient only for ``table``."""

        @staticmethod
        def forward(ctx, table, rows, weights):
            n, c = rows.shape[0], table.shape[1]
            vals = table.index_select(0, rows.reshape(-1)).view(n, 8, c)
            ctx.save_for_backward(rows, weights)
            ctx.n_rows = table.shape[0]
            return torch.einsum("nkc,nk->nc", vals, weights)

        @staticmethod
        def backward(ctx, grad_out):
            rows, weights = ctx.saved_tensors
            c = grad_out.shape[1]
            contrib = (weights[:, :, None] * grad_out[:, None, :]).reshape(-1, c)
            grad = torch.zeros(ctx.n_rows, c, dtype=grad_out.dtype, device=grad_out.device)
            grad.index_add_(0, rows.reshape(-1), contrib)
            return grad, None, None

    return _Trilinear


_TRILINEAR = None


def lookup(table, c: Corners):
    """Trilinear interpolation of ``table`` : (n_nodes, C) at precomputed corners -> (n, C).

    Differentiable with respect to ``table`` only (a hand-written 8-corner gather with an
    ``index_add_`` backward, about twice as fast on CPU as ``grid_sample``).
    """
    global _TRILINEAR
    if _TRILINEAR is None:
        _TRILINEAR = _lookup_function()
    return _TRILINEAR.apply(table, c.rows, c.weights)


def upsample_table(table, geometry: GridGeometry):
    """Trilinearly upsample ``table`` (n_nodes, C) of ``geometry`` to ``geometry.upsampled()``."""
    import torch.nn.functional as F

    c = table.shape[1]
    vol = table.detach().T.reshape(1, c, *geometry.shape)
    new = geometry.upsampled()
    up = F.interpolate(vol, size=new.shape, mode="trilinear", align_corners=True)
    return up.reshape(c, -1).T.contiguous()
