"""Builders for seating, tables and beds: chair, stool, table, coffee table, desk, sofa, bed.

Each ``build_*`` takes a :class:`numpy.random.Generator` and returns an
:class:`~clr3d_core.datagen.structures.ObjectModel` in the local object frame (metres, z up,
origin at the footprint centre on the floor, front towards -y); the same generator state gives
the same object. Sizes are drawn from plausible real-world ranges.
"""

from __future__ import annotations

import numpy as np

from . import appearance as ap
from .parts import assemble, box, cylinder, ellipsoid, frustum, rotated, tube
from .structures import ObjectModel, PartMesh, Surface

GRAIN = 0.045   # cell size across wood grain (metres)


def legs(x_half: float, y_half: float, z0: float, z1: float, t: float, paint,
         round_legs: bool = False, taper: float = 1.0) -> list[PartMesh]:
    """Four legs with outer faces at +-x_half, +-y_half, from z0 to z1, thickness ``t``."""
    out = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            cx, cy = sx * (x_half - t / 2), sy * (y_half - t / 2)
            if round_legs:
                out.append(frustum((cx, cy, z0), (cx, cy, z1), t / 2 * taper, t / 2, paint,
                                   segments=6))
            else:
                out.append(box((cx - t / 2, cy - t / 2, z0), (cx + t / 2, cy + t / 2, z1), paint))
    return out


def build_chair(rng: np.random.Generator) -> ObjectModel:
    """4 legs, a seat and a back at +y; upholstered seats, slatted backs and armrests vary."""
    w, d = rng.uniform(0.40, 0.52), rng.uniform(0.40, 0.50)
    seat_z, seat_t = rng.uniform(0.42, 0.48), rng.uniform(0.035, 0.05)
    back_h = rng.uniform(0.35, 0.50)
    leg_t = rng.uniform(0.03, 0.045)
    frame = ap.pick(rng, ap.WOOD + ap.METAL[2:3] + ap.PAINTED[:2])
    frame_p = ap.wood(rng, frame, axis=2)
    style = int(rng.integers(3))              # 0 wooden, 1 upholstered, 2 armchair
    parts = legs(w / 2, d / 2, 0.0, seat_z - seat_t, leg_t, frame_p,
                 round_legs=bool(rng.random() < 0.4), taper=0.7)
    main = frame
    if style == 0:
        parts.append(box((-w / 2, -d / 2, seat_z - seat_t), (w / 2, d / 2, seat_z),
                         ap.wood(rng, frame, axis=1), cell=(GRAIN, None, None)))
    else:
        cloth = ap.pick(rng, ap.FABRIC)
        main = cloth
        parts.append(box((-w / 2, -d / 2, seat_z - seat_t), (w / 2, d / 2, seat_z - seat_t + 0.02),
                         frame_p))
        parts.append(ellipsoid((0, -0.01, seat_z - seat_t + 0.02),
                               (w / 2 - 0.005, d / 2 - 0.01, seat_t + 0.02),
                               ap.noise(rng, cloth, 0.05), segments=12, bands=6, exponent=0.3,
                               z_cut=seat_z - seat_t + 0.02))
    # back: two posts continuing the back legs, and a panel or slats between them
    back_y = d / 2 - leg_t
    top = seat_z + back_h
    tilt = rng.uniform(0.05, 0.15)
    back = []
    for sx in (-1, 1):
        cx = sx * (w / 2 - leg_t / 2)
        back.append(box((cx - leg_t / 2, back_y, seat_z), (cx + leg_t / 2, d / 2, top), frame_p))
    if style == 0 and rng.random() < 0.5:
        n = int(rng.integers(3, 6))
        inner = w - 2 * leg_t
        slat_w = inner / (2 * n - 1)
        for i in range(n):
            x0 = -inner / 2 + 2 * i * slat_w
            back.append(box((x0, back_y + 0.005, seat_z + 0.05),
                            (x0 + slat_w, d / 2 - 0.005, top - 0.06), frame_p))
        back.append(box((-w / 2 + leg_t, back_y, top - 0.07), (w / 2 - leg_t, d / 2, top), frame_p))
    else:
        paint = ap.noise(rng, main, 0.05) if style else ap.wood(rng, frame, axis=0)
        lo_z = seat_z + (0.02 if style else back_h * 0.35)
        back.append(box((-w / 2 + leg_t, back_y, lo_z), (w / 2 - leg_t, d / 2, top), paint,
                        cell=(None, None, 0.05)))
    parts += [rotated(p, "x", -tilt, (0, d / 2, seat_z)) for p in back]
    if style == 2:
        arm_z = seat_z + rng.uniform(0.18, 0.24)
        for sx in (-1, 1):
            x = sx * (w / 2 - leg_t / 2)
            parts.append(box((x - leg_t / 2, -d / 2 + 0.02, seat_z),
                             (x + leg_t / 2, -d / 2 + 0.02 + leg_t, arm_z), frame_p))
            parts.append(box((x - leg_t * 0.8, -d / 2, arm_z),
                             (x + leg_t * 0.8, d / 2 - leg_t, arm_z + 0.03), frame_p))
    return assemble("chair", parts, main)


