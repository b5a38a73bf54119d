"""Builders for storage furniture: nightstand, dresser, cabinet, wardrobe, bookshelf, tv stand.

Same contract as :mod:`clr3d_core.datagen.furniture`: ``build_*(rng) -> ObjectModel`` in the
local object frame (front towards -y, back at +y to stand against a wall). Open compartments
carry ``"shelf"`` surfaces at the top of each board with the free height up to the next board.
"""

from __future__ import annotations

import numpy as np

from . import appearance as ap
from .furniture import GRAIN, drawer_fronts, legs
from .parts import assemble, box
from .structures import ObjectModel, PartMesh, Surface


def open_carcass(w: float, d: float, z0: float, h: float, t: float, paint, boards: list[float],
                 back_paint=None) -> tuple[list[PartMesh], list[Surface]]:
    """An open-fronted case: two sides, a bottom, a top, a back panel and inner boards.

    The case spans x in [-w/2, w/2], y in [-d/2, d/2], z in [z0, z0 + h]; boards (fractions of
    the inner height in (0, 1)) are full-width shelves. Returns the parts and one ``"shelf"``
    surface per open level (on the bottom board and on each inner board).
    """
    parts = []
    for sx in (-1, 1):
        x0, x1 = sorted((sx * w / 2, sx * (w / 2 - t)))
        parts.append(box((x0, -d / 2, z0), (x1, d / 2, z0 + h), paint, cell=(None, GRAIN, None)))
    inner_w = w - 2 * t
    back_t = 0.012
    parts.append(box((-inner_w / 2, d / 2 - back_t, z0 + t), (inner_w / 2, d / 2, z0 + h - t),
                     paint if back_paint is None else back_paint))
    inner_lo, inner_hi = z0 + t, z0 + h - t
    levels = [inner_lo] + [inner_lo + f * (inner_hi - inner_lo) for f in sorted(boards)]
    tops = [inner_lo + f * (inner_hi - inner_lo) - t / 2 for f in sorted(boards)] + [inner_hi]
    parts.append(box((-inner_w / 2, -d / 2, z0), (inner_w / 2, d / 2 - back_t, inner_lo), paint,
                     cell=(None, GRAIN, None)))
    parts.append(box((-w / 2, -d / 2, inner_hi), (w / 2, d / 2, z0 + h), paint,
                     cell=(None, GRAIN, None)))
    surfaces = []
    for i, f in enumerate(sorted(boards)):
        zc = inner_lo + f * (inner_hi - inner_lo)
        parts.append(box((-inner_w / 2, -d / 2 + 0.005, zc - t / 2),
                         (inner_w / 2, d / 2 - back_t, zc + t / 2), paint,
                         cell=(None, GRAIN, None)))
        levels[i + 1] = zc + t / 2
    for z_floor, z_ceiling in zip(levels, tops):
        surfaces.append(Surface("shelf", z_floor, -inner_w / 2 + 0.01, inner_w / 2 - 0.01,
                                -d / 2 + 0.01, d / 2 - back_t - 0.01, z_ceiling - z_floor))
    return parts, surfaces


def _top(w: float, d: float, z: float, inset: float = 0.02) -> Surface:
    return Surface("top", z, -w / 2 + inset, w / 2 - inset, -d / 2 + inset, d / 2 - inset)


def build_nightstand(rng: np.random.Generator) -> ObjectModel:
    """A small bedside table: a case with 1-2 drawers (sometimes an open niche) on short legs."""
    w, d, h = rng.uniform(0.40, 0.55), rng.uniform(0.35, 0.45), rng.uniform(0.45, 0.65)
    color = ap.pick(rng, ap.WOOD + ap.PAINTED[:1])
    grain = ap.wood(rng, color, axis=0)
    leg_h = rng.uniform(0.05, 0.15)
    parts = legs(w / 2 - 0.01, d / 2 - 0.01, 0.0, leg_h, 0.035, ap.shade(color, 0.8))
    parts.append(box((-w / 2, -d / 2 + 0.015, leg_h), (w / 2, d / 2, h - 0.025), grain,
                     cell=(None, None, GRAIN)))
    parts.append(box((-w / 2 - 0.01, -d / 2, h - 0.025), (w / 2 + 0.01, d / 2 + 0.005, h), grain,
                     cell=(None, GRAIN, None)))
    n = int(rng.integers(1, 3))
    if rng.random() < 0.4:                     # an open niche above one drawer
        split = leg_h + (h - leg_h) * 0.45
        parts += drawer_fronts(-w / 2 + 0.02, w / 2 - 0.02, leg_h + 0.02, split, -d / 2 + 0.015, 1,
                               1, ap.shade(color, 1.08), ap.METAL[0])
        niche = ap.shade(color, 0.45)
        parts.append(box((-w / 2 + 0.02, -d / 2 + 0.014, split + 0.02),
                         (w / 2 - 0.02, -d / 2 + 0.016, h - 0.045), niche))
    else:
        parts += drawer_fronts(-w / 2 + 0.02, w / 2 - 0.02, leg_h + 0.02, h - 0.045, -d / 2 + 0.015,
                               n, 1, ap.shade(color, 1.08), ap.METAL[int(rng.integers(3))])
    return assemble("nightstand", parts, color, [_top(w, d, h)])


