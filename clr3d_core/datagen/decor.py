"""Builders for decor: lamp, plant, pillow, picture, mirror, rug, clock.

Same contract as :mod:`clr3d_core.datagen.furniture`. Wall-hung objects (picture, mirror, wall
clock) use the ordinary local frame too: lowest point at z = 0, footprint centred, their flat back
is the plane y = +size[1] / 2 (it touches the wall) and their face looks towards -y; the placer
chooses the hanging height (see ``CategorySpec.mount_height``).
"""

from __future__ import annotations

import numpy as np

from . import appearance as ap
from .parts import assemble, box, cuboid, cylinder, ellipsoid, frustum, panel, scaled
from .structures import ObjectModel, PartMesh


def _lamp(rng: np.random.Generator, floor: bool) -> ObjectModel:
    shade_c = ap.pick(rng,
                      ((0.96, 0.92, 0.80), (0.92, 0.90, 0.88), (0.80, 0.70, 0.52),
                       (0.70, 0.20, 0.18), (0.25, 0.30, 0.45)), 0.03)
    metal = ap.pick(rng, ap.METAL, 0.02)
    if floor:
        pole_h = rng.uniform(1.3, 1.7)
        base_r = rng.uniform(0.13, 0.18)
        parts = [cylinder(0, 0, 0, 0.03, base_r, metal, segments=14),
                 cylinder(0, 0, 0.03, pole_h, 0.013, metal, segments=6)]
        sh_r0, sh_r1, sh_h = rng.uniform(0.18, 0.25), rng.uniform(0.12, 0.16), rng.uniform(0.25,
                                                                                           0.35)
        z0 = pole_h - sh_h * 0.4
    else:
        base_c = ap.pick(rng, ap.CERAMIC + ap.TERRACOTTA + ap.METAL[:2], 0.03)
        base_h = rng.uniform(0.12, 0.25)
        base_r = rng.uniform(0.06, 0.1)
        if rng.random() < 0.5:
            body = ellipsoid((0, 0, base_h / 2), (base_r, base_r, base_h / 2), base_c, segments=12,
                             bands=8, z_cut=0.0)
        else:
            body = frustum((0, 0, 0), (0, 0, base_h), base_r, base_r * 0.6, base_c, segments=12)
        stem_h = base_h + rng.uniform(0.1, 0.2)
        parts = [body, cylinder(0, 0, base_h * 0.9, stem_h, 0.01, metal, segments=6)]
        sh_r0, sh_r1, sh_h = rng.uniform(0.12, 0.18), rng.uniform(0.08, 0.11), rng.uniform(0.15,
                                                                                           0.22)
        z0 = stem_h - sh_h * 0.3
    parts.append(frustum((0, 0, z0), (0, 0, z0 + sh_h), sh_r0, sh_r1,
                         ap.stripes([shade_c, ap.shade(shade_c, 0.93)], 2, sh_h / 3), segments=16,
                         rings=3, caps=(False, False)))
    parts.append(ellipsoid((0, 0, z0 + sh_h * 0.35), (0.03, 0.03, 0.04), (1.0, 0.97, 0.8),
                           segments=6, bands=4))
    return assemble("lamp", parts, shade_c)


def build_table_lamp(rng: np.random.Generator) -> ObjectModel:
    """A table lamp (35-65 cm): a vase or cone base, a short stem, a cone shade."""
    return _lamp(rng, floor=False)


def build_floor_lamp(rng: np.random.Generator) -> ObjectModel:
    """A floor lamp (1.4-1.9 m): a round foot, a thin pole, a cone shade."""
    return _lamp(rng, floor=True)


