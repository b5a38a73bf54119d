"""Preview pictures of a generated scene: a top-down floor plan and a contact sheet of views.

* :func:`floorplan_image`: looking down the world z axis (world +y is up in the picture, +x to the
  right), rooms filled by type and named, walkable floor tinted, walls, doors and windows, objects
  as outlined boxes with their labels, the camera trajectory and the numbered capture points.
* :func:`contact_sheet`: sample views, each as colour | depth | instance ids in false colour.

Both return (H, W, 3) uint8 RGB arrays; :func:`write_previews` writes them as PNGs.
"""

from __future__ import annotations

import colorsys
import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .. import storage
from ..scene.structures import GroundTruth
from .agent import OccupancyGrid, points_in_polygon
from .raycast import RenderedView

log = logging.getLogger(__name__)

ROOM_COLORS = {
    "bedroom": (205, 218, 240), "living room": (236, 224, 196), "kitchen": (214, 236, 204),
    "bathroom": (200, 232, 236), "office": (232, 214, 232), "dining room": (242, 212, 200),
}
"""Fill colour (RGB) of each room type in the floor plan; other types get a grey."""

_STRUCTURE_COLORS = {"wall": (70, 70, 78), "window": (110, 170, 220)}
_DOOR_COLOR = (150, 100, 60)
_MAX_POINT_NUMBERS = 60  # more capture points than this: only every k-th is numbered

# depth false colour: control points (metres, RGB) of a dark-blue -> cyan -> yellow -> red ramp
_DEPTH_RAMP = np.array([[0.0, 20, 20, 90], [1.0, 30, 90, 200], [2.0, 40, 190, 200],
                        [3.0, 230, 220, 60], [4.0, 220, 90, 40], [6.0, 120, 20, 30]])


def _font(size: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def depth_colors(depth: np.ndarray) -> np.ndarray:
    """(H, W) float metres -> (H, W, 3) uint8 on a fixed 0-6 m ramp; black where depth is 0."""
    d = np.asarray(depth, dtype=np.float64)
    rgb = np.stack([np.interp(d, _DEPTH_RAMP[:, 0], _DEPTH_RAMP[:, c]) for c in (1, 2, 3)], -1)
    rgb[~(d > 0)] = 0
    return rgb.astype(np.uint8)


def id_colors(ids: np.ndarray) -> np.ndarray:
    """(H, W) int instance ids -> (H, W, 3) uint8 distinct colours (golden-ratio hues); 0 black."""
    ids = np.asarray(ids)
    uniq, inv = np.unique(ids, return_inverse=True)
    table = np.array([(0, 0, 0) if i == 0 else
                      tuple(int(255 * c) for c in colorsys.hsv_to_rgb(
                          (i * 0.6180339887) % 1.0, 0.55 + 0.35 * ((i * 7) % 3) / 2, 0.95))
                      for i in uniq], dtype=np.uint8)
    return table[inv.reshape(ids.shape)]


def _room_color(kind: str) -> tuple[int, int, int]:
    return ROOM_COLORS.get(kind, (222, 222, 222))


def _polygon_centroid(poly: np.ndarray) -> np.ndarray:
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    a = cross.sum() / 2
    if abs(a) < 1e-12:
        return poly.mean(axis=0)
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6 * a)


