"""Tiny synthetic voxel sets for the segmentation tests, built in code (lattice of 4 cm)."""

import numpy as np

from clr3d_core.segment import VoxelLabels

VS = 0.04


def box_shell(lo, hi, vs=VS, solid=False):
    """(n, 3) lattice points on the surface (or inside) of the box [lo, hi], metres."""
    axes = [np.arange(np.rint(a / vs), np.rint(b / vs) + 1) * vs for a, b in zip(lo, hi)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    if solid:
        return g
    lo_i = np.array([ax[0] for ax in axes])
    hi_i = np.array([ax[-1] for ax in axes])
    on = (np.isclose(g, lo_i) | np.isclose(g, hi_i)).any(1)
    return g[on]


def voxels_from(parts, names, vs=VS, density=None):
    """VoxelLabels from [(points (n, 3), label name)]; duplicates keep the first label."""
    pts = np.concatenate([p for p, _ in parts])
    lab = np.concatenate([np.full(len(p), names.index(n)) for p, n in parts]).astype(np.int64)
    ijk = np.rint(pts / vs).astype(np.int64)
    _, first = np.unique(ijk, axis=0, return_index=True)
    first = np.sort(first)
    dens = None if density is None else np.asarray(density, np.float32)[first]
    return VoxelLabels(ijk[first] * vs, vs, lab[first], tuple(names), dens)


def room_pair(doorway=0.9, wall_gap_open=False):
    """Two 3 x 3 m rooms side by side (x in [0, 3] and [3, 6]) sharing a wall at x = 3 with a
    doorway of ``doorway`` metres (a lintel above it); ``wall_gap_open`` removes the shared wall
    between y = 0.5 and 2.5 (an open plan)."""
    parts = [(box_shell((0, 0, 0), (6, 3, 0), solid=True), "floor")]
    wall = []
    for x0, y0, x1, y1 in ((0, 0, 6, 0.12), (0, 2.88, 6, 3), (0, 0, 0.12, 3), (5.88, 0, 6, 3)):
        wall.append(box_shell((x0, y0, 0), (x1, y1, 2.6)))
    mid = box_shell((2.94, 0, 0), (3.06, 3, 2.6))
    if wall_gap_open:
        cut = (mid[:, 1] > 0.5) & (mid[:, 1] < 2.5)
    else:
        y0 = 1.5 - doorway / 2
        cut = (mid[:, 1] > y0) & (mid[:, 1] < y0 + doorway) & (mid[:, 2] < 2.05)
    wall.append(mid[~cut])
    parts += [(w, "wall") for w in wall]
    return parts
