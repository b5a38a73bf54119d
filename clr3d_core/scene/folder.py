"""The scene folder: the one module that knows its file names, detects its layout and loads it.

Layouts (checked in this order; see DESIGN.md):

``"transforms"``
    ``transforms.json`` (nerfstudio / instant-ngp), parsed by :mod:`.transforms`.
``"colmap"``
    ``sparse/0/{cameras,images,points3D}.{bin,txt}`` beside ``images/``, parsed by :mod:`.colmap`.
``"vqa"``
    3DMV-VQA per-view files ``N.png`` + ``N.json`` (+ ``N_depth.npy``), parsed by :mod:`.vqa`.
``"images"``
    ``images/`` with photos and nothing else, parsed by :mod:`.images_only`.

Optional beside any layout: ``scene.json`` (settings and ground truth, :mod:`.ground_truth`),
``semantic.json`` (instance id -> label), ``questions.json`` (only its path is recorded).
CLR3D's own outputs live in ``.clr3d/``, which loading never reads or writes.

Folder-wide conversions applied after parsing: when the source world is y-up (the layout's
default, or ``scene.json``'s ``"up_axis": "y"``) every pose is rotated to z-up with
``(x, y, z) -> (x, -z, y)``; when ``scene.json`` gives ``metric_scale`` camera positions are
multiplied by it and the scene is metric.
"""

from __future__ import annotations

import dataclasses
import logging
import re
from pathlib import Path

from ..errors import SceneError
from .colmap import read_colmap
from .ground_truth import (SceneSettings, ground_truth_from_dict, has_ground_truth,
                           read_scene_settings, read_semantic_json)
from .images import check_frame_files
from .images_only import read_images_only
from .jsonfile import expect_dict, read_json
from .parsed import ParsedLayout
from .paths import IMAGE_SUFFIXES
from .poses import scale_translation, y_up_to_z_up
from .structures import Frame, SceneData
from .transforms import read_transforms
from .vqa import ViewFiles, read_vqa

log = logging.getLogger(__name__)

TRANSFORMS_JSON = "transforms.json"
COLMAP_MODEL_DIR = Path("sparse") / "0"
COLMAP_MODEL_FILES = ("cameras", "images", "points3D")
IMAGES_DIR = "images"
DEPTH_DIR = "depth"
"""Depth maps beside ``images/`` (``depth/<image stem>.png`` or ``.npy``), as the generator
writes them; :func:`depth_beside` finds them for folders whose layout does not list depth."""
SCENE_JSON = "scene.json"
SEMANTIC_JSON = "semantic.json"
QUESTIONS_JSON = "questions.json"
OUTPUT_DIR = ".clr3d"
_VQA_IMAGE = re.compile(r"^(\d+)\.png$")

LAYOUTS = ("transforms", "colmap", "vqa", "images")


def depth_beside(image: Path, root: Path) -> Path | None:
    """The depth map kept for ``image`` under ``root/depth/`` (same stem, ``.png`` millimetres
    or ``.npy`` metres), or None when there is none."""
    for suffix in (".png", ".npy"):
        candidate = Path(root) / DEPTH_DIR / f"{Path(image).stem}{suffix}"
        if candidate.is_file():
            return candidate
    return None


def _colmap_model_complete(model_dir: Path) -> bool:
    """Whether ``model_dir`` holds a whole model (all .bin or all .txt); SceneError if partial."""
    if not model_dir.is_dir():
        return False
    for ext in (".bin", ".txt"):
        if all((model_dir / f"{n}{ext}").is_file() for n in COLMAP_MODEL_FILES):
            return True
    present = sorted(p.name for p in model_dir.iterdir())
    raise SceneError(f"incomplete COLMAP model: needs cameras, images and points3D (all .bin or "
                     f"all .txt), found {present or 'nothing'}", model_dir)


def _image_files(folder: Path) -> list[Path]:
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix in IMAGE_SUFFIXES)


def _vqa_views(root: Path) -> list[ViewFiles]:
    views = []
    orphans = []
    for p in root.iterdir():
        m = _VQA_IMAGE.match(p.name)
        if not m or not p.is_file():
            continue
        meta = root / f"{m.group(1)}.json"
        if not meta.is_file():
            orphans.append(p)
            continue
        depth = root / f"{m.group(1)}_depth.npy"
        views.append(ViewFiles(number=int(m.group(1)), image=p, meta=meta,
                               depth=depth if depth.exists() else None))
    if views and orphans:
        raise SceneError(f"3DMV-VQA view {orphans[0].name} has no {orphans[0].stem}.json beside "
                         f"it (every N.png needs its N.json pose)", orphans[0])
    return views


def _check_root(path: str | Path) -> Path:
    root = Path(path).expanduser()
    if not root.exists():
        raise SceneError("scene folder does not exist", root)
    if root.is_file():
        if root.name == TRANSFORMS_JSON:
            return root.parent.resolve()
        raise SceneError("is a file; give the scene folder instead", root)
    return root.resolve()