def build_stool(rng: np.random.Generator) -> ObjectModel:
    """A backless stool: a round or square seat on 3-4 splayed legs, a footrest ring on bar
    stools (65-78 cm) but not on low ones (42-50 cm)."""
    bar = rng.random() < 0.5
    h = rng.uniform(0.65, 0.78) if bar else rng.uniform(0.42, 0.5)
    r = rng.uniform(0.15, 0.2)
    seat_t = rng.uniform(0.03, 0.05)
    wood_c = ap.pick(rng, ap.WOOD + ap.PAINTED[:2] + ap.METAL[2:3])
    seat_c = wood_c if rng.random() < 0.5 else ap.pick(rng, ap.FABRIC)
    legs_n = int(rng.integers(3, 5))
    spread = r * rng.uniform(1.05, 1.3)
    top_r = r * 0.7
    parts = []
    if rng.random() < 0.6:
        parts.append(cylinder(0, 0, h - seat_t, h, r, ap.wood(rng, seat_c, axis=0), segments=16))
    else:
        parts.append(box((-r, -r, h - seat_t), (r, r, h), ap.wood(rng, seat_c, axis=0),
                         cell=(None, GRAIN, None)))
    for i in range(legs_n):
        a = 2 * np.pi * (i + 0.5) / legs_n
        foot = (spread * np.cos(a), spread * np.sin(a), 0.0)
        top = (top_r * np.cos(a), top_r * np.sin(a), h - seat_t)
        parts.append(frustum(foot, top, 0.014, 0.018, wood_c, segments=6))
    if bar:
        z = h * 0.3
        rr = spread + (top_r - spread) * z / (h - seat_t)
        ang = np.linspace(0, 2 * np.pi, 17)
        ring = np.stack([rr * np.cos(ang), rr * np.sin(ang), np.full_like(ang, z)], 1)
        parts.append(tube(ring, 0.01, ap.shade(wood_c, 0.9), segments=5))
    return assemble("stool", parts, seat_c)


def _top_surface(x_half: float, y_half: float, z: float, inset: float = 0.02) -> Surface:
    return Surface("top", z, -x_half + inset, x_half - inset, -y_half + inset, y_half - inset)