def _plant(rng: np.random.Generator, scale: float) -> ObjectModel:
    pot_c = ap.pick(rng, ap.TERRACOTTA, 0.03)
    pot_h = rng.uniform(0.28, 0.42) * scale
    r_top = rng.uniform(0.14, 0.2) * scale
    parts = [frustum((0, 0, 0), (0, 0, pot_h), r_top * 0.72, r_top,
                     ap.stripes([pot_c, ap.shade(pot_c, 0.85)], 2, pot_h * 0.8,
                                offset=-pot_h * 0.05), segments=14, rings=2),
             cylinder(0, 0, pot_h * 0.9, pot_h * 0.93, r_top * 0.95, (0.25, 0.17, 0.1),
                      segments=12)]
    kind = int(rng.integers(3))     # 0 bush, 1 small tree (trunk, fronds), 2 leaves from the soil
    leaf = ap.pick(rng, ap.LEAF, 0.04)
    crown_h = rng.uniform(1.6, 3.0) * pot_h
    soil_z = pot_h * 0.93
    if kind == 0:                             # bushy: rough blobs filling a dome above the pot
        n = int(rng.integers(6, 11))
        for k in range(n):
            rad = rng.uniform(0.55, 0.85) * r_top
            a, rr = rng.uniform(0, 2 * np.pi), rng.uniform(0, r_top * 1.1) * (k > 0)
            # the first blob sits on the soil, the others fill the crown above and around it
            z = soil_z + rad * 0.6 + (k > 0) * rng.uniform(0, 1) * max(crown_h - 1.6 * rad, 0.0)
            parts.append(ellipsoid((rr * np.cos(a), rr * np.sin(a), z), (rad, rad, rad * 0.85),
                                   ap.noise(rng, ap.jitter(rng, leaf, 0.05), rad * 0.6, 0.2),
                                   segments=7, bands=4, roughness=0.25, rng=rng))
        return assemble("plant", parts, leaf)
    if kind == 1:
        trunk_top = soil_z + crown_h * rng.uniform(0.5, 0.65)
        parts.append(cylinder(0, 0, soil_z - 0.02, trunk_top, r_top * 0.1, (0.35, 0.25, 0.12),
                              segments=6))
        n, tilts, lengths, base_z = int(rng.integers(8, 13)), (0.5, 1.4), (0.35, 0.5), trunk_top
    else:
        n, tilts, lengths, base_z = int(rng.integers(8, 15)), (0.1, 0.75), (0.6, 1.0), soil_z
    for i in range(n):
        a = 2 * np.pi * i / n + rng.uniform(-0.3, 0.3)
        tilt = rng.uniform(*tilts)
        length = rng.uniform(*lengths) * crown_h
        base = np.array([0.0, 0.0, base_z - rng.uniform(0, 0.05) * crown_h])
        tip = base + length * np.array([np.cos(a) * np.sin(tilt), np.sin(a) * np.sin(tilt),
                                        np.cos(tilt)])
        blade = ellipsoid((0, 0, 0),
                          (length / 2, length * rng.uniform(0.08, 0.16), 0.006 + 0.006 * scale),
                          ap.jitter(rng, leaf, 0.06), segments=6, bands=3)
        parts.append(_aimed(blade, tip - base, (base + tip) / 2))
    return assemble("plant", parts, leaf)


def _aimed(mesh: PartMesh, direction: np.ndarray, centre: np.ndarray) -> PartMesh:
    """``mesh`` (built along +x around the origin) turned so +x points along ``direction``."""
    x = direction / np.linalg.norm(direction)
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.95 else np.array([0.0, 1.0, 0.0])
    y = np.cross(helper, x)
    y /= np.linalg.norm(y)
    z = np.cross(x, y)
    R = np.stack([x, y, z])                  # rows: new axes
    return PartMesh(mesh.vertices @ R + centre, mesh.faces, mesh.colors)


def build_floor_plant(rng: np.random.Generator) -> ObjectModel:
    """A potted floor plant (0.7-1.5 m): a tapered pot with soil and a leafy crown."""
    return _plant(rng, 1.0)


def build_small_plant(rng: np.random.Generator) -> ObjectModel:
    """A small potted plant (15-40 cm) for tables and shelves."""
    return _plant(rng, rng.uniform(0.3, 0.45))


def build_pillow(rng: np.random.Generator) -> ObjectModel:
    """A pillow lying flat (x width, y depth, z thickness): a rounded cushion, plain, noisy or
    striped fabric."""
    w, d, t = rng.uniform(0.45, 0.7), rng.uniform(0.3, 0.45), rng.uniform(0.1, 0.18)
    color = ap.pick(rng, ap.FABRIC + ap.CERAMIC, 0.04)
    if rng.random() < 0.35:
        paint = ap.stripes([color, ap.pick(rng, ap.FABRIC + ap.CERAMIC)], 0, w / 7)
    else:
        paint = ap.noise(rng, color, 0.05, 0.08)
    parts = [ellipsoid((0, 0, t / 2), (w / 2, d / 2, t / 2), paint, segments=16, bands=8,
                       exponent=0.35)]
    return assemble("pillow", parts, color)


