"""Colours and cheap procedural textures for generated objects.

A *painter* is ``paint(points, normals) -> colors``: points and normals (k, 3) float64 in the
coordinates of the part being painted, colors (k, 3) float in [0, 1] (see
:mod:`clr3d_core.datagen.parts`, which evaluates painters once per mesh cell). Textures are
per-cell colour patterns (wood grain stripes, fabric noise, rug checkers and stripes, picture
grids), so a part needs subdivided faces (``cell=``) for its texture to show.

Palettes are named lists of RGB triples; :func:`pick` draws one with a small jitter so that two
instances of a category rarely share exactly the same colour.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .parts import Painter, PaintLike, as_painter

# Palettes (RGB in [0, 1]) named after what they colour.
WOOD = ((0.55, 0.36, 0.20), (0.67, 0.47, 0.28), (0.42, 0.26, 0.14), (0.78, 0.62, 0.42),
        (0.32, 0.20, 0.12), (0.86, 0.74, 0.55))
FABRIC = ((0.62, 0.18, 0.16), (0.20, 0.30, 0.55), (0.30, 0.50, 0.32), (0.55, 0.55, 0.58),
          (0.78, 0.70, 0.55), (0.45, 0.28, 0.50), (0.82, 0.56, 0.20), (0.15, 0.15, 0.18),
          (0.25, 0.55, 0.60))
PAINTED = ((0.93, 0.93, 0.90), (0.20, 0.22, 0.25), (0.70, 0.78, 0.84), (0.86, 0.82, 0.72),
           (0.45, 0.55, 0.48), (0.60, 0.25, 0.22))
METAL = ((0.75, 0.76, 0.78), (0.55, 0.56, 0.58), (0.30, 0.30, 0.32), (0.80, 0.68, 0.40))
APPLIANCE = ((0.94, 0.94, 0.93), (0.78, 0.79, 0.80), (0.16, 0.16, 0.17))
CERAMIC = ((0.97, 0.97, 0.96), (0.93, 0.94, 0.96), (0.90, 0.88, 0.84))
PLASTIC = ((0.85, 0.20, 0.18), (0.20, 0.45, 0.80), (0.95, 0.80, 0.20), (0.25, 0.65, 0.35),
           (0.95, 0.95, 0.95), (0.12, 0.12, 0.12), (0.95, 0.50, 0.15))
LEAF = ((0.18, 0.45, 0.16), (0.25, 0.55, 0.20), (0.12, 0.36, 0.14), (0.35, 0.55, 0.18))
TERRACOTTA = ((0.72, 0.38, 0.22), (0.62, 0.32, 0.20), (0.85, 0.84, 0.80), (0.25, 0.25, 0.28))
PAGES = (0.95, 0.93, 0.85)
SCREEN = (0.05, 0.06, 0.08)
MIRROR_GLASS = (0.78, 0.85, 0.90)


def jitter(rng: np.random.Generator, color: Sequence[float], amount: float = 0.04) -> np.ndarray:
    """``color`` (3,) with independent uniform noise of +-``amount`` per channel, clipped."""
    return np.clip(np.asarray(color, float) + rng.uniform(-amount, amount, 3), 0.0, 1.0)


def pick(rng: np.random.Generator, palette: Sequence[Sequence[float]], amount: float = 0.04
         ) -> np.ndarray:
    """One colour (3,) of ``palette``, jittered."""
    return jitter(rng, palette[int(rng.integers(len(palette)))], amount)


def shade(color: Sequence[float], factor: float) -> np.ndarray:
    """``color`` scaled by ``factor`` (darker below 1, lighter above), clipped to [0, 1]."""
    return np.clip(np.asarray(color, float) * factor, 0.0, 1.0)


def _hash01(cells: np.ndarray, seed: int) -> np.ndarray:
    """Deterministic pseudo-random value in [0, 1) per integer cell (k, 3) int64."""
    with np.errstate(over="ignore"):
        h = np.full(len(cells), np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15), dtype=np.uint64)
        for i, prime in enumerate((0x8DA6B343, 0xD8163841, 0xCB1AB31F)):
            h ^= cells[:, i].astype(np.uint64) * np.uint64(prime)
            h ^= h >> np.uint64(29)
            h *= np.uint64(0xBF58476D1CE4E5B9)
            h ^= h >> np.uint64(32)
    return (h >> np.uint64(11)).astype(np.float64) / float(1 << 53)


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(1, 2**31))


def wood(rng: np.random.Generator, base: Sequence[float] | None = None, axis: int = 0,
         stripe: float = 0.025) -> Painter:
    """Wood grain: stripes running along ``axis`` (0 x, 1 y, 2 z) whose shade varies across it.

    stripe : width of one grain stripe (metres); the part needs cells at least this fine.
    """
    base = pick(rng, WOOD) if base is None else np.asarray(base, float)
    seed, phase, freq = _seed(rng), rng.uniform(0, 2 * np.pi), rng.uniform(0.7, 1.3)
    others = [i for i in range(3) if i != axis]

    def paint(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        across = points[:, others[0]] + 0.6 * points[:, others[1]]
        band = np.floor(across / stripe).astype(np.int64)
        wave = np.sin(freq * band * 0.9 + phase)
        knot = _hash01(np.stack([band, band * 7, np.zeros_like(band)], 1), seed)
        f = 1.0 + 0.10 * wave + 0.10 * (knot - 0.5)
        return np.clip(base[None] * f[:, None], 0, 1)

    return paint


def noise(rng: np.random.Generator, base: Sequence[float], cell: float = 0.04,
          amount: float = 0.10) -> Painter:
    """Fabric / stone noise: each ``cell``-sized block of space gets a random shade of ``base``."""
    base, seed = np.asarray(base, float), _seed(rng)

    def paint(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        cells = np.floor(points / cell).astype(np.int64)
        f = 1.0 + amount * (2 * _hash01(cells, seed) - 1)
        return np.clip(base[None] * f[:, None], 0, 1)

    return paint


def stripes(colors: Sequence[Sequence[float]], axis: int, width: float, offset: float = 0.0
            ) -> Painter:
    """Bands of ``width`` metres across ``axis``, cycling through ``colors``."""
    cols = np.asarray(colors, float)

    def paint(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        idx = np.floor((points[:, axis] - offset) / width).astype(np.int64) % len(cols)
        return cols[idx]

    return paint


def checker(a: Sequence[float], b: Sequence[float], cell: float, axes: tuple[int, int] = (0, 1)
            ) -> Painter:
    """A checkerboard of ``cell``-sized squares in the plane of ``axes``."""
    cols = np.asarray([a, b], float)

    def paint(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        i = np.floor(points[:, axes[0]] / cell).astype(np.int64)
        j = np.floor(points[:, axes[1]] / cell).astype(np.int64)
        return cols[(i + j) % 2]

    return paint


def by_face(default: PaintLike, *, top: PaintLike | None = None, bottom: PaintLike | None = None,
            front: PaintLike | None = None, back: PaintLike | None = None,
            sides: PaintLike | None = None) -> Painter:
    """Choose a painter by the cell's normal: top (+z), bottom (-z), front (-y), back (+y), sides
    (+-x); unset directions use ``default``."""
    choices = [(np.array([0, 0, 1.0]), top), (np.array([0, 0, -1.0]), bottom),
               (np.array([0, -1.0, 0]), front), (np.array([0, 1.0, 0]), back),
               (np.array([1.0, 0, 0]), sides), (np.array([-1.0, 0, 0]), sides)]
    default_p = as_painter(default)
    chosen = [(d, as_painter(p)) for d, p in choices if p is not None]

    def paint(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        out = np.array(default_p(points, normals), dtype=np.float64, copy=True)
        for direction, p in chosen:
            sel = normals @ direction > 0.7
            if sel.any():
                out[sel] = p(points[sel], normals[sel])
        return out

    return paint


def picture(rng: np.random.Generator, x_range: tuple[float, float], z_range: tuple[float, float],
            cells: tuple[int, int] = (8, 6)) -> Painter:
    """Picture contents in the x-z plane: a coloured grid that reads as a small landscape
    (sky, sun, hills, ground) or as an abstract block painting, chosen at random.

    x_range, z_range : extent of the canvas in the part's coordinates; cells : (nx, nz).
    """
    nx, nz = cells
    kind = int(rng.integers(3))
    grid = np.zeros((nz, nx, 3))
    if kind == 0:                                   # landscape
        sky = jitter(rng, (0.45, 0.65, 0.90), 0.08)
        ground = jitter(rng, (0.30, 0.55, 0.22), 0.08)
        horizon = rng.integers(nz // 3, nz // 2 + 1)
        hills = horizon + rng.integers(0, 2, nx)
        for i in range(nx):
            grid[:, i] = sky
            grid[: hills[i], i] = ground * (0.85 + 0.3 * rng.random())
        sx, sz = rng.integers(nx), rng.integers(horizon + 1, nz)
        grid[sz, sx] = (0.98, 0.85, 0.25)
    elif kind == 1:                                 # abstract blocks
        palette = [jitter(rng, c, 0.1) for c in rng.permutation(np.array(PLASTIC))[:4]]
        for j in range(nz):
            for i in range(nx):
                grid[j, i] = palette[(i // 2 + (j // 2) * 3 + int(rng.integers(2))) % 4]
    else:                                           # portrait-ish: background and a figure
        grid[:] = jitter(rng, (0.35, 0.25, 0.20), 0.08)
        face = jitter(rng, (0.90, 0.72, 0.58), 0.05)
        cloth = pick(rng, FABRIC)
        grid[: nz // 2, nx // 4: nx - nx // 4] = cloth
        grid[nz // 2: nz - 1, nx // 3: nx - nx // 3] = face

    def paint(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        u = (points[:, 0] - x_range[0]) / max(x_range[1] - x_range[0], 1e-9)
        v = (points[:, 2] - z_range[0]) / max(z_range[1] - z_range[0], 1e-9)
        i = np.clip((u * nx).astype(int), 0, nx - 1)
        j = np.clip((v * nz).astype(int), 0, nz - 1)
        return grid[j, i]

    return paint
