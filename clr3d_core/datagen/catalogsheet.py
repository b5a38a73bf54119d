"""A contact sheet of every object category, to look at what the generator makes.

:func:`render_object` renders one :class:`~clr3d_core.datagen.structures.ObjectModel` with the
project's ray caster (:class:`~clr3d_core.datagen.raycast.RaycastRenderer`: Open3D
``RaycastingScene``, per-vertex colours interpolated at the hit, Lambert shading), the way the
generated scenes are rendered, from a three-quarter view (front-right and above; the local front
is -y). :func:`catalog_sheet` tiles one render per category and placement variant, labelled, into
a PNG.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..errors import InputError, OutputExistsError
from ..scene.structures import Intrinsics
from ..storage import write_png
from .structures import ObjectModel

log = logging.getLogger(__name__)

BACKGROUND = (237, 237, 242)
LIGHT = (-0.4, -0.7, 0.9)       # towards the light: from the front-left, above
AMBIENT, DIFFUSE = 0.35, 0.65


def view_direction(model: ObjectModel) -> np.ndarray:
    """(3,) unit vector from the object towards the camera: three-quarter front-right and above;
    nearly frontal for flat wall objects (depth < 8 cm) and from high above for flat rugs."""
    _, sy, sz = model.size
    if sz < 0.03:
        d = np.array([0.3, -0.6, 1.0])
    elif sy < 0.08:
        d = np.array([0.35, -1.0, 0.25])
    else:
        d = np.array([0.7, -1.0, 0.65])
    return d / np.linalg.norm(d)


def render_object(model: ObjectModel, width: int = 160, height: int = 160, fov_deg: float = 35.0
                  ) -> np.ndarray:
    """Render ``model`` alone on a plain background.

    Returns (height, width, 3) uint8 RGB. The camera looks at the centre of the model's bounds
    from :func:`view_direction` (``fov_deg`` horizontal), far enough for the bounding sphere to
    fit the view.
    """
    from .agent import camera_pose
    from .raycast import RaycastRenderer, ShadingConfig

    lo, hi = model.mesh.bounds()
    centre = (lo + hi) / 2
    radius = max(np.linalg.norm(hi - lo) / 2, 1e-3)
    f = (width / 2) / np.tan(np.deg2rad(fov_deg) / 2)
    half_fov = np.arctan(min(width, height) / 2 / f)
    direction = view_direction(model)
    eye = centre + direction * radius / np.sin(half_fov) * 1.02
    forward = -direction
    c2w = camera_pose(eye, float(np.arctan2(forward[1], forward[0])), float(np.arcsin(forward[2])))
    intrinsics = Intrinsics(f, f, (width - 1) / 2, (height - 1) / 2, width, height)
    shading = ShadingConfig(light_direction=LIGHT, ambient=AMBIENT, diffuse=DIFFUSE,
                            falloff_m=1e6, background=BACKGROUND)
    renderer = RaycastRenderer(model.mesh, np.ones(len(model.mesh.faces), np.int32), shading)
    return renderer.render(c2w, intrinsics).color


def catalog_sheet(path: str | Path, seed: int = 0, tile: int = 160, columns: int = 7,
                  overwrite: bool = False) -> list[str]:
    """Render every category (each placement variant too) into one labelled PNG contact sheet.

    path : PNG to write (atomically); an existing file is kept unless ``overwrite``.
    seed : seeds the generator of every object (``default_rng([seed, index])``), so one seed
        gives one sheet and other seeds show other instances.
    Returns the tile captions ("label" or "label (placement)") in sheet order.
    """
    from PIL import Image, ImageDraw

    from .catalog import CATEGORIES

    if tile < 16 or columns < 1:
        raise ValueError(f"tile must be >= 16 px and columns >= 1 (got {tile}, {columns})")
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InputError("the contact sheet is written as PNG: use a .png file name", path)
    if path.exists() and not overwrite:
        raise OutputExistsError("already exists (pass overwrite=True to replace it)", path)
    captions, tiles = [], []
    for spec in CATEGORIES.values():
        for placement in spec.placements:
            rng = np.random.default_rng([seed, len(captions)])
            model = spec.builder(placement)(rng)
            primary = placement == spec.placement
            captions.append(spec.label if primary else f"{spec.label} ({placement})")
            tiles.append(render_object(model, tile, tile))
    label_h = 14
    rows = -(-len(tiles) // columns)
    sheet = Image.new("RGB", (columns * tile, rows * (tile + label_h)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for i, (img, caption) in enumerate(zip(tiles, captions)):
        x, y = (i % columns) * tile, (i // columns) * (tile + label_h)
        sheet.paste(Image.fromarray(img), (x, y))
        draw.text((x + 4, y + tile + 1), caption, fill=(0, 0, 0))
    write_png(path, np.asarray(sheet))
    log.info("wrote a contact sheet of %d objects to %s", len(tiles), path)
    return captions