def build_table(rng: np.random.Generator) -> ObjectModel:
    """A dining table: a top on 4 legs (with an apron) or a round top on a pedestal."""
    h, top_t = rng.uniform(0.72, 0.78), rng.uniform(0.03, 0.05)
    color = ap.pick(rng, ap.WOOD + ap.PAINTED[:1])
    grain = ap.wood(rng, color, axis=0)
    if rng.random() < 0.3:                    # round pedestal table
        r = rng.uniform(0.45, 0.65)
        parts = [cylinder(0, 0, h - top_t, h, r, ap.wood(rng, color, axis=0), segments=20, rings=1),
                 cylinder(0, 0, 0.03, h - top_t, rng.uniform(0.04, 0.07), grain, segments=8),
                 frustum((0, 0, 0), (0, 0, 0.05), r * 0.55, r * 0.35, ap.shade(color, 0.85),
                         segments=12)]
        s = r / np.sqrt(2)
        return assemble("table", parts, color, [Surface("top", h, -s, s, -s, s)])
    w, d = rng.uniform(0.9, 1.8), rng.uniform(0.7, 1.0)
    leg_t = rng.uniform(0.05, 0.08)
    inset = rng.uniform(0.02, 0.06)
    parts = [box((-w / 2, -d / 2, h - top_t), (w / 2, d / 2, h), grain, cell=(None, 0.06, None))]
    parts += legs(w / 2 - inset, d / 2 - inset, 0.0, h - top_t, leg_t, ap.shade(color, 0.9),
                  round_legs=bool(rng.random() < 0.5), taper=0.6)
    apron_h = rng.uniform(0.06, 0.10)
    ax, ay = w / 2 - inset - leg_t / 2, d / 2 - inset - leg_t / 2
    apron = ap.shade(color, 0.9)
    for sy in (-1, 1):
        parts.append(box((-ax, sy * ay - 0.01, h - top_t - apron_h),
                         (ax, sy * ay + 0.01, h - top_t), apron))
    for sx in (-1, 1):
        parts.append(box((sx * ax - 0.01, -ay, h - top_t - apron_h),
                         (sx * ax + 0.01, ay, h - top_t), apron))
    return assemble("table", parts, color, [_top_surface(w / 2, d / 2, h)])


def build_coffee_table(rng: np.random.Generator) -> ObjectModel:
    """A low table (38-48 cm) with a thick top, short legs and often a lower shelf."""
    w, d, h = rng.uniform(0.9, 1.3), rng.uniform(0.5, 0.7), rng.uniform(0.38, 0.48)
    top_t = rng.uniform(0.04, 0.06)
    color = ap.pick(rng, ap.WOOD + ((0.15, 0.15, 0.16),))
    grain = ap.wood(rng, color, axis=0)
    leg_t = rng.uniform(0.04, 0.07)
    surfaces = [_top_surface(w / 2, d / 2, h)]
    glass = rng.random() < 0.3
    top_paint = ap.jitter(rng, (0.62, 0.75, 0.78), 0.03) if glass else grain
    parts = [box((-w / 2, -d / 2, h - top_t), (w / 2, d / 2, h), top_paint,
                 cell=(None, 0.06, None))]
    parts += legs(w / 2, d / 2, 0.0, h - top_t, leg_t, ap.shade(color, 0.85))
    if rng.random() < 0.75:
        sz, st = rng.uniform(0.08, 0.14), 0.025
        parts.append(box((-w / 2 + leg_t, -d / 2 + leg_t, sz - st),
                         (w / 2 - leg_t, d / 2 - leg_t, sz), grain, cell=(None, 0.06, None)))
        surfaces.append(Surface("shelf", sz, -w / 2 + leg_t + 0.02, w / 2 - leg_t - 0.02,
                                -d / 2 + leg_t + 0.02, d / 2 - leg_t - 0.02, h - top_t - sz))
    return assemble("coffee table", parts, color, surfaces)


def drawer_fronts(x0: float, x1: float, z0: float, z1: float, y_front: float, rows: int, cols: int,
                  paint, handle_color, gap: float = 0.008) -> list[PartMesh]:
    """A grid of drawer fronts (thin boxes proud of the face ``y = y_front``) with handles."""
    out = []
    dx, dz = (x1 - x0) / cols, (z1 - z0) / rows
    for i in range(cols):
        for j in range(rows):
            a, b = x0 + i * dx + gap / 2, x0 + (i + 1) * dx - gap / 2
            c, e = z0 + j * dz + gap / 2, z0 + (j + 1) * dz - gap / 2
            out.append(box((a, y_front - 0.015, c), (b, y_front, e), paint))
            hw = min(0.12, (b - a) * 0.3)
            mz = (c + e) / 2 + dz * 0.15
            out.append(box(((a + b) / 2 - hw / 2, y_front - 0.035, mz - 0.01),
                           ((a + b) / 2 + hw / 2, y_front - 0.015, mz + 0.01), handle_color))
    return out