def build_dresser(rng: np.random.Generator) -> ObjectModel:
    """A chest of drawers: a wide case with 3-4 rows (1-3 columns) of drawers with handles."""
    w, d, h = rng.uniform(0.8, 1.6), rng.uniform(0.42, 0.55), rng.uniform(0.75, 1.15)
    color = ap.pick(rng, ap.WOOD + ap.PAINTED[:4])
    grain = ap.wood(rng, color, axis=0)
    plinth = rng.uniform(0.06, 0.1)
    parts = [box((-w / 2 + 0.03, -d / 2 + 0.04, 0.0), (w / 2 - 0.03, d / 2 - 0.02, plinth),
                 ap.shade(color, 0.6)),
             box((-w / 2, -d / 2 + 0.015, plinth), (w / 2, d / 2, h - 0.03), grain,
                 cell=(None, None, GRAIN)),
             box((-w / 2 - 0.01, -d / 2, h - 0.03), (w / 2 + 0.01, d / 2 + 0.005, h), grain,
                 cell=(None, GRAIN, None))]
    rows = int(rng.integers(3, 5))
    cols = 1 if w < 1.0 else int(rng.integers(2, 4))
    handle = ap.pick(rng, ap.METAL[:2] + ap.METAL[3:], 0.02)
    parts += drawer_fronts(-w / 2 + 0.02, w / 2 - 0.02, plinth + 0.02, h - 0.05, -d / 2 + 0.015,
                           rows, cols, ap.wood(rng, ap.shade(color, 1.06), axis=0), handle)
    return assemble("dresser", parts, color, [_top(w, d, h)])


def build_cabinet(rng: np.random.Generator) -> ObjectModel:
    """A cupboard on a plinth with hinged doors and vertical handles; some have an open niche
    with a shelf above the doors (a ``"shelf"`` surface inside)."""
    w, d = rng.uniform(0.6, 1.1), rng.uniform(0.35, 0.5)
    h = rng.uniform(0.8, 1.7)
    color = ap.pick(rng, ap.PAINTED + ap.WOOD[:3])
    grain = ap.wood(rng, color, axis=2)
    plinth, t = 0.06, 0.02
    handle = ap.METAL[int(rng.integers(3))]
    parts = [box((-w / 2 + 0.02, -d / 2 + 0.04, 0.0), (w / 2 - 0.02, d / 2, plinth),
                 ap.shade(color, 0.55))]
    surfaces = [_top(w, d, h)]
    doors_top = h
    if rng.random() < 0.45:                   # open niche with one shelf above the doors
        doors_top = plinth + (h - plinth) * rng.uniform(0.45, 0.6)
        niche, niche_surfaces = open_carcass(w, d, doors_top, h - doors_top, t, grain,
                                             [0.5] if h - doors_top > 0.55 else [],
                                             back_paint=ap.shade(color, 0.6))
        parts += niche
        surfaces += niche_surfaces
    parts.append(box((-w / 2, -d / 2 + 0.02, plinth), (w / 2, d / 2, doors_top), grain,
                     cell=(None, None, 0.15)))
    doors = 2 if w > 0.7 or rng.random() < 0.5 else 1
    dw = (w - 0.01) / doors
    for i in range(doors):
        x0 = -w / 2 + 0.005 + i * dw
        parts.append(box((x0 + 0.003, -d / 2, plinth + 0.005),
                         (x0 + dw - 0.003, -d / 2 + 0.02, doors_top - 0.005), ap.shade(color, 1.06),
                         cell=(None, None, 0.15)))
        # inset panel outline: a slightly darker field on each door
        parts.append(box((x0 + 0.05, -d / 2 - 0.004, plinth + 0.06),
                         (x0 + dw - 0.05, -d / 2, doors_top - 0.06), ap.shade(color, 0.94)))
        hx = x0 + dw - 0.03 if (doors == 1 or i == 0) else x0 + 0.03
        hz = min(plinth + (doors_top - plinth) * 0.6, 1.0)
        parts.append(box((hx - 0.006, -d / 2 - 0.03, hz - 0.08),
                         (hx + 0.006, -d / 2 - 0.004, hz + 0.08), handle))
    return assemble("cabinet", parts, color, surfaces)


