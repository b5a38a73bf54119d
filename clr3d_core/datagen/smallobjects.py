"""Builders for small household objects: cup, book, trash can, vase, bowl.

Same contract as :mod:`clr3d_core.datagen.furniture`. A book stands upright as on a shelf: x is
its thickness, y its depth, z its height; its spine faces -y (out of the shelf), the page edges
show at the top, the bottom and +y, the covers are the +-x faces.
"""

from __future__ import annotations

import numpy as np

from . import appearance as ap
from .parts import assemble, box, cylinder, ellipsoid, frustum, tube
from .structures import ObjectModel


def build_cup(rng: np.random.Generator) -> ObjectModel:
    """A mug: an open cylinder (plain or with a band), a drink inside, a loop handle at +x."""
    r, h = rng.uniform(0.035, 0.045), rng.uniform(0.08, 0.11)
    color = ap.pick(rng, ap.PLASTIC + ap.CERAMIC, 0.04)
    paint = color
    if rng.random() < 0.4:
        band = ap.pick(rng, ap.PLASTIC)
        paint = ap.stripes([color, band, color], 2, h / 3)
    parts = [frustum((0, 0, 0), (0, 0, h), r * 0.92, r, paint, segments=14, rings=3,
                     caps=(True, False)),
             frustum((0, 0, 0.004), (0, 0, h - 0.003), r * 0.85, r * 0.93, ap.shade(color, 0.8),
                     segments=14, caps=(False, False)),
             cylinder(0, 0, h * 0.55, h * 0.7, r * 0.9,
                      ap.pick(rng, ((0.3, 0.17, 0.08), (0.9, 0.85, 0.7))), segments=12)]
    ang = np.linspace(-np.pi / 2, np.pi / 2, 7)
    hr = h * 0.3
    path = np.stack([r * 0.95 + hr * np.cos(ang), np.zeros_like(ang), h * 0.5 + hr * np.sin(ang)],
                    1)
    parts.append(tube(path, 0.006, color, segments=6))
    return assemble("cup", parts, color)


def build_book(rng: np.random.Generator) -> ObjectModel:
    """An upright book: cover colour on the sides and spine (with 1-2 title bands), cream page
    edges at top, bottom and back."""
    t, d, h = rng.uniform(0.02, 0.06), rng.uniform(0.14, 0.24), rng.uniform(0.18, 0.30)
    cover = ap.pick(rng, ap.FABRIC + ap.PLASTIC, 0.06)
    band = ap.pick(rng, ((0.9, 0.8, 0.3), (0.95, 0.95, 0.92), (0.1, 0.1, 0.1)), 0.03)
    bands = [cover] * 8
    for i in rng.choice(np.arange(1, 7), size=int(rng.integers(1, 3)), replace=False):
        bands[int(i)] = band
    spine = ap.stripes(bands, 2, h / 8)
    pages = ap.jitter(rng, ap.PAGES, 0.03)
    paint = ap.by_face(cover, front=spine, top=pages, bottom=pages, back=pages)
    parts = [box((-t / 2, -d / 2, 0), (t / 2, d / 2, h), paint, cell=(None, None, h / 8))]
    return assemble("book", parts, cover)


def build_trash_can(rng: np.random.Generator) -> ObjectModel:
    """A waste bin: a round metal pedal bin with a lid, or an open plastic bin with a dark bag."""
    color = ap.pick(rng, ap.METAL[:3] + ap.PLASTIC, 0.03)
    h = rng.uniform(0.3, 0.5)
    if rng.random() < 0.5:                    # round, with lid and pedal
        r = rng.uniform(0.12, 0.16)
        parts = [frustum((0, 0, 0), (0, 0, h), r, r,
                         ap.stripes([color, ap.shade(color, 0.9)], 2, h / 4), segments=16, rings=4),
                 frustum((0, 0, h), (0, 0, h + 0.03), r * 1.02, r * 0.9, ap.shade(color, 0.8),
                         segments=16),
                 box((-0.04, -r - 0.04, 0.01), (0.04, -r + 0.01, 0.03), (0.15, 0.15, 0.15))]
        return assemble("trash can", parts, color)
    r0, r1 = rng.uniform(0.1, 0.13), rng.uniform(0.14, 0.18)
    parts = [frustum((0, 0, 0), (0, 0, h), r0, r1, color, segments=14, caps=(True, False)),
             frustum((0, 0, 0.01), (0, 0, h - 0.005), r0 * 0.93, r1 * 0.93, ap.shade(color, 0.6),
                     segments=14, caps=(False, False)),
             cylinder(0, 0, h * 0.3, h * 0.45, r0 * 1.1, (0.12, 0.12, 0.13), segments=12),
             frustum((0, 0, h - 0.02), (0, 0, h), r1 * 1.03, r1 * 1.03, (0.12, 0.12, 0.13),
                     segments=14, caps=(False, False))]
    return assemble("trash can", parts, color)


def build_vase(rng: np.random.Generator) -> ObjectModel:
    """A vase (18-40 cm): a bulging body and a narrow neck in glazed ceramic, sometimes banded."""
    h, r = rng.uniform(0.18, 0.4), rng.uniform(0.05, 0.1)
    color = ap.pick(rng, ap.CERAMIC + ap.TERRACOTTA + ap.PLASTIC[:4], 0.05)
    paint = color if rng.random() < 0.5 else ap.stripes([color, ap.pick(rng, ap.PLASTIC), color,
                                                         color], 2, h / 8)
    profile = [(0.0, r * 0.6), (0.3, r), (0.6, r * 0.8), (0.8, r * 0.4), (1.0, r * 0.5)]
    parts = []
    for (z0, ra), (z1, rb) in zip(profile[:-1], profile[1:]):
        parts.append(frustum((0, 0, z0 * h), (0, 0, z1 * h), ra, rb, paint, segments=14, rings=2,
                             caps=(z0 == 0.0, False)))
    return assemble("vase", parts, color)


def build_bowl(rng: np.random.Generator) -> ObjectModel:
    """A bowl (12-26 cm across): a flared open body on a foot ring, fruit inside sometimes."""
    r, h = rng.uniform(0.06, 0.13), rng.uniform(0.05, 0.09)
    color = ap.pick(rng, ap.CERAMIC + ap.PLASTIC + ap.WOOD[:2], 0.04)
    parts = [frustum((0, 0, 0), (0, 0, 0.01), r * 0.45, r * 0.45, ap.shade(color, 0.9),
                     segments=14),
             frustum((0, 0, 0.01), (0, 0, h), r * 0.5, r, color, segments=16, rings=2,
                     caps=(True, False)),
             frustum((0, 0, 0.015), (0, 0, h - 0.003), r * 0.45, r * 0.95, ap.shade(color, 0.85),
                     segments=16, caps=(False, False))]
    if rng.random() < 0.5:
        for _ in range(int(rng.integers(2, 5))):
            a, rr = rng.uniform(0, 2 * np.pi), rng.uniform(0, r * 0.4)
            fr = rng.uniform(0.025, 0.035)
            parts.append(ellipsoid((rr * np.cos(a), rr * np.sin(a), h * 0.55 + fr * 0.5),
                                   (fr, fr, fr),
                                   ap.pick(rng,
                                           ((0.85, 0.15, 0.1), (0.95, 0.75, 0.1), (0.4, 0.7, 0.2))),
                                   segments=8, bands=5))
    return assemble("bowl", parts, color)
