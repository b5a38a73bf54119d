"""Builders for kitchen and bathroom fixtures: toilet, sink, bathtub, refrigerator, counter,
stove, washing machine.

Same contract as :mod:`clr3d_core.datagen.furniture`: ``build_*(rng) -> ObjectModel`` in the
local object frame; all of these stand with their back (+y) to a wall.
"""

from __future__ import annotations

import numpy as np

from . import appearance as ap
from .furniture import drawer_fronts
from .parts import assemble, box, cylinder, frustum, scaled, tube
from .structures import ObjectModel, PartMesh, Surface

WATER = (0.55, 0.68, 0.75)


def faucet(x: float, y: float, z: float, reach: float, color,
           height: float = 0.12) -> list[PartMesh]:
    """A spout rising at (x, y) from height z and arching towards -y by ``reach``."""
    ang = np.linspace(0, np.pi, 7)
    arc = np.stack([np.full_like(ang, x), y - reach / 2 + reach / 2 * np.cos(ang),
                    z + height + reach / 2 * np.sin(ang)], 1)
    path = np.concatenate([[[x, y, z], [x, y, z + height * 0.5]], arc])
    return [tube(path, 0.012, color, segments=6),
            cylinder(x, y, z, z + 0.02, 0.025, color, segments=8)]


def build_toilet(rng: np.random.Generator) -> ObjectModel:
    """A toilet: an oval pedestal and bowl, a seat with a dark opening, a tank at +y."""
    white = ap.pick(rng, ap.CERAMIC, 0.02)
    seat_c = white if rng.random() < 0.6 else ap.pick(rng, ap.WOOD + ap.PLASTIC[5:6])
    r = rng.uniform(0.17, 0.2)
    stretch = rng.uniform(1.2, 1.35)
    bowl_z = rng.uniform(0.38, 0.42)
    tank_w, tank_d = rng.uniform(0.36, 0.46), rng.uniform(0.15, 0.2)
    bowl_y = -0.05
    oval = (1.0, stretch, 1.0)
    parts = [scaled(frustum((0, bowl_y, 0), (0, bowl_y, 0.22), r * 0.6, r * 0.7, white,
                            segments=14), oval, (0, bowl_y, 0)),
             scaled(frustum((0, bowl_y, 0.22), (0, bowl_y, bowl_z), r * 0.7, r, white, segments=14),
                    oval, (0, bowl_y, 0)),
             scaled(cylinder(0, bowl_y, bowl_z, bowl_z + 0.025, r * 1.02, seat_c, segments=14),
                    oval, (0, bowl_y, 0)),
             scaled(cylinder(0, bowl_y - 0.01, bowl_z + 0.025, bowl_z + 0.027, r * 0.62, WATER,
                             segments=12), (1.0, stretch * 1.05, 1.0), (0, bowl_y, 0))]
    ty = bowl_y + r * stretch - 0.02
    tank_z0, tank_z1 = bowl_z + 0.03, bowl_z + rng.uniform(0.3, 0.4)
    parts.append(box((-0.08, bowl_y + r * stretch * 0.4, 0.05), (0.08, ty + tank_d, bowl_z), white))
    parts.append(box((-tank_w / 2, ty, tank_z0), (tank_w / 2, ty + tank_d, tank_z1), white))
    parts.append(box((-tank_w / 2 - 0.01, ty - 0.01, tank_z1),
                     (tank_w / 2 + 0.01, ty + tank_d, tank_z1 + 0.025), ap.shade(white, 0.97)))
    parts.append(cylinder(0, ty + tank_d / 2, tank_z1 + 0.025, tank_z1 + 0.035, 0.025, ap.METAL[0],
                          segments=8))
    return assemble("toilet", parts, white)


def _basin(x0: float, x1: float, y0: float, y1: float, z_top: float, depth: float, rim: float,
           color, inner, recess: float) -> list[PartMesh]:
    """A rectangular basin with its top at ``z_top``: a rim frame ``recess`` deep around a
    shaded basin floor with a dark drain, on a bowl body reaching ``depth`` below the top."""
    drain_x, drain_y = (x0 + x1) / 2, (y0 + y1) / 2
    floor_z = z_top - recess
    return [box((x0, y0, floor_z), (x1, y0 + rim, z_top), color),
            box((x0, y1 - rim, floor_z), (x1, y1, z_top), color),
            box((x0, y0 + rim, floor_z), (x0 + rim, y1 - rim, z_top), color),
            box((x1 - rim, y0 + rim, floor_z), (x1, y1 - rim, z_top), color),
            box((x0 + rim * 0.5, y0 + rim * 0.5, z_top - depth), (x1 - rim * 0.5, y1 - rim * 0.5,
                floor_z), color),
            box((x0 + rim, y0 + rim, floor_z), (x1 - rim, y1 - rim, floor_z + 0.002), inner),
            cylinder(drain_x, drain_y, floor_z + 0.002, floor_z + 0.004, 0.02, (0.2, 0.2, 0.22),
                     segments=8)]