def build_desk(rng: np.random.Generator) -> ObjectModel:
    """A work desk: a top, a drawer pedestal on one side, panel or post legs, a modesty panel."""
    w, d, h = rng.uniform(1.0, 1.6), rng.uniform(0.55, 0.75), rng.uniform(0.72, 0.76)
    top_t = rng.uniform(0.025, 0.04)
    color = ap.pick(rng, ap.WOOD + ap.PAINTED[:2])
    grain = ap.wood(rng, color, axis=0)
    body = ap.shade(color, 0.92)
    parts = [box((-w / 2, -d / 2, h - top_t), (w / 2, d / 2, h), grain, cell=(None, 0.06, None))]
    ped_w = rng.uniform(0.38, 0.45)
    side = 1 if rng.random() < 0.5 else -1
    px0, px1 = sorted((side * (w / 2), side * (w / 2 - ped_w)))
    parts.append(box((px0, -d / 2 + 0.02, 0.0), (px1, d / 2, h - top_t), body))
    parts += drawer_fronts(px0 + 0.01, px1 - 0.01, 0.03, h - top_t - 0.01, -d / 2 + 0.02,
                           int(rng.integers(2, 4)), 1, ap.shade(color, 1.05), ap.METAL[1])
    ox = -side * (w / 2)
    if rng.random() < 0.5:                    # a side panel
        x0, x1 = sorted((ox, ox - side * 0.03))
        parts.append(box((x0, -d / 2 + 0.02, 0.0), (x1, d / 2, h - top_t), body))
    else:                                     # two metal posts
        t = 0.04
        for y in (-d / 2 + 0.05, d / 2 - 0.05 - t):
            x0, x1 = sorted((ox, ox - side * t))
            parts.append(box((x0 - side * 0.03, y, 0.0), (x1 - side * 0.03, y + t, h - top_t),
                             ap.METAL[2]))
    parts.append(box((-w / 2 + 0.05, d / 2 - 0.04, h - top_t - 0.35),
                     (w / 2 - 0.05, d / 2 - 0.02, h - top_t), body))
    return assemble("desk", parts, color, [_top_surface(w / 2, d / 2, h)])


def build_sofa(rng: np.random.Generator) -> ObjectModel:
    """A sofa: a base on short feet, 2-3 seat cushions, a back at +y, two arms; fabric noise.

    Its seat carries a ``"bed"`` surface near the back where pillows (cushions) may be put.
    """
    n = int(rng.integers(2, 4))
    w = rng.uniform(0.62, 0.75) * n + 0.35
    d, h = rng.uniform(0.82, 1.0), rng.uniform(0.75, 0.9)
    cloth = ap.pick(rng, ap.FABRIC)
    tex = ap.noise(rng, cloth, 0.06, 0.08)
    dark = ap.shade(cloth, 0.8)
    foot, base_z, seat_z = 0.08, 0.38, rng.uniform(0.44, 0.5)
    arm_w, back_d = rng.uniform(0.12, 0.2), rng.uniform(0.18, 0.25)
    arm_h = rng.uniform(0.58, 0.68)
    parts = legs(w / 2 - 0.03, d / 2 - 0.03, 0.0, foot, 0.05, ap.WOOD[4])
    parts.append(box((-w / 2, -d / 2, foot), (w / 2, d / 2, base_z), dark, cell=(0.2, None, None)))
    inner = w - 2 * arm_w
    cw = inner / n
    for i in range(n):
        x0 = -inner / 2 + i * cw
        # cushions abut (pillows may sit across a seam); alternate shades show where they meet
        cushion = tex if i % 2 == 0 else ap.noise(rng, ap.shade(cloth, 0.93), 0.06, 0.08)
        parts.append(box((x0, -d / 2 - 0.01, base_z), (x0 + cw, d / 2 - back_d, seat_z + 0.03),
                         cushion, cell=(0.2, 0.2, None)))
        # the back cushions lean on the back frame
        parts.append(rotated(ellipsoid((x0 + cw / 2, d / 2 - back_d - 0.05, seat_z + 0.2),
                                       (cw / 2 - 0.01, 0.08, 0.2), tex, segments=8, bands=5,
                                       exponent=0.3), "x", -0.15, (0, d / 2 - back_d, seat_z)))
    parts.append(box((-w / 2 + arm_w, d / 2 - back_d, base_z), (w / 2 - arm_w, d / 2, h), tex,
                     cell=(0.25, None, 0.25)))
    for sx in (-1, 1):
        x0, x1 = sorted((sx * w / 2, sx * (w / 2 - arm_w)))
        parts.append(box((x0, -d / 2, foot), (x1, d / 2, arm_h), tex, cell=(None, 0.25, 0.25)))
    seat_top = seat_z + 0.03
    surf = Surface("bed", seat_top, -inner / 2 + 0.05, inner / 2 - 0.05, d / 2 - back_d - 0.40,
                   d / 2 - back_d - 0.18)
    return assemble("sofa", parts, cloth, [surf])


