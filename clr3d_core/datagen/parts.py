"""Primitive mesh builders for procedural objects (boxes, frusta, ellipsoids, tubes).

Every builder returns a :class:`~clr3d_core.datagen.structures.PartMesh` in the coordinates it is
given (callers work in the local object frame: metres, z up, front towards -y). Faces are wound
counter-clockwise seen from outside.

Colour comes from a *painter* (see :mod:`clr3d_core.datagen.appearance`): a function
``paint(points, normals) -> colors`` with ``points`` (k, 3) and ``normals`` (k, 3) float64 in the
part's own coordinates (before any later rotation) and ``colors`` (k, 3) float in [0, 1]. A plain
RGB triple is accepted wherever a painter is. Painters are evaluated once per *cell* (a quad or a
triangle), at its centre, and every cell has its own vertices, so textures stay crisp under the
ray caster's per-vertex colour interpolation: a stripe is exactly as wide as its cells.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .structures import ObjectModel, PartMesh, Surface

Painter = Callable[[np.ndarray, np.ndarray], np.ndarray]
PaintLike = Painter | Sequence[float] | np.ndarray

_EPS_AREA = 1e-12


def as_painter(paint: PaintLike) -> Painter:
    """``paint`` itself if callable, else a painter giving every cell the RGB triple ``paint``."""
    if callable(paint):
        return paint
    rgb = np.clip(np.asarray(paint, dtype=np.float64).reshape(3), 0.0, 1.0)

    def solid(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        return np.broadcast_to(rgb, (len(points), 3))

    return solid


def _colors(paint: PaintLike, centres: np.ndarray, normals: np.ndarray) -> np.ndarray:
    c = np.asarray(as_painter(paint)(centres, normals), dtype=np.float64).reshape(len(centres), 3)
    return np.clip(c, 0.0, 1.0).astype(np.float32)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def quads_mesh(quads: np.ndarray, normals: np.ndarray, paint: PaintLike) -> PartMesh:
    """A mesh of independent quads, two triangles each.

    quads : (k, 4, 3) corners in counter-clockwise order seen from the side ``normals`` points to.
    normals : (k, 3) outward normal per quad (used for painting only).
    """
    quads = np.asarray(quads, dtype=np.float64).reshape(-1, 4, 3)
    k = len(quads)
    colors = np.repeat(_colors(paint, quads.mean(axis=1), np.asarray(normals, float)), 4, axis=0)
    base = 4 * np.arange(k)[:, None]
    faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]], axis=1).reshape(-1, 3)
    return PartMesh(quads.reshape(-1, 3), faces.astype(np.int64), colors)


def triangles_mesh(tris: np.ndarray, paint: PaintLike, outward_from: np.ndarray | None = None
                   ) -> PartMesh:
    """A mesh of independent triangles.

    tris : (k, 3, 3) corners. Degenerate triangles (zero area) are dropped.
    outward_from : (3,) or (k, 3) points "inside" the shape; triangles whose normal points towards
        them are flipped so that every face is wound counter-clockwise seen from outside.
    """
    tris = np.asarray(tris, dtype=np.float64).reshape(-1, 3, 3)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    keep = np.linalg.norm(n, axis=1) > _EPS_AREA
    tris, n = tris[keep], n[keep]
    centres = tris.mean(axis=1)
    if outward_from is not None:
        inside = np.asarray(outward_from, dtype=np.float64)
        if inside.ndim == 2:
            inside = inside[keep]
        flip = np.einsum("ij,ij->i", n, centres - inside) < 0
        tris[flip] = tris[flip][:, ::-1]
        n[flip] = -n[flip]
    colors = np.repeat(_colors(paint, centres, _unit(n)), 3, axis=0)
    faces = np.arange(3 * len(tris), dtype=np.int64).reshape(-1, 3)
    return PartMesh(tris.reshape(-1, 3), faces, colors)


CellLike = float | Sequence[float | None] | None


def _cell_vector(cell: CellLike) -> np.ndarray:
    """(3,) largest cell edge per axis; inf where that axis is not subdivided."""
    if cell is None:
        return np.full(3, np.inf)
    if np.isscalar(cell):
        return np.full(3, float(cell) if cell and cell > 0 else np.inf)
    return np.array([np.inf if c is None or c <= 0 else float(c) for c in cell])


def _divisions(length: float, cell: float) -> int:
    if not np.isfinite(cell):
        return 1
    return max(1, int(np.ceil(length / cell - 1e-9)))


def cuboid(center: Sequence[float], half: Sequence[float], paint: PaintLike,
           axes: np.ndarray | None = None, cell: CellLike = None) -> PartMesh:
    """An oriented box (12 triangles, more when ``cell`` subdivides its faces).

    center : (3,) centre; half : (3,) half extents along the box's own axes.
    axes : (3, 3) rows are the box's unit axes (identity: axis-aligned), right-handed.
    cell : largest cell edge (metres) when subdividing the faces for textures: one value for all
        axes or (3,) per box axis (None / inf: that axis is not divided); None = 1 quad per face.
    The painter sees points relative to the box's own axes, centred on the box.
    """
    c = np.asarray(center, dtype=np.float64)
    h = np.abs(np.asarray(half, dtype=np.float64))
    R = np.eye(3) if axes is None else np.asarray(axes, dtype=np.float64)
    cells = _cell_vector(cell)
    quads, normals = [], []
    for a in range(3):
        b, d = (a + 1) % 3, (a + 2) % 3
        nb, nd = _divisions(2 * h[b], cells[b]), _divisions(2 * h[d], cells[d])
        sb = np.linspace(-h[b], h[b], nb + 1)
        sd = np.linspace(-h[d], h[d], nd + 1)
        for sign in (1.0, -1.0):
            for i in range(nb):
                for j in range(nd):
                    corners = []
                    for ub, ud in ((sb[i], sd[j]), (sb[i + 1], sd[j]), (sb[i + 1], sd[j + 1]),
                                   (sb[i], sd[j + 1])):
                        p = np.zeros(3)
                        p[a], p[b], p[d] = sign * h[a], ub, ud
                        corners.append(p)
                    if sign < 0:
                        corners = corners[::-1]
                    quads.append(corners)
                    nrm = np.zeros(3)
                    nrm[a] = sign
                    normals.append(nrm)
    local = quads_mesh(np.array(quads), np.array(normals), paint)
    return PartMesh(local.vertices @ R + c, local.faces, local.colors)


def box(lo: Sequence[float], hi: Sequence[float], paint: PaintLike, cell: CellLike = None
        ) -> PartMesh:
    """An axis-aligned box from corner ``lo`` (3,) to corner ``hi`` (3,); see :func:`cuboid`.

    The painter sees absolute coordinates (the frame ``lo``/``hi`` are given in).
    """
    lo, hi = np.minimum(lo, hi).astype(float), np.maximum(lo, hi).astype(float)
    centre = (lo + hi) / 2
    shifted = _shifted_painter(paint, centre)
    return cuboid(centre, (hi - lo) / 2, shifted, cell=cell)


def panel(origin: Sequence[float], u: Sequence[float], v: Sequence[float], paint: PaintLike,
          divisions: tuple[int, int] = (1, 1)) -> PartMesh:
    """A one-sided flat parallelogram ``origin + a*u + b*v`` (a, b in [0, 1]) facing ``u x v``,
    split into ``divisions`` (nu, nv) cells (a rug's pattern, a screen, a picture canvas)."""
    o, u, v = (np.asarray(a, dtype=np.float64) for a in (origin, u, v))
    nu, nv = divisions
    a = np.linspace(0.0, 1.0, nu + 1)
    b = np.linspace(0.0, 1.0, nv + 1)
    quads = [[o + a[i] * u + b[j] * v, o + a[i + 1] * u + b[j] * v,
              o + a[i + 1] * u + b[j + 1] * v, o + a[i] * u + b[j + 1] * v]
             for i in range(nu) for j in range(nv)]
    normal = _unit(np.cross(u, v))
    return quads_mesh(np.array(quads), np.tile(normal, (len(quads), 1)), paint)


def _shifted_painter(paint: PaintLike, offset: np.ndarray) -> PaintLike:
    if not callable(paint):
        return paint
    return lambda p, n: paint(p + offset, n)


def _basis(direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to ``direction`` (3,) and to each other."""
    d = _unit(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = _unit(np.cross(d, helper))
    return e1, np.cross(d, e1)


def frustum(p0: Sequence[float], p1: Sequence[float], r0: float, r1: float, paint: PaintLike,
            segments: int = 12, rings: int = 1, caps: tuple[bool, bool] = (True, True),
            angle0: float = 0.0) -> PartMesh:
    """A truncated cone (a cylinder when ``r0 == r1``) from ``p0`` (3,) to ``p1`` (3,).

    r0, r1 : radii at ``p0`` and ``p1`` (either may be 0 for a cone).
    segments : facets around the axis; rings : bands along it (for striped textures).
    caps : whether to close the ``p0`` end and the ``p1`` end (an open lamp shade has none).
    Painter points are in the input frame.
    """
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    e1, e2 = _basis(p1 - p0)
    ang = angle0 + np.linspace(0.0, 2 * np.pi, segments + 1)
    ring_dirs = np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2       # (s+1, 3)
    t = np.linspace(0.0, 1.0, rings + 1)
    centres = p0 + t[:, None] * (p1 - p0)                                   # (r+1, 3)
    radii = r0 + t * (r1 - r0)
    grid = centres[:, None, :] + radii[:, None, None] * ring_dirs[None]     # (r+1, s+1, 3)
    tris, inside = [], []
    for j in range(rings):
        axis_mid = (centres[j] + centres[j + 1]) / 2
        for i in range(segments):
            a, b = grid[j, i], grid[j, i + 1]
            c, d = grid[j + 1, i + 1], grid[j + 1, i]
            tris += [(a, b, c), (a, c, d)]
            inside += [axis_mid, axis_mid]
    axis_dir = _unit(p1 - p0)
    for end, (cap, ring, centre) in enumerate(((caps[0], grid[0], p0), (caps[1], grid[-1], p1))):
        if not cap:
            continue
        behind = centre + (axis_dir if end == 0 else -axis_dir) * 1e-3
        for i in range(segments):
            tris.append((centre, ring[i], ring[i + 1]))
            inside.append(behind)
    return triangles_mesh(np.array(tris), paint, outward_from=np.array(inside))


def cylinder(x: float, y: float, z0: float, z1: float, radius: float, paint: PaintLike,
             segments: int = 12, rings: int = 1) -> PartMesh:
    """A closed upright cylinder on axis (x, y) from height ``z0`` to ``z1``."""
    return frustum((x, y, z0), (x, y, z1), radius, radius, paint, segments=segments, rings=rings)


def ellipsoid(center: Sequence[float], radii: Sequence[float], paint: PaintLike,
              segments: int = 10, bands: int = 6, roughness: float = 0.0,
              rng: np.random.Generator | None = None, z_cut: float | None = None,
              exponent: float = 1.0) -> PartMesh:
    """A low-poly ellipsoid (UV sphere scaled by ``radii`` (3,)).

    exponent : below 1 gives a superellipsoid, boxier with rounded edges (0.3 reads as a pillow
        or a cushion); 1 is an ellipsoid.
    roughness : relative random radial displacement of each grid vertex (needs ``rng``), for
        leafy blobs. z_cut : clamp vertices below this absolute z onto it (a flat-bottomed dome).
    """
    c = np.asarray(center, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    theta = np.linspace(0.0, np.pi, bands + 1)
    phi = np.linspace(0.0, 2 * np.pi, segments + 1)

    def spow(x: np.ndarray) -> np.ndarray:
        return np.sign(x) * np.abs(x) ** exponent

    st, ct = spow(np.sin(theta))[:, None], spow(np.cos(theta))[:, None]
    unit = np.stack([st * spow(np.cos(phi))[None], st * spow(np.sin(phi))[None],
                     ct * np.ones_like(phi)[None]], axis=-1)
    scale = np.ones(unit.shape[:2])
    if roughness > 0 and rng is not None:
        scale = 1.0 + roughness * rng.uniform(-1.0, 1.0, size=scale.shape)
        scale[:, -1] = scale[:, 0]              # the seam closes
        scale[0, :], scale[-1, :] = scale[0, 0], scale[-1, 0]   # one vertex per pole
    grid = c + unit * r * scale[..., None]
    if z_cut is not None:
        grid[..., 2] = np.maximum(grid[..., 2], z_cut)
    tris = []
    for j in range(bands):
        for i in range(segments):
            a, b = grid[j, i], grid[j, i + 1]
            cc, d = grid[j + 1, i + 1], grid[j + 1, i]
            tris += [(a, b, cc), (a, cc, d)]
    return triangles_mesh(np.array(tris), paint, outward_from=c)


def tube(path: np.ndarray, radius: float, paint: PaintLike, segments: int = 6) -> PartMesh:
    """A tube of ``radius`` swept along ``path`` (k, 3) (open ends; for handles and arcs)."""
    path = np.asarray(path, dtype=np.float64)
    if len(path) < 2:
        raise ValueError("tube path needs at least 2 points")
    tangents = np.gradient(path, axis=0)
    e1, _ = _basis(tangents[0])
    ang = np.linspace(0.0, 2 * np.pi, segments + 1)
    rings = []
    for t in _unit(tangents):
        e1 = _unit(e1 - np.dot(e1, t) * t)      # parallel transport of the frame
        e2 = np.cross(t, e1)
        rings.append(np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
    tris, inside = [], []
    for j in range(len(path) - 1):
        ra = path[j] + radius * rings[j]
        rb = path[j + 1] + radius * rings[j + 1]
        mid = (path[j] + path[j + 1]) / 2
        for i in range(segments):
            tris += [(ra[i], ra[i + 1], rb[i + 1]), (ra[i], rb[i + 1], rb[i])]
            inside += [mid, mid]
    return triangles_mesh(np.array(tris), paint, outward_from=np.array(inside))


def rotated(mesh: PartMesh, axis: str, angle: float, pivot: Sequence[float] = (0.0, 0.0, 0.0)
            ) -> PartMesh:
    """``mesh`` rotated by ``angle`` radians (right hand) about the ``axis`` ("x", "y" or "z")
    line through ``pivot`` (3,)."""
    c, s = np.cos(angle), np.sin(angle)
    R = {"x": [[1, 0, 0], [0, c, -s], [0, s, c]],
         "y": [[c, 0, s], [0, 1, 0], [-s, 0, c]],
         "z": [[c, -s, 0], [s, c, 0], [0, 0, 1]]}[axis]
    p = np.asarray(pivot, dtype=np.float64)
    return PartMesh((mesh.vertices - p) @ np.asarray(R, float).T + p, mesh.faces, mesh.colors)


def scaled(mesh: PartMesh, factors: Sequence[float], pivot: Sequence[float] = (0.0, 0.0, 0.0)
           ) -> PartMesh:
    """``mesh`` scaled by ``factors`` (3,) about ``pivot`` (3,) (positive factors keep winding)."""
    p = np.asarray(pivot, dtype=np.float64)
    return PartMesh((mesh.vertices - p) * np.asarray(factors, float) + p, mesh.faces, mesh.colors)


def moved(mesh: PartMesh, offset: Sequence[float]) -> PartMesh:
    """``mesh`` translated by ``offset`` (3,)."""
    return PartMesh(mesh.vertices + np.asarray(offset, dtype=np.float64), mesh.faces, mesh.colors)


def assemble(label: str, parts: Sequence[PartMesh], color: Sequence[float],
             surfaces: Sequence[Surface] = ()) -> ObjectModel:
    """Join ``parts`` into an :class:`ObjectModel` normalised to the local object frame.

    The joined mesh is translated so that its footprint (x, y bounding box) is centred on the
    origin and its lowest point is at z = 0; ``surfaces`` (given in the parts' frame) move with it.
    ``size`` is the (3,) extent of the mesh bounds.
    """
    mesh = PartMesh.concat([p for p in parts if len(p.faces)])
    if not len(mesh.faces):
        raise ValueError(f"{label}: no geometry")
    lo, hi = mesh.bounds()
    shift = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    mesh = moved(mesh, shift)
    moved_surfaces = tuple(
        Surface(s.kind, s.z + shift[2], s.x_min + shift[0], s.x_max + shift[0],
                s.y_min + shift[1], s.y_max + shift[1], s.height) for s in surfaces)
    return ObjectModel(label=label, mesh=mesh, size=hi - lo,
                       color=np.clip(np.asarray(color, dtype=np.float64), 0.0, 1.0),
                       surfaces=moved_surfaces)