def build_sink(rng: np.random.Generator) -> ObjectModel:
    """A wash basin with a faucet, on a pedestal or on a vanity cabinet with doors."""
    white = ap.pick(rng, ap.CERAMIC, 0.02)
    chrome = ap.METAL[0]
    top = rng.uniform(0.82, 0.9)
    if rng.random() < 0.5:                    # pedestal sink
        w, d = rng.uniform(0.45, 0.6), rng.uniform(0.38, 0.48)
        parts = [frustum((0, 0.05, 0), (0, 0.05, top - 0.15), 0.1, 0.07, white, segments=10)]
        parts += _basin(-w / 2, w / 2, -d / 2, d / 2, top, 0.13, 0.06, white, ap.shade(white, 0.85),
                        recess=0.07)
        parts += faucet(0, d / 2 - 0.04, top, 0.1, chrome)
        return assemble("sink", parts, white)
    w, d = rng.uniform(0.6, 1.0), rng.uniform(0.45, 0.55)
    body = ap.pick(rng, ap.PAINTED + ap.WOOD[:3])
    parts = [box((-w / 2, -d / 2 + 0.03, 0.08), (w / 2, d / 2, top - 0.04),
                 ap.wood(rng, body, axis=2), cell=(None, None, 0.08)),
             box((-w / 2 + 0.03, -d / 2 + 0.06, 0.0), (w / 2 - 0.03, d / 2, 0.08),
                 ap.shade(body, 0.5))]
    parts += drawer_fronts(-w / 2 + 0.02, w / 2 - 0.02, 0.1, top - 0.06, -d / 2 + 0.03, 1, 2,
                           ap.shade(body, 1.07), chrome)
    counter = ap.pick(rng, ap.CERAMIC + ((0.3, 0.3, 0.32),), 0.03)
    bw, bd = w * 0.6, d * 0.6
    parts += [box((-w / 2 - 0.01, -d / 2, top - 0.04), (-bw / 2, d / 2, top), counter),
              box((bw / 2, -d / 2, top - 0.04), (w / 2 + 0.01, d / 2, top), counter)]
    parts += _basin(-bw / 2, bw / 2, -d / 2, d / 2, top, 0.15, min(0.05, (d - bd) / 2), counter,
                    ap.shade(white, 0.9), recess=0.035)     # the floor stays above the cabinet
    parts += faucet(0, d / 2 - 0.035, top, 0.1, chrome)
    return assemble("sink", parts, white)


def build_bathtub(rng: np.random.Generator) -> ObjectModel:
    """A bathtub along x: thick white walls around a bluish-white tub floor, a faucet at one end."""
    length, w, h = rng.uniform(1.5, 1.8), rng.uniform(0.7, 0.82), rng.uniform(0.5, 0.6)
    white = ap.pick(rng, ap.CERAMIC, 0.02)
    inner = ap.shade(ap.jitter(rng, (0.88, 0.92, 0.97), 0.02), 1.0)
    rim = rng.uniform(0.07, 0.1)
    parts = [box((-length / 2, -w / 2, 0), (length / 2, -w / 2 + rim, h), white),
             box((-length / 2, w / 2 - rim, 0), (length / 2, w / 2, h), white),
             box((-length / 2, -w / 2 + rim, 0), (-length / 2 + rim, w / 2 - rim, h), white),
             box((length / 2 - rim, -w / 2 + rim, 0), (length / 2, w / 2 - rim, h), white),
             box((-length / 2 + rim, -w / 2 + rim, 0), (length / 2 - rim, w / 2 - rim, 0.12), inner,
                 cell=0.15)]
    if rng.random() < 0.5:                    # a front apron panel, slightly darker
        parts.append(box((-length / 2, -w / 2 - 0.01, 0.0), (length / 2, -w / 2, h - 0.03),
                         ap.shade(white, 0.95), cell=(0.3, None, None)))
    end = rng.choice([-1, 1]) * (length / 2 - rim / 2)
    parts.append(box((end - 0.02, -0.12, h), (end + 0.02, 0.12, h + 0.02), ap.METAL[0]))
    spout = np.array([[end, 0.0, h + 0.02], [end, 0.0, h + 0.1],
                      [end - np.sign(end) * 0.06, 0.0, h + 0.12],
                      [end - np.sign(end) * 0.12, 0.0, h + 0.09]])
    parts.append(tube(spout, 0.013, ap.METAL[0]))
    return assemble("bathtub", parts, white)


