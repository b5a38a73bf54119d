"""A rendering made into a picture for people: an optional title above, the legend below.

The legend strip holds one swatch and name per legend entry, laid out left to right and wrapped
onto as many rows as the picture's width needs; the title is wrapped at word boundaries. Text uses
PIL's default font.
"""

from __future__ import annotations

import numpy as np

from .renderer import Rendering

_PAD = 4
_STRIP_RGB = (245, 245, 245)
_TEXT_RGB = (20, 20, 20)


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType sizes
        return ImageFont.load_default()


def _wrap(draw, text: str, font, width: int) -> list[str]:
    """``text`` broken into lines no wider than ``width`` pixels (a long word stays whole)."""
    lines: list[str] = []
    for paragraph in text.splitlines() or [""]:
        line = ""
        for word in paragraph.split():
            trial = f"{line} {word}".strip()
            if line and draw.textlength(trial, font=font) > width:
                lines.append(line)
                line = word
            else:
                line = trial
        lines.append(line)
    return lines


def picture_with_legend(rendering: Rendering, title: str = "",
                        font_size: int | None = None) -> np.ndarray:
    """``rendering.image`` with ``title`` above and its legend below.

    Returns (H', W, 3) uint8 RGB with H' >= H (the image's width is kept). ``font_size``
    defaults to about 1/24 of the width, at least 10 px.
    """
    from PIL import Image, ImageDraw

    image = np.asarray(rendering.image)
    h, w = image.shape[:2]
    size = int(font_size) if font_size else max(10, w // 24)
    font = _font(size)
    probe = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    line_h = size + _PAD + 2
    title_lines = _wrap(probe, title, font, w - 2 * _PAD) if title.strip() else []
    # legend layout: entries left to right, a new row when the next one does not fit
    swatch = size
    placed, x, row = [], _PAD, 0
    for name, rgb in rendering.legend:
        item_w = swatch + _PAD + int(np.ceil(probe.textlength(name, font=font))) + 3 * _PAD
        if x > _PAD and x + item_w > w:
            x, row = _PAD, row + 1
        placed.append((x, row, name, rgb))
        x += item_w
    rows = row + 1 if placed else 0
    top = len(title_lines) * line_h + (2 * _PAD if title_lines else 0)
    bottom = rows * line_h + (2 * _PAD if rows else 0)
    canvas = Image.new("RGB", (w, top + h + bottom), _STRIP_RGB)
    canvas.paste(Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8)), (0, top))
    draw = ImageDraw.Draw(canvas)
    for i, line in enumerate(title_lines):
        draw.text((_PAD, _PAD + i * line_h), line, fill=_TEXT_RGB, font=font)
    y0 = top + h + _PAD
    for x, row, name, rgb in placed:
        y = y0 + row * line_h
        draw.rectangle([x, y + 1, x + swatch - 1, y + swatch], fill=tuple(int(c) for c in rgb),
                       outline=_TEXT_RGB)
        draw.text((x + swatch + _PAD, y), name, fill=_TEXT_RGB, font=font)
    return np.asarray(canvas)