class _Canvas:
    """World xy (metres) -> picture pixels, +y up."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, max_side_px: int) -> None:
        self.lo, self.hi = lo, hi
        self.scale = max_side_px / float(max(hi - lo))
        self.size = (int(np.ceil((hi[0] - lo[0]) * self.scale)),
                     int(np.ceil((hi[1] - lo[1]) * self.scale)))

    def px(self, xy) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        return np.stack([(xy[:, 0] - self.lo[0]) * self.scale,
                         (self.hi[1] - xy[:, 1]) * self.scale], axis=1)

    def rect(self, lo, hi) -> list[float]:
        (x0, y1), (x1, y0) = self.px([lo[:2], hi[:2]])
        return [float(x0), float(y0), float(x1), float(y1)]


def _place_label(draw, text, at, font, taken, bounds) -> tuple[float, float] | None:
    """Top-left of a label near ``at`` that overlaps no rectangle in ``taken``."""
    l, t, r, b = draw.textbbox((0, 0), text, font=font)
    w, h = r - l + 6, b - t + 4
    x, y = at
    for dx, dy in ((0, 0), (0, -h), (0, h), (w / 2 + 4, 0), (-w / 2 - 4, 0), (0, -2 * h),
                   (0, 2 * h), (w, -h), (-w, h)):
        box = (x - w / 2 + dx, y - h / 2 + dy, x + w / 2 + dx, y + h / 2 + dy)
        if box[0] < 0 or box[1] < 0 or box[2] > bounds[0] or box[3] > bounds[1]:
            continue
        if all(box[2] <= o[0] or box[0] >= o[2] or box[3] <= o[1] or box[1] >= o[3] for o in taken):
            taken.append(box)
            return box[0], box[1]
    return None


def floorplan_image(gt: GroundTruth, grid: OccupancyGrid | None = None,
                    route: Sequence[np.ndarray] = (), points: np.ndarray | None = None,
                    px_per_m: tuple[float, float] = (70.0, 170.0),
                    max_side_px: int = 1100) -> np.ndarray:
    """Top-down plan of a scene; see the module docstring.

    Parameters
    ----------
    gt : rooms (floor polygons), objects and structures (axis-aligned boxes), world frame.
    grid : free floor to tint, or None.
    route : polylines (m, 2) world xy the camera walked, in order.
    points : (k, 2+) world xy of the capture points in visiting order (numbered), or None.
    px_per_m, max_side_px : the scale is ``max_side_px`` over the longer side of the scene,
        kept within ``px_per_m`` (so that a large house stays readable).
    """
    from PIL import Image, ImageDraw

    polys = [np.asarray(r.floor_polygon, dtype=np.float64) for r in gt.rooms]
    boxes = [np.asarray(o.box_min[:2]) for o in (*gt.objects, *gt.structures)] + \
            [np.asarray(o.box_max[:2]) for o in (*gt.objects, *gt.structures)]
    corners = np.concatenate(polys + [np.reshape(boxes, (-1, 2))]) if polys or boxes else \
        np.zeros((1, 2))
    lo, hi = corners.min(axis=0) - 0.4, corners.max(axis=0) + 0.4
    extent = float(max(hi - lo))
    cv = _Canvas(lo, hi, extent * float(np.clip(max_side_px / extent, *px_per_m)))
    img = Image.new("RGB", cv.size, (250, 250, 248))
    draw = ImageDraw.Draw(img, "RGBA")
    for room, poly in zip(gt.rooms, polys):
        draw.polygon([tuple(p) for p in cv.px(poly)], fill=_room_color(room.type))
    if grid is not None:  # tint the floor the agent can walk on
        w, h = cv.size
        u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
        xy = np.stack([lo[0] + u.ravel() / cv.scale, hi[1] - v.ravel() / cv.scale], axis=1)
        free = grid.is_free(xy).reshape(h, w)
        a = np.asarray(img).astype(np.float64)
        a[free] = a[free] * 0.75 + 255 * 0.25
        img = Image.fromarray(a.astype(np.uint8))
        draw = ImageDraw.Draw(img, "RGBA")
    for s in gt.structures:
        color = _STRUCTURE_COLORS.get(s.label)
        rect = cv.rect(np.asarray(s.box_min), np.asarray(s.box_max))
        if s.label == "door":  # an open door leaf: its swing area, lightly
            draw.rectangle(rect, fill=(*_DOOR_COLOR, 60), outline=(*_DOOR_COLOR, 200))
        elif color is not None and s.box_min[2] < 1.0:  # what stands on the floor (no lintels)
            draw.rectangle(rect, fill=color)
    for poly in polys:
        draw.line([tuple(p) for p in cv.px(np.concatenate([poly, poly[:1]]))],
                  fill=(90, 90, 100), width=1)
    taken: list[tuple] = []
    small = _font(int(np.clip(cv.scale * 0.11, 11, 15)))
    big = _font(int(np.clip(cv.scale * 0.16, 14, 22)))
    # objects: those on the floor first (they are drawn under what stands on them)
    objects = sorted(gt.objects, key=lambda o: (o.support is not None, o.box_min[2]))
    for o in objects:
        c = np.clip(np.asarray(o.color) * 255, 0, 255)
        edge = tuple(int(v) for v in c * 0.55)
        draw.rectangle(cv.rect(np.asarray(o.box_min), np.asarray(o.box_max)),
                       fill=(*[int(v) for v in c], 150), outline=edge,
                       width=2 if o.support is None else 1)
    for path in route:
        if len(path) > 1:
            draw.line([tuple(p) for p in cv.px(np.asarray(path)[:, :2])],
                      fill=(230, 110, 20, 190), width=2)
    tiny = _font(int(np.clip(cv.scale * 0.08, 9, 12)))
    if points is not None and len(points):
        r = max(4.0, cv.scale * 0.05)
        for i, p in enumerate(cv.px(np.asarray(points)[:, :2])):
            draw.ellipse([p[0] - r, p[1] - r, p[0] + r, p[1] + r], fill=(230, 110, 20),
                         outline=(120, 50, 0))
            taken.append((p[0] - r, p[1] - r, p[0] + r, p[1] + r))
        every = int(np.ceil(len(points) / _MAX_POINT_NUMBERS))
        for i, p in enumerate(cv.px(np.asarray(points)[:, :2])):
            if i % every == 0 or i == len(points) - 1:
                draw.text((p[0] + r + 1, p[1] - r - 1), str(i), fill=(120, 50, 0), font=tiny,
                          anchor="lb")
    object_rects = [tuple(cv.rect(np.asarray(o.box_min), np.asarray(o.box_max)))
                    for o in gt.objects]
    for room, poly in zip(gt.rooms, polys):  # room names where no object is, then objects
        _room_label(draw, room.type, poly, cv, big, taken, object_rects)
    for o in objects:
        at = tuple(cv.px(o.center[:2])[0])
        pos = _place_label(draw, o.label, at, small, taken, cv.size)
        if pos is None:
            continue
        l, t, r, b = draw.textbbox((0, 0), o.label, font=small)
        draw.rectangle([pos[0], pos[1], pos[0] + r - l + 6, pos[1] + b - t + 4],
                       fill=(255, 255, 255, 200))
        draw.text((pos[0] + 3 - l, pos[1] + 2 - t), o.label, fill=(20, 20, 20), font=small)
    return np.asarray(_with_header(img, gt, points, cv.scale))


def _with_header(img, gt: GroundTruth, points, scale: float):
    """The plan below a title line, with a 1 m scale bar at the right of the title."""
    from PIL import Image, ImageDraw

    band = 40
    out = Image.new("RGB", (max(img.width, 520), img.height + band), (250, 250, 248))
    out.paste(img, (0, band))
    draw = ImageDraw.Draw(out)
    n_rooms = len(gt.rooms)
    title = (f"{gt.scene_id} ({gt.level}): {n_rooms} room{'s' if n_rooms != 1 else ''}, "
             f"{len(gt.objects)} objects")
    if points is not None:
        title += f", {len(points)} capture points"
    draw.text((10, 10), title, fill=(30, 30, 30), font=_font(18))
    x1 = out.width - 14
    draw.line([(x1 - scale, 16), (x1, 16)], fill=(30, 30, 30), width=3)
    draw.text((x1 - scale / 2, 20), "1 m", fill=(30, 30, 30), font=_font(12), anchor="mt")
    return out


def _room_label(draw, text, poly, cv: _Canvas, font, taken, avoid) -> None:
    """Write a room's name inside it, as near its centroid as no object or label is in the way."""
    l, t, r, b = draw.textbbox((0, 0), text, font=font)
    w, h = r - l + 6, b - t + 4
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], 25), np.linspace(lo[1], hi[1], 25))
    cand = np.stack([gx.ravel(), gy.ravel()], axis=1)
    cand = cand[points_in_polygon(cand, poly)]
    centre = _polygon_centroid(poly)
    cand = np.concatenate([centre[None], cand[np.argsort(np.linalg.norm(cand - centre, axis=1))]])
    blocked = list(taken) + list(avoid)
    for x, y in cv.px(cand):
        box = (x - w / 2, y - h / 2, x + w / 2, y + h / 2)
        corners = np.array([[box[0], box[1]], [box[2], box[1]], [box[2], box[3]], [box[0], box[3]]])
        world = np.stack([cv.lo[0] + corners[:, 0] / cv.scale, cv.hi[1] - corners[:, 1] / cv.scale],
                         axis=1)
        if not points_in_polygon(world, poly).all():
            continue
        if all(box[2] <= o[0] or box[0] >= o[2] or box[3] <= o[1] or box[1] >= o[3]
               for o in blocked):
            taken.append(box)
            draw.text((box[0] + 3 - l, box[1] + 2 - t), text, fill=(40, 40, 70), font=font)
            return