def _frame(w: float, h: float, depth: float, border: float, paint, y_back: float) -> list[PartMesh]:
    """A rectangular frame in the x-z plane: x in [-w/2, w/2], z in [0, h], back at y_back."""
    y0 = y_back - depth
    return [box((-w / 2, y0, 0), (w / 2, y_back, border), paint),
            box((-w / 2, y0, h - border), (w / 2, y_back, h), paint),
            box((-w / 2, y0, border), (-w / 2 + border, y_back, h - border), paint),
            box((w / 2 - border, y0, border), (w / 2, y_back, h - border), paint)]


def build_picture(rng: np.random.Generator) -> ObjectModel:
    """A framed picture (wall-hung): a frame and a canvas showing a coloured grid motif."""
    w = rng.uniform(0.3, 1.0)
    h = w * rng.uniform(0.6, 1.3)
    border, depth = rng.uniform(0.02, 0.05), rng.uniform(0.025, 0.04)
    frame_c = ap.pick(rng, ap.WOOD + ((0.1, 0.1, 0.1), (0.85, 0.7, 0.35), (0.95, 0.95, 0.95)), 0.03)
    parts = _frame(w, h, depth, border, frame_c, 0.0)
    parts.append(box((-w / 2 + border, -0.012, border), (w / 2 - border, 0.0, h - border),
                     (0.9, 0.9, 0.88)))
    nx = int(rng.integers(6, 11))
    nz = max(3, int(round(nx * h / w)))
    art = ap.picture(rng, (-w / 2 + border, w / 2 - border), (border, h - border), (nx, nz))
    parts.append(panel((-w / 2 + border, -0.013, border), (w - 2 * border, 0, 0),
                       (0, 0, h - 2 * border), art, (nx, nz)))
    return assemble("picture", parts, frame_c)


