"""Golden pictures of every render mode, compared with a tolerance.

``tests/data/render_modes.png`` holds the seven modes side by side (48x36 each, left to right in
the order of ``clr3d_core.render.MODES``) of the two-room box scene of ``render_meshes``. After an
intended change of the renderer's look, regenerate it with::

    CLR3D_UPDATE_GOLDEN=1 .venv/bin/python -m pytest -q tests/test_render_golden.py

and look at the new picture before committing it.
"""

from pathlib import Path

import numpy as np

from clr3d_core.render import MODES, Camera, MeshRenderer
from golden import assert_matches_golden

from render_meshes import room_mesh

GOLDEN = Path(__file__).parent / "data" / "render_modes.png"


def _strip() -> np.ndarray:
    mesh = room_mesh()
    r = MeshRenderer(mesh)
    cam = Camera.orbit((3.0, 1.5, 0.5), 5.0, -100.0, 35.0, 48, 36)
    heat = np.clip(mesh.vertices[:, 0] / 6.0, 0.0, 1.0)
    return np.concatenate([r.render(cam, m, highlight=(1, 3), heat=heat).image for m in MODES],
                          axis=1)


def test_every_mode_matches_its_golden_picture():
    image = _strip()
    assert_matches_golden(image, GOLDEN)
