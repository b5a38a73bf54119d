"""Builders for electronics: tv, monitor, laptop, microwave.

Same contract as :mod:`clr3d_core.datagen.furniture`. Screens face -y. A tv's screen is dark (it
is off); a monitor's and a laptop's screens show a lit desktop (a pale background with windows),
which is what tells them apart from a tv at a glance besides their size.
"""

from __future__ import annotations

import numpy as np

from . import appearance as ap
from .parts import assemble, box, panel, rotated
from .structures import ObjectModel, PartMesh

BEZEL = (0.07, 0.07, 0.08)


def _desktop(rng: np.random.Generator, x_range: tuple[float, float], z_range: tuple[float, float]):
    """A painter for a lit screen in the x-z plane: a coloured wallpaper with 1-3 light windows
    and a dark task bar at the bottom."""
    wall = ap.jitter(rng,
                     ((0.25, 0.45, 0.75), (0.20, 0.55, 0.55),
                      (0.45, 0.35, 0.60))[int(rng.integers(3))], 0.06)
    wins = []
    for _ in range(int(rng.integers(1, 4))):
        u0, v0 = rng.uniform(0.05, 0.5), rng.uniform(0.15, 0.5)
        wins.append((u0, u0 + rng.uniform(0.25, 0.45), v0, v0 + rng.uniform(0.25, 0.4)))
    (x0, x1), (z0, z1) = x_range, z_range

    def paint(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        u = (points[:, 0] - x0) / (x1 - x0)
        v = (points[:, 2] - z0) / (z1 - z0)
        out = np.tile(wall, (len(points), 1))
        for i, (a, b, c, d) in enumerate(wins):
            inside = (u > a) & (u < b) & (v > c) & (v < d)
            out[inside] = (0.93, 0.94, 0.95) if i % 2 == 0 else (0.85, 0.88, 0.92)
            out[inside & (v > d - 0.06)] = (0.55, 0.60, 0.70)
        out[v < 0.07] = (0.12, 0.13, 0.16)
        return out

    return paint


def _screen(w: float, h: float, t: float, z0: float, y_front: float, bezel_w: float, face,
            bezel=BEZEL, cells: tuple[int, int] = (12, 8)) -> list[PartMesh]:
    """A flat panel: a bezel box (x in [-w/2, w/2], z in [z0, z0+h], front face at ``y_front``)
    and a screen face just in front of it."""
    parts = [box((-w / 2, y_front, z0), (w / 2, y_front + t, z0 + h), bezel)]
    sx0, sx1, sz0, sz1 = -w / 2 + bezel_w, w / 2 - bezel_w, z0 + bezel_w, z0 + h - bezel_w
    parts.append(panel((sx0, y_front - 0.002, sz0), (sx1 - sx0, 0, 0), (0, 0, sz1 - sz0),
                       face(sx0, sx1, sz0, sz1), cells))
    return parts


def _dark_screen(rng: np.random.Generator):
    glass = ap.jitter(rng, ap.SCREEN, 0.02)

    def make(x0: float, x1: float, z0: float, z1: float):
        def paint(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
            u = (points[:, 0] - x0) / (x1 - x0) + (points[:, 2] - z0) / (z1 - z0)
            return np.where((np.abs(u - 1.3) < 0.12)[:, None], glass + 0.06, glass)
        return paint

    return make


def _tv(rng: np.random.Generator, wall: bool) -> ObjectModel:
    w = rng.uniform(0.8, 1.6)
    h, t = w * 9 / 16, rng.uniform(0.03, 0.06)
    bezel = rng.uniform(0.01, 0.03)
    body = ap.pick(rng, (BEZEL, (0.18, 0.18, 0.2), (0.45, 0.46, 0.48)), 0.02)
    if wall:
        parts = _screen(w, h, t, 0.0, -t, bezel, _dark_screen(rng), body, (8, 6))
        return assemble("tv", parts, body)
    lift = rng.uniform(0.05, 0.1)
    parts = _screen(w, h, t, lift, -t / 2, bezel, _dark_screen(rng), body, (8, 6))
    foot = ap.pick(rng, ((0.1, 0.1, 0.1), (0.55, 0.56, 0.58)), 0.02)
    if rng.random() < 0.5:                    # a central pedestal
        fd = rng.uniform(0.18, 0.25)
        parts += [box((-0.03, -0.01, 0.01), (0.03, 0.02, lift + 0.1), foot),
                  box((-w * 0.18, -fd / 2, 0.0), (w * 0.18, fd / 2, 0.015), foot)]
    else:                                     # two feet near the ends
        for sx in (-1, 1):
            x = sx * w * 0.38
            parts += [box((x - 0.015, -0.01, 0.0), (x + 0.015, 0.01, lift + 0.05), foot),
                      box((x - 0.02, -0.1, 0.0), (x + 0.02, 0.06, 0.015), foot)]
    return assemble("tv", parts, body)


def build_tv(rng: np.random.Generator) -> ObjectModel:
    """A flat tv (0.8-1.6 m wide, 16:9) with a dark screen facing -y, on a pedestal or two feet,
    for a tv stand or another top."""
    return _tv(rng, wall=False)


def build_wall_tv(rng: np.random.Generator) -> ObjectModel:
    """A wall-mounted flat tv: the same panel without a stand, its flat back at +y."""
    return _tv(rng, wall=True)


def build_monitor(rng: np.random.Generator) -> ObjectModel:
    """A desk monitor (45-70 cm wide): a lit screen on a neck and a flat foot."""
    w = rng.uniform(0.45, 0.7)
    h = w * rng.choice([9 / 16, 10 / 16])
    t = rng.uniform(0.015, 0.03)
    lift = rng.uniform(0.08, 0.14)
    body = ap.pick(rng, ((0.08, 0.08, 0.09), (0.7, 0.71, 0.73), (0.92, 0.92, 0.92)), 0.02)
    parts = _screen(w, h, t, lift, -t / 2, rng.uniform(0.008, 0.015), lambda x0, x1, z0,
                    z1: _desktop(rng, (x0, x1), (z0, z1)))
    parts[0] = box((-w / 2, -t / 2, lift), (w / 2, t / 2, lift + h), body)
    fd = rng.uniform(0.16, 0.22)
    parts += [box((-0.025, t / 2, 0.01), (0.025, t / 2 + 0.03, lift + h * 0.5), body),
              box((-0.11, -fd / 2 + 0.03, 0.0), (0.11, fd / 2 + 0.03, 0.012), body)]
    return assemble("monitor", parts, body)


def build_laptop(rng: np.random.Generator) -> ObjectModel:
    """An open laptop: a base with a dark keyboard and a touchpad, a lid tilted back 100-125
    degrees whose inner face shows a lit screen."""
    w, d = rng.uniform(0.30, 0.38), rng.uniform(0.21, 0.26)
    bt, lt = rng.uniform(0.015, 0.022), rng.uniform(0.006, 0.01)
    shell = ap.pick(rng,
                    ((0.75, 0.76, 0.78), (0.2, 0.2, 0.22), (0.9, 0.9, 0.9), (0.55, 0.58, 0.62)),
                    0.02)
    keys_c = ap.checker((0.1, 0.1, 0.12), (0.2, 0.2, 0.22), 0.022)
    parts = [box((-w / 2, -d / 2, 0.0), (w / 2, d / 2, bt), shell)]
    kx, ky0, ky1 = w / 2 - 0.025, -d / 2 + d * 0.45, d / 2 - 0.02
    parts.append(panel((-kx, ky0, bt + 0.0005), (2 * kx, 0, 0), (0, ky1 - ky0, 0), keys_c,
                       (int(2 * kx / 0.022), int((ky1 - ky0) / 0.022))))
    parts.append(panel((-0.05, -d / 2 + 0.02, bt + 0.0005), (0.1, 0, 0), (0, d * 0.3, 0),
                       ap.shade(shell, 0.85)))
    # the closed lid lies on the base; open it about the back hinge line
    angle = np.deg2rad(rng.uniform(100, 125))
    lid = [box((-w / 2, -d / 2, bt), (w / 2, d / 2, bt + lt), shell)]
    face = _desktop(rng, (-w / 2 + 0.015, w / 2 - 0.015), (-d / 2 + 0.015, d / 2 - 0.02))
    # the screen is on the lid's underside while closed (faces -z); its painter sees y as z
    lid.append(panel((-w / 2 + 0.015, d / 2 - 0.02, bt - 0.0005), (w - 0.03, 0, 0),
                     (0, -(d - 0.035), 0), lambda p, n: face(p[:, [0, 2, 1]] * [1, 1, -1], n),
                     (10, 7)))
    hinge = (0.0, d / 2, bt)
    parts += [rotated(p, "x", -angle, hinge) for p in lid]
    return assemble("laptop", parts, shell)


def build_microwave(rng: np.random.Generator) -> ObjectModel:
    """A microwave oven: a box with a dark glass door on the left, a keypad panel on the right and
    a door handle."""
    w, d, h = rng.uniform(0.45, 0.55), rng.uniform(0.34, 0.40), rng.uniform(0.26, 0.32)
    color = ap.pick(rng, ap.APPLIANCE + ((0.55, 0.56, 0.58),), 0.02)
    panel_w = w * 0.26
    parts = [box((-w / 2, -d / 2, 0.01), (w / 2, d / 2, h), color)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(box((sx * (w / 2 - 0.04) - 0.015, sy * (d / 2 - 0.04) - 0.015, 0.0),
                             (sx * (w / 2 - 0.04) + 0.015, sy * (d / 2 - 0.04) + 0.015, 0.01),
                             (0.1, 0.1, 0.1)))
    gx0, gx1 = -w / 2 + 0.03, w / 2 - panel_w - 0.03
    parts.append(panel((gx0, -d / 2 - 0.002, 0.04), (gx1 - gx0, 0, 0), (0, 0, h - 0.08),
                       (0.06, 0.06, 0.07)))
    parts.append(box((w / 2 - panel_w - 0.03, -d / 2 - 0.03, 0.06),
                     (w / 2 - panel_w - 0.015, -d / 2, h - 0.05), ap.shade(color, 0.75)))
    px0 = w / 2 - panel_w + 0.01
    parts.append(panel((px0, -d / 2 - 0.002, h - 0.07), (panel_w - 0.03, 0, 0), (0, 0, 0.035),
                       (0.1, 0.25, 0.2)))
    parts.append(panel((px0, -d / 2 - 0.002, 0.05), (panel_w - 0.03, 0, 0), (0, 0, h * 0.5),
                       ap.checker(ap.shade(color, 0.7), ap.shade(color, 0.95), 0.02, axes=(0, 2)),
                       (4, 6)))
    return assemble("microwave", parts, color)