def contact_sheet(views: Sequence[tuple[str, RenderedView]], columns: int = 4,
                  tile_px: int = 160) -> np.ndarray:
    """A grid of sample views, each as colour | depth | instance ids with a caption above.

    views : (caption, view) pairs; every view is scaled to ``tile_px`` on its longer side.
    """
    from PIL import Image, ImageDraw

    if not views:
        raise ValueError("contact_sheet needs at least one view")
    h0, w0 = views[0][1].depth.shape
    s = tile_px / max(h0, w0)
    tw, th = max(1, int(round(w0 * s))), max(1, int(round(h0 * s)))
    gap, cap = 6, 18
    cell_w, cell_h = 3 * tw + 2 * 2, th + cap
    columns = max(1, min(columns, len(views)))
    rows = int(np.ceil(len(views) / columns))
    sheet = Image.new("RGB", (columns * cell_w + (columns + 1) * gap,
                              rows * cell_h + (rows + 1) * gap + 22), (245, 245, 245))
    draw = ImageDraw.Draw(sheet)
    font = _font(12)
    draw.text((gap, 4), "colour | depth (0-6 m) | instance ids", fill=(40, 40, 40), font=font)
    for n, (caption, v) in enumerate(views):
        r, c = divmod(n, columns)
        x = gap + c * (cell_w + gap)
        y = 22 + gap + r * (cell_h + gap)
        draw.text((x, y + 2), caption, fill=(40, 40, 40), font=font)
        for k, arr in enumerate((v.color, depth_colors(v.depth), id_colors(v.ids))):
            tile = Image.fromarray(arr).resize((tw, th), Image.NEAREST if k else Image.BILINEAR)
            sheet.paste(tile, (x + k * (tw + 2), y + cap))
    return np.asarray(sheet)


def write_previews(folder: str | Path, gt: GroundTruth, grid: OccupancyGrid | None,
                   route: Sequence[np.ndarray], points: np.ndarray | None,
                   views: Sequence[tuple[str, RenderedView]]) -> tuple[Path, Path | None]:
    """Write ``folder/floorplan.png`` and (if there are views) ``folder/views.png``."""
    folder = Path(folder)
    plan = folder / "floorplan.png"
    storage.write_png(plan, floorplan_image(gt, grid, route, points))
    sheet = None
    if views:
        sheet = folder / "views.png"
        storage.write_png(sheet, contact_sheet(views))
    log.debug("wrote previews to %s", folder)
    return plan, sheet