def build_refrigerator(rng: np.random.Generator) -> ObjectModel:
    """A tall fridge: a body, doors split (freezer on top, at the bottom, or side by side) by a
    dark seam, long vertical handles."""
    w, d, h = rng.uniform(0.6, 0.92), rng.uniform(0.65, 0.75), rng.uniform(1.6, 1.9)
    color = ap.pick(rng, ap.APPLIANCE, 0.02)
    seam, handle = (0.12, 0.12, 0.13), ap.shade(color, 0.7) if color.mean() > 0.5 else ap.METAL[0]
    body = [box((-w / 2, -d / 2 + 0.05, 0.0), (w / 2, d / 2, h), color, cell=(None, None, 0.5))]
    door_y0, door_y1 = -d / 2, -d / 2 + 0.05
    layout = "side" if w > 0.82 else ("top" if rng.random() < 0.5 else "bottom")
    if layout == "side":
        split = rng.uniform(0.03, 0.1)          # doors of slightly unequal width
        body += [box((-w / 2, door_y0, 0.05), (split - 0.005, door_y1, h), color),
                 box((split + 0.005, door_y0, 0.05), (w / 2, door_y1, h), color),
                 box((split - 0.005, door_y0 + 0.01, 0.05), (split + 0.005, door_y1, h), seam)]
        for hx in (split - 0.04, split + 0.04):
            body.append(box((hx - 0.012, door_y0 - 0.04, h * 0.35), (hx + 0.012, door_y0, h * 0.75),
                            handle))
    else:
        zs = h * (0.68 if layout == "top" else 0.32)
        body += [box((-w / 2, door_y0, 0.05), (w / 2, door_y1, zs - 0.006), color),
                 box((-w / 2, door_y0, zs + 0.006), (w / 2, door_y1, h), color),
                 box((-w / 2, door_y0 + 0.01, zs - 0.006), (w / 2, door_y1, zs + 0.006), seam)]
        hx = w / 2 - 0.06
        for z0, z1 in ((zs - 0.08 - min(0.5, zs * 0.6), zs - 0.08),
                       (zs + 0.08, zs + 0.08 + min(0.5, (h - zs) * 0.6))):
            body.append(box((hx - 0.012, door_y0 - 0.04, z0), (hx + 0.012, door_y0, z1), handle))
    body.append(box((-w / 2 + 0.02, door_y0 + 0.005, 0.0), (w / 2 - 0.02, door_y1, 0.05), seam))
    return assemble("refrigerator", body, color)


def build_counter(rng: np.random.Generator) -> ObjectModel:
    """A kitchen counter run: base cabinets with doors and drawers under a stone worktop."""
    w, d, h = rng.uniform(0.8, 2.4), rng.uniform(0.6, 0.66), rng.uniform(0.88, 0.93)
    body = ap.pick(rng, ap.PAINTED + ap.WOOD[:3])
    stone = ap.pick(rng,
                    ((0.85, 0.84, 0.80), (0.25, 0.25, 0.27), (0.55, 0.50, 0.45),
                     (0.92, 0.92, 0.92)), 0.03)
    top_t, kick = 0.04, 0.1
    parts = [box((-w / 2, -d / 2 + 0.08, 0.0), (w / 2, d / 2, kick), ap.shade(body, 0.45)),
             box((-w / 2, -d / 2 + 0.03, kick), (w / 2, d / 2, h - top_t), body),
             box((-w / 2, -d / 2, h - top_t), (w / 2, d / 2, h), ap.noise(rng, stone, 0.05, 0.12),
                 cell=(0.15, 0.15, None))]
    units = max(1, int(round(w / 0.6)))
    uw = w / units
    handle = ap.METAL[int(rng.integers(3))]
    for i in range(units):
        x0 = -w / 2 + i * uw
        parts += drawer_fronts(x0 + 0.005, x0 + uw - 0.005, h - top_t - 0.18, h - top_t - 0.01,
                               -d / 2 + 0.03, 1, 1, ap.shade(body, 1.06), handle)
        parts += drawer_fronts(x0 + 0.005, x0 + uw - 0.005, kick + 0.01, h - top_t - 0.19,
                               -d / 2 + 0.03, 1, 1 if uw < 0.5 else 2, ap.shade(body, 1.06), handle)
    top = Surface("top", h, -w / 2 + 0.03, w / 2 - 0.03, -d / 2 + 0.03, d / 2 - 0.03)
    return assemble("counter", parts, stone, [top])