def build_wardrobe(rng: np.random.Generator) -> ObjectModel:
    """A tall clothes wardrobe (1.9-2.2 m): 2-3 full-height doors with long bar handles, a
    cornice on top and a plinth; one door sometimes carries a mirror panel."""
    w, d, h = rng.uniform(1.0, 1.8), rng.uniform(0.55, 0.65), rng.uniform(1.9, 2.2)
    color = ap.pick(rng, ap.WOOD + ap.PAINTED[:4])
    grain = ap.wood(rng, color, axis=2)
    plinth, cornice = 0.08, 0.05
    handle = ap.pick(rng, ap.METAL, 0.02)
    parts = [box((-w / 2 + 0.02, -d / 2 + 0.04, 0.0), (w / 2 - 0.02, d / 2, plinth),
                 ap.shade(color, 0.55)),
             box((-w / 2, -d / 2 + 0.02, plinth), (w / 2, d / 2, h - cornice), grain,
                 cell=(None, None, 0.2)),
             box((-w / 2 - 0.02, -d / 2 - 0.01, h - cornice), (w / 2 + 0.02, d / 2 + 0.0, h),
                 ap.shade(color, 0.85))]
    doors = 2 if w < 1.3 else 3
    dw = (w - 0.01) / doors
    mirror = int(rng.integers(doors)) if rng.random() < 0.35 else -1
    for i in range(doors):
        x0 = -w / 2 + 0.005 + i * dw
        parts.append(box((x0 + 0.003, -d / 2, plinth + 0.005),
                         (x0 + dw - 0.003, -d / 2 + 0.02, h - cornice - 0.005),
                         ap.wood(rng, ap.shade(color, 1.06), axis=2), cell=(dw / 3, None, 0.2)))
        if i == mirror:
            parts.append(box((x0 + 0.06, -d / 2 - 0.004, plinth + 0.3),
                             (x0 + dw - 0.06, -d / 2, h - cornice - 0.15),
                             ap.jitter(rng, ap.MIRROR_GLASS, 0.02)))
        hx = x0 + dw - 0.035 if i % 2 == 0 else x0 + 0.035
        parts.append(box((hx - 0.008, -d / 2 - 0.035, h * 0.4),
                         (hx + 0.008, -d / 2 - 0.004, h * 0.62), handle))
    return assemble("wardrobe", parts, color, [_top(w + 0.04, d, h)])


def build_bookshelf(rng: np.random.Generator) -> ObjectModel:
    """An open bookshelf: side panels, a back, a top, a bottom and 2-5 inner shelves.

    Each open level is a ``"shelf"`` surface (books and small plants go INSIDE the shelf); the
    top board is a ``"top"`` surface.
    """
    w, d = rng.uniform(0.6, 1.2), rng.uniform(0.25, 0.38)
    h = rng.uniform(1.0, 2.0)
    color = ap.pick(rng, ap.WOOD + ap.PAINTED[:2])
    grain = ap.wood(rng, color, axis=0)
    t = rng.uniform(0.018, 0.03)
    n = max(2, int((h - 0.1) // rng.uniform(0.34, 0.42)))     # levels of at least ~30 cm free
    boards = list(np.linspace(0, 1, n + 1)[1:-1])
    plinth = 0.05
    parts, surfaces = open_carcass(w, d, plinth, h - plinth, t, grain, boards,
                                   back_paint=ap.shade(color, 0.75))
    parts.append(box((-w / 2 + t, -d / 2 + 0.02, 0.0), (w / 2 - t, d / 2 - 0.02, plinth),
                     ap.shade(color, 0.7)))
    return assemble("bookshelf", parts, color, surfaces + [_top(w, d, h)])


def build_tv_stand(rng: np.random.Generator) -> ObjectModel:
    """A long low media unit: an open middle compartment between two door or drawer sections."""
    w, d, h = rng.uniform(1.2, 2.0), rng.uniform(0.35, 0.5), rng.uniform(0.40, 0.60)
    color = ap.pick(rng, ap.WOOD + ap.PAINTED[:2])
    grain = ap.wood(rng, color, axis=0)
    t, foot = 0.025, rng.uniform(0.04, 0.1)
    mid_w = w * rng.uniform(0.3, 0.45)
    parts = legs(w / 2 - 0.03, d / 2 - 0.03, 0.0, foot, 0.04, ap.METAL[2])
    mid_parts, mid_surfaces = open_carcass(mid_w, d, foot, h - foot, t, grain,
                                           [0.5] if h - foot > 0.4 else [],
                                           back_paint=ap.shade(color, 0.5))
    parts += mid_parts
    drawers = rng.random() < 0.5
    for sx in (-1, 1):
        x0, x1 = sorted((sx * mid_w / 2, sx * w / 2))
        parts.append(box((x0, -d / 2 + 0.015, foot), (x1, d / 2, h), grain,
                         cell=(None, None, GRAIN)))
        rows = 2 if drawers else 1
        parts += drawer_fronts(x0 + 0.01, x1 - 0.01, foot + 0.01, h - 0.01, -d / 2 + 0.015, rows, 1,
                               ap.shade(color, 1.08), ap.METAL[1])
    return assemble("tv stand", parts, color, [_top(w, d, h)] + mid_surfaces)
