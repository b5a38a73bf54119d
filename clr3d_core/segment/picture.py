"""The floor-plan picture: rooms coloured, walls dark, every instance's xy box outlined.

Image axes: world +x to the right, world +y up (row 0 is the largest y). Each floor-plan cell
becomes ``scale`` x ``scale`` pixels.
"""

from __future__ import annotations

import colorsys

import numpy as np

from .structures import Segmentation

WALL_RGB = (60, 60, 60)
OUTSIDE_RGB = (255, 255, 255)


def _palette(n: int, saturation: float, value: float, offset: float = 0.0) -> np.ndarray:
    """(n, 3) uint8 well-separated colours (golden-ratio hue steps)."""
    hues = (offset + np.arange(n) * 0.618034) % 1.0
    return np.array([[int(255 * c) for c in colorsys.hsv_to_rgb(h, saturation, value)]
                     for h in hues], np.uint8).reshape(-1, 3)


def floor_plan_image(seg: Segmentation, max_side: int = 900) -> np.ndarray:
    """(H, W, 3) uint8 picture of ``seg``'s floor plan with rooms, walls and instance boxes.

    Raises ValueError when the segmentation has no floor plan (no floor voxel was labelled).
    """
    from PIL import Image, ImageDraw

    plan = seg.plan
    if plan is None:
        raise ValueError("the segmentation has no floor plan")
    nx, ny = plan.rooms.shape
    scale = max(1, max_side // max(nx, ny))
    rooms_rgb = _palette(max(1, int(plan.rooms.max(initial=-1)) + 1), 0.35, 0.97)
    img = np.empty((nx, ny, 3), np.uint8)
    img[:] = OUTSIDE_RGB
    inside = plan.rooms >= 0
    img[inside] = rooms_rgb[plan.rooms[inside]]
    img[plan.walls] = WALL_RGB
    img = np.repeat(np.repeat(img.transpose(1, 0, 2)[::-1], scale, 0), scale, 1)
    pil = Image.fromarray(np.ascontiguousarray(img))
    draw = ImageDraw.Draw(pil)
    labels = sorted({i.label for i in seg.instances})
    inst_rgb = _palette(max(1, len(labels)), 0.9, 0.6, 0.3)
    h = ny * scale

    def px(x: float, y: float) -> tuple[float, float]:
        return ((x - plan.origin[0]) / plan.cell_size * scale + scale / 2,
                h - ((y - plan.origin[1]) / plan.cell_size * scale + scale / 2))

    for inst in seg.instances:
        colour = tuple(int(c) for c in inst_rgb[labels.index(inst.label)])
        x0, y1 = px(inst.box_min[0], inst.box_min[1])
        x1, y0 = px(inst.box_max[0], inst.box_max[1])
        draw.rectangle([x0, y0, x1, y1], outline=colour, width=max(1, scale // 2))
        draw.text((x0 + 2, y0 + 1), str(inst.id), fill=colour)
    for room in seg.rooms:
        if len(room.polygon):
            cx, cy = px(*room.polygon.mean(0))
            draw.text((cx, cy), f"room {room.id}", fill=(0, 0, 0))
    return np.asarray(pil)
