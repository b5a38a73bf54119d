"""Draw the CLR3D icon: a 3x3x3 block of voxels seen isometrically, the front top voxel lifted and
lit orange (an answer highlighted in a voxel scene), on a dark rounded square.

    python packaging/make_icon.py [--out assets/icons] [--size 256] [--force]

writes ``clr3d.svg`` (the scalable icon) and ``clr3d.png`` (``size`` x ``size`` RGBA) from one list
of polygons, so both always show the same picture. Existing files that differ are replaced only
with ``--force``. The output is deterministic: the same command writes the same files.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "assets" / "icons"

CANVAS = 256.0  # drawing units: the icon is designed on a 256 x 256 canvas, y pointing down
BACKGROUND = "#1d2b45"
EDGE = "#111a2e"
EDGE_WIDTH = 2.0
VOXEL = 31.0  # edge of one voxel in drawing units
LIFT = 0.45  # how far the highlighted voxel floats above its place, in voxels
# (top, left = +y face, right = +x face) colours: light from the upper left.
BLUE = ("#8dbcec", "#4479bb", "#2c5792")
ORANGE = ("#ffcb73", "#f39a33", "#c96f12")
HIGHLIGHT = (2, 2, 2)


@dataclass(frozen=True)
class Polygon:
    """One filled, outlined polygon of the icon.

    points : ((x, y), ...) in drawing units on the 256 x 256 canvas, y down.
    fill : "#rrggbb".
    """

    points: tuple[tuple[float, float], ...]
    fill: str


def _project(x: float, y: float, z: float) -> tuple[float, float]:
    """Isometric projection of a voxel-grid point (z up) onto the canvas.

    The block spans 5.2 x 6 voxels on screen; its centre (1.5, 1.5, 1.5) lands on the canvas
    centre, moved down by a quarter voxel to leave room for the lifted voxel.
    """
    c = math.cos(math.radians(30.0))
    u = (x - y) * c * VOXEL
    v = ((x + y) * 0.5 - z) * VOXEL  # the centre (1.5, 1.5, 1.5) projects to (0, 0)
    return (round(CANVAS / 2 + u, 2), round(CANVAS / 2 + 0.25 * VOXEL + v, 2))


def _voxel_faces(x: int, y: int, z: float, colours: tuple[str, str, str],
                 visible: tuple[bool, bool, bool]) -> list[Polygon]:
    top, left, right = colours
    faces = []
    if visible[0]:
        faces.append(Polygon(tuple(_project(*p) for p in (
            (x, y, z + 1), (x + 1, y, z + 1), (x + 1, y + 1, z + 1), (x, y + 1, z + 1))), top))
    if visible[1]:
        faces.append(Polygon(tuple(_project(*p) for p in (
            (x, y + 1, z), (x + 1, y + 1, z), (x + 1, y + 1, z + 1), (x, y + 1, z + 1))), left))
    if visible[2]:
        faces.append(Polygon(tuple(_project(*p) for p in (
            (x + 1, y, z), (x + 1, y + 1, z), (x + 1, y + 1, z + 1), (x + 1, y, z + 1))), right))
    return faces


def icon_polygons() -> list[Polygon]:
    """The voxel faces of the icon, back to front (painter's order by x + y + z).

    A face is drawn only where no neighbouring voxel covers it; the highlighted voxel, lifted out of
    the block, shows all three faces and uncovers the top of the voxel below it.
    """
    n = 3
    cells = [(x, y, z) for x in range(n) for y in range(n) for z in range(n)]
    solid = set(cells) - {HIGHLIGHT}
    polygons: list[Polygon] = []
    for x, y, z in sorted(cells, key=lambda c: (sum(c), c)):
        if (x, y, z) == HIGHLIGHT:
            polygons += _voxel_faces(x, y, z + LIFT, ORANGE, (True, True, True))
        else:
            visible = ((x, y, z + 1) not in solid, (x, y + 1, z) not in solid,
                       (x + 1, y, z) not in solid)
            polygons += _voxel_faces(x, y, z, BLUE, visible)
    return polygons


def icon_svg() -> str:
    """The icon as an SVG document (256 x 256 view box)."""
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{CANVAS:g}" height="{CANVAS:g}" '
        f'viewBox="0 0 {CANVAS:g} {CANVAS:g}">',
        "  <title>CLR3D</title>",
        f'  <rect x="8" y="8" width="240" height="240" rx="44" fill="{BACKGROUND}"/>',
        f'  <g stroke="{EDGE}" stroke-width="{EDGE_WIDTH:g}" stroke-linejoin="round">',
    ]
    for poly in icon_polygons():
        pts = " ".join(f"{x:g},{y:g}" for x, y in poly.points)
        lines.append(f'    <polygon points="{pts}" fill="{poly.fill}"/>')
    lines += ["  </g>", "</svg>", ""]
    return "\n".join(lines)


def icon_png(size: int = 256) -> bytes:
    """The icon as PNG bytes, ``size`` x ``size`` RGBA (drawn 4x larger, then downsampled)."""
    import io

    from PIL import Image, ImageDraw

    if size < 16:
        raise ValueError(f"icon size {size} px is too small (16 px at least)")
    k = 4 * size / CANVAS
    big = Image.new("RGBA", (4 * size, 4 * size), (0, 0, 0, 0))
    draw = ImageDraw.Draw(big)
    draw.rounded_rectangle((8 * k, 8 * k, 248 * k, 248 * k), radius=44 * k, fill=BACKGROUND)
    width = max(1, round(EDGE_WIDTH * k))
    for poly in icon_polygons():
        points = [(x * k, y * k) for x, y in poly.points]
        draw.polygon(points, fill=poly.fill)
        # centred on the outline, like an SVG stroke (Pillow's polygon outline lies inside)
        draw.line(points + points[:1], fill=EDGE, width=width, joint="curve")
    buf = io.BytesIO()
    big.resize((size, size), Image.Resampling.LANCZOS).save(buf, "PNG", optimize=True)
    return buf.getvalue()


def write_icons(out: Path, size: int = 256, force: bool = False) -> list[Path]:
    """Write ``out/clr3d.svg`` and ``out/clr3d.png``; return the files written.

    Raises FileExistsError where a file exists with other contents and ``force`` is False.
    """
    try:
        from clr3d_core import storage
    except ImportError:  # run from a checkout without the package installed
        sys.path.insert(0, str(ROOT))
        from clr3d_core import storage

    files = {out / "clr3d.svg": icon_svg().encode("utf-8"), out / "clr3d.png": icon_png(size)}
    clash = [p for p, data in files.items() if p.exists() and p.read_bytes() != data]
    if clash and not force:
        raise FileExistsError(f"{', '.join(map(str, clash))} already exist with other contents; "
                              "pass --force to replace them")
    written = []
    for path, data in files.items():
        if not path.exists() or path.read_bytes() != data:
            storage.write_bytes(path, data)
            written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Draw the CLR3D icon (SVG and PNG).")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder for clr3d.svg/png")
    parser.add_argument("--size", type=int, default=256, help="PNG width and height in pixels")
    parser.add_argument("--force", action="store_true", help="replace icons that differ")
    args = parser.parse_args(argv)
    try:
        written = write_icons(args.out, args.size, args.force)
    except (FileExistsError, ValueError) as exc:
        print(f"make_icon: error: {exc}", file=sys.stderr)
        return 2
    for path in written:
        print(f"wrote {path}")
    if not written:
        print(f"icons in {args.out} are up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
