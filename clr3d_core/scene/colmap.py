"""The COLMAP layout: a sparse model (``cameras``, ``images``, ``points3D`` as .bin or .txt)
beside a folder of images, read with pycolmap (imported lazily, and only in this module).

Conversion to the CLR3D conventions (see :mod:`clr3d_core.scene.structures`):

* COLMAP stores ``cam_from_world`` with OpenCV camera axes: ``c2w = inv(cam_from_world)``.
* Camera models map to ``fx fy cx cy (k1 k2 p1 p2)``: SIMPLE_PINHOLE ``f cx cy``, PINHOLE
  ``fx fy cx cy``, SIMPLE_RADIAL ``f cx cy k``, RADIAL ``f cx cy k1 k2``, OPENCV
  ``fx fy cx cy k1 k2 p1 p2``. Other models (fisheye, FULL_OPENCV, ...) are refused: undistort
  the images first (``colmap image_undistorter``).
* COLMAP puts the centre of the top-left pixel at (0.5, 0.5), CLR3D at (0, 0):
  ``cx_clr3d = cx_colmap - 0.5`` (same for cy).
* The world is assumed z-up unless ``scene.json`` says ``"up_axis": "y"``; units are unknown
  (not metric) unless ``scene.json`` gives ``metric_scale``.
* Frames are the registered images sorted by name; unregistered images are skipped (noted).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..errors import SceneError
from .parsed import ParsedLayout
from .paths import relative_posix, resolve_in_root
from .poses import validate_pose
from .structures import Frame, Intrinsics

log = logging.getLogger(__name__)


def _from_params(model: str, p: list[float]) -> tuple[float, float, float, float, tuple]:
    """(fx, fy, cx, cy, (k1, k2, p1, p2)) in COLMAP's pixel convention, or None if unsupported."""
    if model == "SIMPLE_PINHOLE":
        f, cx, cy = p
        return f, f, cx, cy, (0.0, 0.0, 0.0, 0.0)
    if model == "PINHOLE":
        fx, fy, cx, cy = p
        return fx, fy, cx, cy, (0.0, 0.0, 0.0, 0.0)
    if model == "SIMPLE_RADIAL":
        f, cx, cy, k = p
        return f, f, cx, cy, (k, 0.0, 0.0, 0.0)
    if model == "RADIAL":
        f, cx, cy, k1, k2 = p
        return f, f, cx, cy, (k1, k2, 0.0, 0.0)
    if model == "OPENCV":
        fx, fy, cx, cy, k1, k2, p1, p2 = p
        return fx, fy, cx, cy, (k1, k2, p1, p2)
    return None


SUPPORTED_MODELS = ("SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV")


def camera_intrinsics(model: str, params, width: int, height: int, source: Path) -> Intrinsics:
    """CLR3D :class:`Intrinsics` of a COLMAP camera (``params`` in COLMAP's order)."""
    params = [float(v) for v in params]
    try:
        got = _from_params(model, params)
    except ValueError:
        raise SceneError(f"camera model {model} has {len(params)} parameters, which is wrong",
                         source) from None
    if got is None:
        raise SceneError(f"camera model {model} is not supported (supported: "
                         f"{', '.join(SUPPORTED_MODELS)}); undistort the images first", source)
    fx, fy, cx, cy, dist = got
    if not all(np.isfinite([fx, fy, cx, cy, *dist])) or fx <= 0 or fy <= 0:
        raise SceneError(f"camera model {model} has invalid parameters {params}", source)
    return Intrinsics(fx=fx, fy=fy, cx=cx - 0.5, cy=cy - 0.5, width=int(width),
                      height=int(height), distortion=tuple(float(d) for d in dist))


def _model_file(model_dir: Path) -> Path:
    """The images file of the model (named in errors about images)."""
    for name in ("images.bin", "images.txt"):
        if (model_dir / name).exists():
            return model_dir / name
    return model_dir


def read_colmap(model_dir: Path, images_dir: Path, root: Path) -> ParsedLayout:
    """Read the COLMAP model in ``model_dir`` whose image names are relative to ``images_dir``.

    See the module docstring for the conversions. Raises SceneError naming the model folder or
    file when pycolmap cannot read it, a camera model is unsupported, a pose is not rigid, or an
    image name leaves the scene folder.
    """
    import pycolmap

    model_dir, images_dir, root = Path(model_dir), Path(images_dir), Path(root)
    try:
        rec = pycolmap.Reconstruction(str(model_dir))
    except Exception as exc:  # noqa: BLE001 - pycolmap raises plain RuntimeError/ValueError
        raise SceneError(f"cannot read the COLMAP model: {exc}", model_dir) from None
    images_file = _model_file(model_dir)
    cameras_file = next((model_dir / n for n in ("cameras.bin", "cameras.txt")
                         if (model_dir / n).exists()), model_dir)
    intrinsics: dict[int, Intrinsics] = {}
    for cam_id, cam in rec.cameras.items():
        intrinsics[cam_id] = camera_intrinsics(cam.model.name, cam.params, cam.width, cam.height,
                                               cameras_file)
    entries = sorted(rec.images.values(), key=lambda im: im.name)
    frames: list[Frame] = []
    skipped = 0
    for im in entries:
        if not im.has_pose:
            skipped += 1
            continue
        if im.camera_id not in intrinsics:
            raise SceneError(f"image {im.name} uses camera {im.camera_id}, which is not in the "
                             f"model", images_file)
        cfw = im.cam_from_world
        cfw = cfw() if callable(cfw) else cfw  # a method in pycolmap 4.x, a property in 3.x
        w2c = np.vstack([np.asarray(cfw.matrix(), dtype=np.float64), [0.0, 0.0, 0.0, 1.0]])
        index = len(frames)
        w2c = validate_pose(w2c, f"frame {index} ({im.name})", images_file)
        image = resolve_in_root(im.name, root, images_file, f"image name {im.name!r}",
                                base=images_dir)
        frames.append(Frame(index=index, name=relative_posix(image, root), image_path=image,
                            intrinsics=intrinsics[im.camera_id], c2w=np.linalg.inv(w2c)))
    if not frames:
        raise SceneError("the COLMAP model has no registered images", images_file)
    notes = (f"{skipped} unregistered image(s) in the model were skipped",) if skipped else ()
    rel = relative_posix(model_dir, root)
    return ParsedLayout(frames=tuple(frames), pose_source=f"COLMAP {rel}", up_axis="z",
                        metric=False, notes=notes)