def build_mirror(rng: np.random.Generator) -> ObjectModel:
    """A wall mirror, rectangular in a frame or oval with a rim: pale blue-grey glass with a
    diagonal light streak."""
    w = rng.uniform(0.4, 0.8)
    h = w * rng.uniform(1.2, 1.8)
    frame_c = ap.pick(rng, ap.WOOD + ap.METAL, 0.03)
    glass = ap.jitter(rng, ap.MIRROR_GLASS, 0.03)

    def streaks(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        s = (points[:, 0] + 0.6 * points[:, 2]) / max(w, 1e-6)
        light = (np.abs(((s * 3.0) % 1.0) - 0.5) < 0.08)
        return np.where(light[:, None], np.minimum(glass + 0.15, 1.0), glass)

    if rng.random() < 0.35:                   # oval: unit discs along y, stretched to w x h
        centre = (0, 0, h / 2)
        rim = scaled(frustum((0, 0, h / 2), (0, -0.03, h / 2), 0.5, 0.5, frame_c, segments=20),
                     (w, 1, h), centre)
        face = scaled(frustum((0, -0.03, h / 2), (0, -0.04, h / 2), 0.45, 0.45, streaks,
                              segments=20), (w, 1, h), centre)
        return assemble("mirror", [rim, face], glass)
    border = rng.uniform(0.02, 0.06)
    parts = _frame(w, h, 0.035, border, ap.wood(rng, frame_c, axis=2), 0.0)
    parts.append(box((-w / 2 + border, -0.02, border), (w / 2 - border, 0.0, h - border), streaks,
                     cell=(w / 6, None, h / 6)))
    return assemble("mirror", parts, glass)


def build_rug(rng: np.random.Generator) -> ObjectModel:
    """A rug: a 1 cm slab whose top shows stripes, a checkerboard, or a border around a field."""
    w, d = rng.uniform(1.2, 3.0), rng.uniform(0.8, 2.0)
    t = 0.01
    a = ap.pick(rng, ap.FABRIC, 0.05)
    b = ap.pick(rng, ap.FABRIC + ap.CERAMIC, 0.05)
    style = int(rng.integers(3))
    # patterns are laid out in whole panel cells, so every colour edge is a cell edge (crisp)
    if style == 0:                                    # stripes across x
        nx, ny = int(rng.integers(6, 14)), 1
        cols = np.array([a, b, ap.shade(a, 0.75), b])

        def colour_of(i, j):
            return cols[i % len(cols)]
    elif style == 1:                                  # checkerboard
        c = rng.uniform(0.15, 0.3)
        nx, ny = max(2, int(round(w / c))), max(2, int(round(d / c)))

        def colour_of(i, j):
            return np.where(((i + j) % 2 == 0)[:, None], a, b)
    else:                                             # border rings around a plain field
        c = rng.uniform(0.12, 0.2)
        nx, ny = max(5, int(round(w / c))), max(5, int(round(d / c)))
        ring_cols = np.array([b, ap.shade(a, 0.7), b, a])

        def colour_of(i, j):
            ring = np.minimum.reduce([i, j, nx - 1 - i, ny - 1 - j])
            return ring_cols[np.minimum(ring, len(ring_cols) - 1)]

    def paint(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        i = np.clip(((points[:, 0] + w / 2) / w * nx).astype(int), 0, nx - 1)
        j = np.clip(((points[:, 1] + d / 2) / d * ny).astype(int), 0, ny - 1)
        return colour_of(i, j)

    parts = [box((-w / 2, -d / 2, 0.0), (w / 2, d / 2, t - 0.001), ap.shade(a, 0.8)),
             panel((-w / 2, -d / 2, t), (w, 0, 0), (0, d, 0), paint, (nx, ny))]
    return assemble("rug", parts, a)


def _clock_face(r: float, y_face: float, cz: float, hands) -> list[PartMesh]:
    """Dial details in the x-z plane centred at (0, y_face, cz): 12 ticks and two hands."""
    parts = []
    for i in range(12):
        a = 2 * np.pi * i / 12
        x, z = 0.8 * r * np.sin(a), cz + 0.8 * r * np.cos(a)
        s = r * (0.07 if i % 3 == 0 else 0.04)
        parts.append(box((x - s, y_face - 0.004, z - s), (x + s, y_face, z + s), hands))
    rng_angles = (np.pi * 0.35, np.pi * 1.4)
    for length, width, ang in ((0.5 * r, 0.05 * r, rng_angles[0]),
                               (0.72 * r, 0.03 * r, rng_angles[1])):
        along = np.array([np.sin(ang), 0.0, np.cos(ang)])
        axes = np.stack([along, [0.0, 1.0, 0.0], np.cross(along, [0.0, 1.0, 0.0])])
        centre = np.array([0.0, y_face - 0.005, cz]) + along * length / 2
        parts.append(cuboid(centre, (length / 2, 0.002, width), hands, axes=axes))
    return parts


def build_wall_clock(rng: np.random.Generator) -> ObjectModel:
    """A round wall clock: a rim, a light dial with 12 ticks and two hands, back at +y."""
    r = rng.uniform(0.12, 0.2)
    depth = rng.uniform(0.03, 0.05)
    rim_c = ap.pick(rng, ap.PLASTIC + ap.WOOD[:2] + ap.METAL[:1], 0.03)
    face_c = ap.pick(rng, ap.CERAMIC + ((0.95, 0.9, 0.75),), 0.02)
    hands = (0.08, 0.08, 0.08)
    parts = [frustum((0, depth, r), (0, 0, r), r, r, rim_c, segments=20),
             frustum((0, 0.001, r), (0, -0.002, r), r * 0.9, r * 0.9, face_c, segments=20)]
    parts += _clock_face(r * 0.9, -0.002, r, hands)
    return assemble("clock", parts, rim_c)


def build_desk_clock(rng: np.random.Generator) -> ObjectModel:
    """A standing desk/alarm clock (10-18 cm): a round or square body on two feet, dial at -y."""
    r = rng.uniform(0.05, 0.08)
    depth = rng.uniform(0.04, 0.06)
    body_c = ap.pick(rng, ap.PLASTIC + ap.METAL[:1] + ap.WOOD[:2], 0.03)
    face_c = ap.pick(rng, ap.CERAMIC, 0.02)
    cz = r + 0.015
    if rng.random() < 0.5:
        parts = [frustum((0, depth / 2, cz), (0, -depth / 2, cz), r, r, body_c, segments=16)]
    else:
        parts = [box((-r, -depth / 2, cz - r), (r, depth / 2, cz + r), body_c)]
    parts.append(frustum((0, -depth / 2 + 0.001, cz), (0, -depth / 2 - 0.002, cz), r * 0.85,
                         r * 0.85, face_c, segments=16))
    for sx in (-1, 1):
        parts.append(box((sx * r * 0.6 - 0.008, -depth / 3, 0.0),
                         (sx * r * 0.6 + 0.008, depth / 3, cz - r + 0.005), ap.shade(body_c, 0.6)))
    parts += _clock_face(r * 0.85, -depth / 2 - 0.002, cz, (0.08, 0.08, 0.08))
    return assemble("clock", parts, body_c)
