"""The ``transforms.json`` layout (nerfstudio / instant-ngp convention): reading and writing.

Conversion to the CLR3D conventions (see :mod:`clr3d_core.scene.structures`):

* ``transform_matrix`` is an OpenGL camera-to-world (camera looks down -z, +y up):
  ``c2w_cv = c2w_gl @ diag(1, -1, -1, 1)``. A (3, 4) matrix gets the row ``0 0 0 1``.
* The world is taken as z-up unless ``scene.json`` says ``"up_axis": "y"``, in which case
  :func:`clr3d_core.scene.folder.load_scene` rotates ``(x, y, z) -> (x, -z, y)``.
* Intrinsics: ``fl_x, fl_y, cx, cy, w, h`` at the top level are shared; the same keys inside a
  frame override them. ``camera_angle_x`` (horizontal field of view, radians) stands in for
  ``fl_x`` (``fl_x = w / 2 / tan(camera_angle_x / 2)``), ``camera_angle_y`` for ``fl_y``;
  ``fl_y`` defaults to ``fl_x``, ``cx, cy`` to ``w / 2, h / 2``. ``w, h`` are read from the image
  header when absent. Distortion ``k1 k2 p1 p2`` (OpenCV); a nonzero ``k3``/``k4`` or a fisheye or
  equirectangular ``camera_model`` is refused.
* Principal point: these tools put pixel centres at half-integers (``cx = w / 2`` is the image
  centre), CLR3D at integers, so ``cx_clr3d = cx_file - 0.5`` (and ``+ 0.5`` when writing).
* ``file_path`` (and ``depth_file_path``, ``semantic_file_path``) are relative to the folder
  holding ``transforms.json``; a path without extension (nerf-synthetic ``"./train/r_0"``)
  resolves to an existing ``.png``/``.jpg``. ``capture_point`` (a CLR3D extra) is kept.
* Units are unknown (not metric) unless ``scene.json`` gives ``metric_scale``. Keys such as
  ``aabb_scale``, ``scale``, ``offset`` (instant-ngp rendering hints) are ignored.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .. import storage
from ..errors import OutputExistsError, SceneError
from .images import image_size
from .jsonfile import expect_dict, expect_list, get_float, get_int, get_str, read_json
from .parsed import ParsedLayout
from .paths import find_with_suffix, relative_posix, resolve_in_root
from .poses import GL_TO_CV, validate_pose
from .structures import Frame, Intrinsics

log = logging.getLogger(__name__)

SUPPORTED_CAMERA_MODELS = ("OPENCV", "PINHOLE", "SIMPLE_PINHOLE")
_INTRINSIC_KEYS = ("fl_x", "fl_y", "camera_angle_x", "camera_angle_y", "cx", "cy", "w", "h",
                   "k1", "k2", "p1", "p2", "k3", "k4", "camera_model")


def _where(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _focal(own: dict, shared: dict, fl_key: str, angle_key: str, size: int, path: Path,
           where: str) -> float | None:
    for src, label in ((own, where), (shared, "")):
        if src.get(fl_key) is not None:
            value = get_float(src, fl_key, path, label)
        elif src.get(angle_key) is not None:
            angle = get_float(src, angle_key, path, label)
            if not 0 < angle < math.pi:
                raise SceneError(f"{_where(label, angle_key)} must be in (0, pi) radians, "
                                 f"got {angle}", path)
            value = 0.5 * size / math.tan(0.5 * angle)
        else:
            continue
        if value <= 0:
            raise SceneError(f"{where}: focal length must be positive, got {value}", path)
        return value
    return None


def _intrinsics(own: dict, shared: dict, image: Path, path: Path, where: str) -> Intrinsics:
    merged = {k: shared[k] for k in _INTRINSIC_KEYS if shared.get(k) is not None}
    merged.update({k: own[k] for k in _INTRINSIC_KEYS if own.get(k) is not None})
    model = merged.get("camera_model", "OPENCV")
    if model not in SUPPORTED_CAMERA_MODELS:
        raise SceneError(f"{where}: camera_model {model!r} is not supported (use one of "
                         f"{', '.join(SUPPORTED_CAMERA_MODELS)}; undistort fisheye images first)",
                         path)
    if "w" in merged and "h" in merged:
        w, h = get_int(merged, "w", path, where), get_int(merged, "h", path, where)
    else:
        w, h = image_size(image)
    if w <= 0 or h <= 0:
        raise SceneError(f"{where}: image size must be positive, got {w}x{h}", path)
    fx = _focal(own, shared, "fl_x", "camera_angle_x", w, path, where)
    if fx is None:
        raise SceneError(f"{where}: no focal length (give fl_x or camera_angle_x)", path)
    fy = _focal(own, shared, "fl_y", "camera_angle_y", h, path, where) or fx
    for key in ("k3", "k4"):
        if get_float(merged, key, path, where, default=0.0) != 0.0:
            raise SceneError(f"{where}: distortion {key} is not supported (only k1 k2 p1 p2)", path)
    dist = tuple(get_float(merged, k, path, where, default=0.0) for k in ("k1", "k2", "p1", "p2"))
    return Intrinsics(
        fx=fx, fy=fy,
        cx=get_float(merged, "cx", path, where, default=w / 2.0) - 0.5,
        cy=get_float(merged, "cy", path, where, default=h / 2.0) - 0.5,
        width=w, height=h, distortion=dist)


def _optional_path(frame: dict, key: str, root: Path, path: Path, where: str) -> Path | None:
    if frame.get(key) is None:
        return None
    value = get_str(frame, key, path, where)
    return resolve_in_root(value, root, path, f"{where}.{key}", base=path.parent)


def read_transforms(path: Path, root: Path) -> ParsedLayout:
    """Parse ``transforms.json`` at ``path`` (inside the scene ``root``) into frames.

    See the module docstring for the conversions. Raises SceneError naming ``path`` for malformed
    content, bad poses, duplicate frames and paths that leave ``root``.
    """
    path, root = Path(path), Path(root)
    data = expect_dict(read_json(path), path)
    raw_frames = expect_list(data.get("frames"), path, "frames")
    if not raw_frames:
        raise SceneError("frames is empty: no views to load", path)
    frames: list[Frame] = []
    seen: dict[Path, int] = {}
    for i, raw in enumerate(raw_frames):
        where = f"frames[{i}]"
        raw = expect_dict(raw, path, where)
        file_path = get_str(raw, "file_path", path, where)
        image = find_with_suffix(
            resolve_in_root(file_path, root, path, f"{where}.file_path", base=path.parent))
        if image in seen:
            raise SceneError(f"{where}: duplicate frame, file_path {file_path!r} is also used "
                             f"by frames[{seen[image]}]", path)
        seen[image] = i
        if "transform_matrix" not in raw:
            raise SceneError(f"{where}.transform_matrix is missing", path)
        try:
            matrix = np.asarray(raw["transform_matrix"], dtype=np.float64)
        except (TypeError, ValueError):
            raise SceneError(f"{where}.transform_matrix must be a 4x4 array of numbers",
                             path) from None
        c2w = validate_pose(matrix, f"frame {i}", path) @ GL_TO_CV
        frames.append(Frame(
            index=i,
            name=relative_posix(image, root),
            image_path=image,
            intrinsics=_intrinsics(raw, data, image, path, where),
            c2w=c2w,
            depth_path=_optional_path(raw, "depth_file_path", root, path, where),
            semantic_path=_optional_path(raw, "semantic_file_path", root, path, where),
            capture_point=get_int(raw, "capture_point", path, where, default=-1),
        ))
    return ParsedLayout(frames=tuple(frames), pose_source=path.name, up_axis="z", metric=False)


def _intrinsics_dict(k: Intrinsics) -> dict:
    k1, k2, p1, p2 = (float(v) for v in k.distortion)
    return {"camera_model": "OPENCV", "fl_x": float(k.fx), "fl_y": float(k.fy),
            "cx": float(k.cx) + 0.5, "cy": float(k.cy) + 0.5, "w": int(k.width),
            "h": int(k.height), "k1": k1, "k2": k2, "p1": p1, "p2": p2}


def transforms_dict(frames: Sequence[Frame], root: str | Path) -> dict:
    """The ``transforms.json`` object for ``frames`` (paths relative to ``root``)."""
    root = Path(root)
    if not frames:
        raise ValueError("transforms.json needs at least one frame")
    shared = len({f.intrinsics for f in frames}) == 1
    out: dict = _intrinsics_dict(frames[0].intrinsics) if shared else {}
    out_frames = []
    for f in frames:
        if f.c2w is None:
            raise ValueError(f"frame {f.index} ({f.name}) has no pose")
        c2w = np.asarray(f.c2w, dtype=np.float64)
        if c2w.shape != (4, 4):
            raise ValueError(f"frame {f.index}: c2w must be (4, 4), got {c2w.shape}")
        entry: dict = {"file_path": relative_posix(f.image_path, root),
                       "transform_matrix": (c2w @ GL_TO_CV).tolist()}
        if f.depth_path is not None:
            entry["depth_file_path"] = relative_posix(f.depth_path, root)
        if f.semantic_path is not None:
            entry["semantic_file_path"] = relative_posix(f.semantic_path, root)
        entry["capture_point"] = int(f.capture_point)
        if not shared:
            entry.update(_intrinsics_dict(f.intrinsics))
        out_frames.append(entry)
    out["frames"] = out_frames
    return out


def write_transforms_json(path: str | Path, frames: Sequence[Frame], root: str | Path, *,
                          overwrite: bool = False) -> None:
    """Write ``frames`` as ``transforms.json`` (nerfstudio convention) atomically.

    Parameters
    ----------
    path : the file to write (normally ``root / "transforms.json"``).
    frames : posed frames in the CLR3D world (OpenCV c2w, z up); written as OpenGL
        camera-to-world. Intrinsics are written once at the top level when all frames share them,
        else per frame; image, depth and semantic paths relative to ``root``; plus
        ``capture_point``.
    root : the scene folder; every path must lie inside it.
    overwrite : replace an existing file (else :class:`OutputExistsError`).
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise OutputExistsError("already exists (pass overwrite=True to replace it)", path)
    storage.write_json(path, transforms_dict(frames, root))
    log.debug("wrote %s with %d frames", path, len(frames))