def detect_layout(path: str | Path) -> str:
    """The layout of the scene folder ``path``: one of :data:`LAYOUTS`.

    Raises SceneError when the folder is missing, empty or holds none of the layouts.
    """
    root = _check_root(path)
    if (root / TRANSFORMS_JSON).is_file():
        return "transforms"
    if _colmap_model_complete(root / COLMAP_MODEL_DIR):
        if not (root / IMAGES_DIR).is_dir():
            raise SceneError(f"COLMAP model found but the {IMAGES_DIR}/ folder beside it is "
                             f"missing", root / COLMAP_MODEL_DIR)
        return "colmap"
    if _vqa_views(root):
        return "vqa"
    if _image_files(root / IMAGES_DIR):
        return "images"
    entries = [p.name for p in root.iterdir() if p.name != OUTPUT_DIR]
    if not entries:
        raise SceneError("scene folder is empty: put transforms.json, a COLMAP model "
                         "(sparse/0 + images/), 3DMV-VQA views (N.png + N.json) or images/ in it",
                         root)
    raise SceneError(f"no scene found: expected {TRANSFORMS_JSON}, a COLMAP model "
                     f"({COLMAP_MODEL_DIR.as_posix()}/ + {IMAGES_DIR}/), 3DMV-VQA views "
                     f"(N.png + N.json) or {IMAGES_DIR}/ with photos", root)


def _parse(layout: str, root: Path, settings: SceneSettings) -> ParsedLayout:
    if layout == "transforms":
        return read_transforms(root / TRANSFORMS_JSON, root)
    if layout == "colmap":
        return read_colmap(root / COLMAP_MODEL_DIR, root / IMAGES_DIR, root)
    if layout == "vqa":
        return read_vqa(_vqa_views(root), root, settings, root / SCENE_JSON)
    return read_images_only(_image_files(root / IMAGES_DIR), root, settings, root / SCENE_JSON)


def _to_world(frames: tuple[Frame, ...], up: str, scale: float | None) -> tuple[Frame, ...]:
    """Frames with poses rotated from a y-up world (when ``up == "y"``) and positions scaled by
    ``scale`` (metres per source unit, when given)."""
    if up != "y" and scale is None:
        return frames
    out = []
    for f in frames:
        c2w = f.c2w
        if c2w is not None and up == "y":
            c2w = y_up_to_z_up(c2w)
        if c2w is not None and scale is not None:
            c2w = scale_translation(c2w, scale)
        out.append(dataclasses.replace(f, c2w=c2w))
    return tuple(out)


def load_scene(path: str | Path, *, check_images: bool = True) -> SceneData:
    """Detect the layout of the scene folder ``path``, validate it and convert it.

    Parameters
    ----------
    path : the scene folder (or its ``transforms.json``).
    check_images : also open every image, depth and semantic file to check that it is intact
        and has the size the intrinsics say (header reads and PNG checksums, no full decode).
        Without it, only their existence is checked.

    Returns
    -------
    SceneData : frames with OpenCV camera-to-world poses in the z-up world.

    Raises
    ------
    SceneError
        Naming the file and the problem (see the parsers for what each layout checks).
    """
    root = _check_root(path)
    layout = detect_layout(root)
    settings, ground_truth = SceneSettings(), None
    scene_json = root / SCENE_JSON
    if scene_json.is_file():
        data = expect_dict(read_json(scene_json), scene_json)
        settings = read_scene_settings(data, scene_json)
        if has_ground_truth(data):
            ground_truth = ground_truth_from_dict(data, scene_json, root)
    parsed = _parse(layout, root, settings)
    up = settings.up_axis or parsed.up_axis
    frames = _to_world(parsed.frames, up, settings.metric_scale)
    seen: dict[Path, int] = {}
    for f in frames:
        for file in (f.image_path, f.depth_path, f.semantic_path):
            if file is not None and not file.resolve().is_relative_to(root):
                raise SceneError(f"frame {f.index}: links to a file outside the scene folder "
                                 f"{root}", file)
        if f.image_path in seen:
            raise SceneError(f"duplicate frames: frames {seen[f.image_path]} and {f.index} use the "
                             f"same image {f.name}", f.image_path)
        seen[f.image_path] = f.index
        check_frame_files(f, contents=check_images)
    labels: dict[int, str] = ground_truth.labels() if ground_truth is not None else {}
    if (root / SEMANTIC_JSON).is_file():
        labels = read_semantic_json(root / SEMANTIC_JSON)
    questions = root / QUESTIONS_JSON
    notes = parsed.notes
    if up == "y" and any(f.c2w is not None for f in frames):
        notes = (*notes, "poses rotated from a y-up world to z-up")
    for note in notes:
        log.info("%s: %s", root, note)
    return SceneData(
        root=root, layout=layout, frames=frames, pose_source=parsed.pose_source,
        metric=settings.metric_scale is not None or parsed.metric,
        ground_truth=ground_truth, labels=labels,
        questions_path=questions if questions.is_file() else None, notes=notes)