def build_bed(rng: np.random.Generator) -> ObjectModel:
    """A bed: frame on legs, mattress, a duvet over the foot end, a headboard at +y.

    Its ``"bed"`` surface is the uncovered mattress top next to the headboard (for pillows).
    """
    w = float(rng.choice([0.9, 1.2, 1.4, 1.6, 1.8])) + rng.uniform(0.0, 0.1)
    length = rng.uniform(1.95, 2.15)
    frame_z, mat_t = rng.uniform(0.25, 0.35), rng.uniform(0.18, 0.25)
    head_h = rng.uniform(0.9, 1.25)
    wood_c = ap.pick(rng, ap.WOOD + ap.PAINTED[1:2] + ap.FABRIC[3:4])
    grain = ap.wood(rng, wood_c, axis=0)
    sheet = ap.pick(rng, ap.CERAMIC, 0.02)
    duvet = ap.pick(rng, ap.FABRIC)
    head_t = 0.06
    parts = legs(w / 2, length / 2, 0.0, frame_z, 0.07, ap.shade(wood_c, 0.8))
    parts.append(box((-w / 2, -length / 2, frame_z - 0.12), (w / 2, length / 2 - head_t, frame_z),
                     grain, cell=(None, None, GRAIN)))
    mat_top = frame_z + mat_t
    parts.append(box((-w / 2 + 0.02, -length / 2 + 0.02, frame_z),
                     (w / 2 - 0.02, length / 2 - head_t, mat_top), sheet))
    cover = rng.uniform(0.55, 0.68) * length
    y0 = -length / 2 - 0.01
    duvet_p = ap.stripes([duvet, ap.shade(duvet, 0.85)], 0, rng.uniform(0.1, 0.25)) \
        if rng.random() < 0.4 else ap.noise(rng, duvet, 0.1, 0.06)
    parts.append(box((-w / 2 - 0.01, y0, frame_z - 0.1), (w / 2 + 0.01, y0 + cover, mat_top + 0.02),
                     duvet_p, cell=(0.12, None, None)))
    parts.append(box((-w / 2, length / 2 - head_t, 0.0), (w / 2, length / 2, head_h), grain,
                     cell=(None, None, GRAIN)))
    if rng.random() < 0.35:                   # a low footboard
        parts.append(box((-w / 2, -length / 2 - 0.04, 0.0),
                         (w / 2, -length / 2 - 0.01, frame_z + 0.05), grain,
                         cell=(None, None, GRAIN)))
    pillow_zone = Surface("bed", mat_top, -w / 2 + 0.08, w / 2 - 0.08, y0 + cover + 0.05,
                          length / 2 - head_t - 0.06)
    return assemble("bed", parts, duvet, [pillow_zone])