def build_stove(rng: np.random.Generator) -> ObjectModel:
    """A cooker: a body with an oven door (dark window, handle bar), four burners on a dark hob,
    and a control panel with knobs at the back."""
    w, d, h = rng.uniform(0.58, 0.76), rng.uniform(0.6, 0.66), rng.uniform(0.88, 0.92)
    color = ap.pick(rng, ap.APPLIANCE, 0.02)
    hob = (0.1, 0.1, 0.11)
    glass = (0.08, 0.08, 0.1)
    parts = [box((-w / 2, -d / 2 + 0.02, 0.0), (w / 2, d / 2, h - 0.02), color),
             box((-w / 2 + 0.01, -d / 2 + 0.03, h - 0.02), (w / 2 - 0.01, d / 2 - 0.1, h), hob),
             box((-w / 2 + 0.03, -d / 2, 0.12), (w / 2 - 0.03, -d / 2 + 0.02, h - 0.12), color),
             box((-w / 2 + 0.1, -d / 2 - 0.002, 0.25), (w / 2 - 0.1, -d / 2 + 0.01, h - 0.25),
                 glass),
             box((-w / 2 + 0.06, -d / 2 - 0.05, h - 0.16), (w / 2 - 0.06, -d / 2 - 0.03, h - 0.14),
                 ap.METAL[0]),
             box((-w / 2, d / 2 - 0.08, h - 0.02), (w / 2, d / 2, h + 0.12), color)]
    for sx in (-1, 1):
        x = sx * (w / 2 - 0.09)
        parts.append(box((x - 0.008, -d / 2 - 0.03, h - 0.165), (x + 0.008, -d / 2, h - 0.135),
                         ap.METAL[0]))
    burner = ap.METAL[1] if rng.random() < 0.5 else (0.55, 0.1, 0.05)
    for bx in (-w / 4, w / 4):
        for by in (-d / 4 + 0.02, d / 4 - 0.07):
            r = rng.uniform(0.06, 0.09)
            parts.append(cylinder(bx, by, h, h + 0.012, r, burner, segments=12))
            parts.append(cylinder(bx, by, h + 0.012, h + 0.02, r * 0.4, (0.2, 0.2, 0.2),
                                  segments=8))
    for i in range(4):
        x = -w / 2 + (i + 1) * w / 5
        parts.append(frustum((x, d / 2 - 0.08, h + 0.06), (x, d / 2 - 0.1, h + 0.06), 0.02, 0.02,
                             hob, segments=8))
    return assemble("stove", parts, color)


def build_washing_machine(rng: np.random.Generator) -> ObjectModel:
    """A front loader: a white cube with a round door (grey ring, dark glass), a control strip
    with a dial and a display."""
    w, d, h = rng.uniform(0.58, 0.62), rng.uniform(0.52, 0.62), rng.uniform(0.82, 0.88)
    color = ap.pick(rng, ap.APPLIANCE[:2], 0.02)
    parts = [box((-w / 2, -d / 2, 0.0), (w / 2, d / 2, h), color, cell=(None, None, 0.3)),
             box((-w / 2 + 0.01, -d / 2 - 0.004, h - 0.14), (w / 2 - 0.01, -d / 2, h - 0.01),
                 ap.shade(color, 0.93))]
    r = w * rng.uniform(0.3, 0.36)
    cz = (h - 0.14) / 2 + 0.04
    parts.append(frustum((0, -d / 2, cz), (0, -d / 2 - 0.04, cz), r, r * 0.95, ap.METAL[1],
                         segments=16))
    parts.append(frustum((0, -d / 2 - 0.04, cz), (0, -d / 2 - 0.045, cz), r * 0.72, r * 0.72,
                         (0.12, 0.14, 0.18), segments=16))
    parts.append(frustum((w / 4, -d / 2, h - 0.075), (w / 4, -d / 2 - 0.03, h - 0.075), 0.035, 0.03,
                         ap.METAL[0], segments=10))
    parts.append(box((-w / 2 + 0.05, -d / 2 - 0.006, h - 0.1), (-w / 2 + 0.2, -d / 2, h - 0.05),
                     (0.1, 0.2, 0.25)))
    return assemble("washing machine", parts, color)
