"""The poses job: recover camera poses of a scene folder from its images and write them.

``estimate_poses(scene_root, cfg)`` runs structure from motion (:mod:`.sfm`), turns the
largest model to the z-up world (:mod:`.align`), gives it metric scale (:mod:`.scale`) and
writes, without touching the images:

* ``sparse/0/`` — the aligned COLMAP model (binary), image names relative to ``images/``;
* ``transforms.json`` — the registered frames (nerfstudio convention, with depth and semantic
  paths when the folder has them), which ``load_scene`` then reads;
* ``scene.json`` — only when the folder has none and the scale is metric: the settings
  ``{"up_axis": "z", "metric_scale": 1.0}`` so that the folder loads as metric;
* ``.clr3d/poses/`` — COLMAP's database and raw models and ``report.json`` (the result).

The world of the written poses: z up, the walls along x and y (``align_walls``), the floor
(when found) at z = 0, the cameras' mean position at x = y = 0, metres when the scale is
metric. When the folder's ``scene.json`` states
``up_axis``/``metric_scale``, the written poses are expressed so that the loader's conversion
gives that world back. Existing poses are only replaced with ``force``.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Callable
from typing import Any

import numpy as np

from .. import storage
from ..errors import InputError, OutputExistsError, SceneError
from ..jobs import CancelToken, Progress, check
from ..scene.folder import (COLMAP_MODEL_DIR, IMAGES_DIR, OUTPUT_DIR, SCENE_JSON, TRANSFORMS_JSON,
                            depth_beside, detect_layout, load_scene)
from ..scene.structures import Frame, SceneData
from .align import Gravity, Sim3, estimate_gravity, wall_yaw, yaw_rotation
from .config import PosesConfig
from .scale import MetricScale, choose_scale, scale_from_camera_height, scale_from_depth
from .sfm import SfmModel, matcher_for, run_sfm

log = logging.getLogger(__name__)

WORK_DIR = "poses"
"""COLMAP's working files go to ``SCENE/.clr3d/poses``."""
REPORT_JSON = "report.json"
MAX_DEPTH_SPREAD = 0.1
"""Relative median deviation of the depth ratios above which a model is reported as
inconsistent with the depth maps (correct models of the generated rooms stay below 0.01; wrong
ones measured 0.5)."""


@dataclass(frozen=True)
class PosesResult:
    """What :func:`estimate_poses` did.

    frames : the registered frames with their new poses (CLR3D world, as ``load_scene`` will
        read them back), in image-name order.
    unregistered : image names (relative to the scene folder) that got no pose.
    model_sizes : registered images of every model mapping produced, largest first (the
        largest is used).
    up_source : how gravity was found ("floor plane", "camera plane", "camera up vectors").
    scale : the metric scale and where it came from.
    sim3 : reconstruction frame -> CLR3D world.
    """

    root: Path
    frames: tuple[Frame, ...]
    total: int
    unregistered: tuple[str, ...]
    model_sizes: tuple[int, ...]
    reprojection_error_px: float
    points: int
    up_source: str
    floor_found: bool
    wall_yaw_deg: float
    scale: MetricScale
    sim3: Sim3
    matcher: str
    intrinsics_refined: bool
    seconds: float
    stage_seconds: dict[str, float] = field(default_factory=dict)
    written: tuple[Path, ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def registered(self) -> int:
        return len(self.frames)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready figures (the ``--json`` keys of ``clr3d poses``)."""
        k = self.frames[0].intrinsics if self.frames else None
        return {
            "scene": str(self.root), "registered": self.registered, "total": self.total,
            "seconds": round(self.seconds, 2),
            "reprojection_error_px": round(self.reprojection_error_px, 4),
            "scale_source": self.scale.source, "metres_per_unit": self.scale.metres_per_unit,
            "scale_samples": self.scale.samples, "scale_spread": round(self.scale.spread, 4),
            "metric": self.scale.metric, "up_source": self.up_source,
            "floor_found": self.floor_found, "wall_yaw_deg": round(self.wall_yaw_deg, 2),
            "unregistered": list(self.unregistered),
            "model_sizes": list(self.model_sizes), "points": self.points,
            "matcher": self.matcher, "intrinsics_refined": self.intrinsics_refined,
            "focal_px": None if k is None else round(0.5 * (k.fx + k.fy), 3),
            "stage_seconds": {n: round(s, 2) for n, s in self.stage_seconds.items()},
            "written": [str(p) for p in self.written], "notes": list(self.notes),
        }


def _existing_poses(root: Path, scene: SceneData) -> Path | None:
    for path in (root / TRANSFORMS_JSON, root / COLMAP_MODEL_DIR):
        if path.exists():
            return path
    return root if scene.layout != "images" else None


def _image_names(scene: SceneData) -> list[str]:
    image_dir = scene.root / IMAGES_DIR
    names = []
    for f in scene.frames:
        p = f.image_path.resolve()
        if not p.is_relative_to(image_dir.resolve()):
            raise InputError(f"frame {f.index}: structure from motion needs every image inside "
                             f"{IMAGES_DIR}/, but {f.name} is not", f.image_path)
        names.append(p.relative_to(image_dir.resolve()).as_posix())
    return names


def _shared_camera(scene: SceneData, cfg: PosesConfig) -> tuple[Any, bool]:
    """(initial shared intrinsics, whether to refine them)."""
    from ..scene.images_only import guessed_intrinsics

    cams = {f.intrinsics for f in scene.frames}
    if len(cams) != 1:
        sizes = sorted({(k.width, k.height) for k in cams})
        raise InputError(f"pose estimation uses one shared camera, but the frames have "
                         f"{len(cams)} different intrinsics (sizes {sizes}); resize the images "
                         f"to one size", scene.root)
    k = cams.pop()
    guessed = scene.layout == "images" and k == guessed_intrinsics(k.width, k.height)
    refine = cfg.refine_intrinsics == "yes" or (cfg.refine_intrinsics == "auto" and guessed)
    return k, refine


def _depth_paths(scene: SceneData) -> list[Path | None]:
    """Each frame's depth map: the layout's, else ``depth/<stem>`` beside ``images/``."""
    out = []
    for f in scene.frames:
        path = f.depth_path if f.depth_path is not None else depth_beside(f.image_path,
                                                                          scene.root)
        if path is not None and not path.resolve().is_relative_to(scene.root):
            raise SceneError(f"frame {f.index}: depth map links to a file outside the scene "
                             f"folder {scene.root}", path)
        out.append(path)
    return out


SEMANTIC_DIR = "semantic"
"""Instance-id maps beside ``images/`` (``semantic/<image stem>.png``), as the generator writes
them; found for frames whose layout lists none, and written into ``transforms.json``."""


def _semantic_paths(scene: SceneData) -> list[Path | None]:
    """Each frame's semantic map: the layout's, else ``semantic/<stem>.png`` beside ``images/``."""
    out = []
    for f in scene.frames:
        path = f.semantic_path
        if path is None:
            candidate = scene.root / SEMANTIC_DIR / f"{Path(f.image_path).stem}.png"
            path = candidate if candidate.is_file() else None
        if path is not None and not path.resolve().is_relative_to(scene.root):
            raise SceneError(f"frame {f.index}: semantic map links to a file outside the scene "
                             f"folder {scene.root}", path)
        out.append(path)
    return out


def _world_transform(gravity: Gravity, scale: MetricScale, c2w: np.ndarray, points: np.ndarray,
                     camera_height: float | None, yaw: float = 0.0) -> Sim3:
    """Reconstruction -> CLR3D world: rotate up onto +z, turn by ``-yaw`` about z (walls along
    x and y, see :func:`~.align.wall_yaw`), scale, then put the floor at z = 0 (else the
    cameras at ``camera_height``, else the 2nd percentile of the points at z = 0) and the
    cameras' mean at x = y = 0."""
    s = scale.metres_per_unit
    rotation = yaw_rotation(-yaw) @ gravity.rotation
    rotated = Sim3(s, rotation, np.zeros(3))
    centres = rotated.apply(c2w[:, :3, 3])
    if gravity.floor is not None:
        z0 = s * float(gravity.floor.offset * (gravity.rotation @ gravity.floor.normal)[2])
    elif camera_height is not None and scale.metric:
        z0 = float(np.median(centres[:, 2])) - camera_height
    elif len(points):
        z0 = float(np.percentile(rotated.apply(points)[:, 2], 2))
    else:
        z0 = float(np.min(centres[:, 2]))
    mean = centres.mean(axis=0)
    return Sim3(s, rotation, -np.array([mean[0], mean[1], z0]))


def _file_transform(root: Path) -> tuple[Sim3, tuple[str, ...]]:
    """World -> the frame the files must be written in so that ``load_scene`` (which applies
    ``scene.json``'s ``up_axis`` and ``metric_scale``) returns the world again."""
    from ..scene.ground_truth import read_scene_settings
    from ..scene.jsonfile import expect_dict, read_json
    from ..scene.poses import Y_UP_TO_Z_UP

    path = root / SCENE_JSON
    if not path.is_file():
        return Sim3.identity(), ()
    settings = read_scene_settings(expect_dict(read_json(path), path), path)
    notes = []
    rotation = np.eye(3)
    if settings.up_axis == "y":
        rotation = Y_UP_TO_Z_UP[:3, :3].T
        notes.append(f"{SCENE_JSON} says up_axis y: poses are written y-up")
    scale = 1.0
    if settings.metric_scale is None:
        notes.append(f"{SCENE_JSON} exists without metric_scale: the folder loads as not metric "
                     f"(add \"metric_scale\": 1.0 to it when the scale source is metric)")
    elif settings.metric_scale != 1.0:
        scale = 1.0 / settings.metric_scale
        notes.append(f"{SCENE_JSON} says metric_scale {settings.metric_scale}: positions are "
                     f"written in its units")
    return Sim3(scale, rotation, np.zeros(3)), tuple(notes)


def estimate_poses(scene_root: str | Path, cfg: PosesConfig | None = None,
                   progress: Progress | None = None, cancel: CancelToken | None = None, *,
                   force: bool = False) -> PosesResult:
    """Recover the poses of the scene folder ``scene_root`` from its images and write them.

    Parameters
    ----------
    scene_root : a scene folder whose images lie in ``images/`` (normally the images-only
        layout; a folder that already has poses needs ``force``).
    cfg : :class:`PosesConfig` (default: the ``synthetic`` preset).
    force : replace existing ``transforms.json`` / ``sparse/0``.

    Returns
    -------
    PosesResult : registered frames (z-up world), unregistered images, figures.

    Raises
    ------
    OutputExistsError
        The folder already has poses and ``force`` is false.
    SceneError, InputError
        The folder is not a scene, images lie outside ``images/``, the frames do not share one
        camera, no model could be built, or an explicitly requested scale source is missing.
    Cancelled
        ``cancel`` was set; no poses have been written then (COLMAP's work files may remain
        under ``.clr3d/poses``).
    """
    cfg = cfg or PosesConfig()
    t_start = time.perf_counter()
    scene = load_scene(scene_root)
    root = scene.root
    existing = _existing_poses(root, scene)
    if existing is not None and not force:
        raise OutputExistsError("the scene already has poses (pass --force to estimate new ones "
                                "and replace them)", existing)
    names = _image_names(scene)
    camera, refine = _shared_camera(scene, cfg)
    depth_paths = _depth_paths(scene)
    semantic_paths = _semantic_paths(scene)
    work = root / OUTPUT_DIR / WORK_DIR
    by_name = {n: i for i, n in enumerate(names)}

    def depth_for(model: SfmModel) -> Callable[[int], np.ndarray | None]:
        """Depth map (metres) of the model's j-th image, or None."""
        from ..scene.images import read_depth

        def depth_of(j: int) -> np.ndarray | None:
            path = depth_paths[by_name[model.names[j]]]
            if path is None:
                return None
            d = read_depth(path)
            k = model.intrinsics
            return d if d.shape == (k.height, k.width) else None

        return depth_of

    def agrees_with_depth(model: SfmModel) -> bool:
        got = scale_from_depth(model.c2w, model.points, model.observations, depth_for(model))
        return got is None or got.spread <= MAX_DEPTH_SPREAD

    validate = agrees_with_depth if any(p is not None for p in depth_paths) else None
    model = run_sfm(work, root / IMAGES_DIR, names, camera, refine, cfg, progress, cancel,
                    validate=validate)
    check(cancel)
    rows = [by_name[n] for n in model.names]
    registered = set(rows)
    unregistered = tuple(scene.frames[i].name for i in range(len(names)) if i not in registered)
    notes: list[str] = []
    if unregistered:
        log.warning("%d of %d images did not register: %s", len(unregistered), len(names),
                    ", ".join(unregistered[:10]) + (" ..." if len(unregistered) > 10 else ""))
    if len(model.model_sizes) > 1:
        notes.append(f"the capture split into {len(model.model_sizes)} models of "
                     f"{list(model.model_sizes)} images; the largest is used")

    gravity = estimate_gravity(model.c2w, model.points, seed=cfg.seed)
    scale = choose_scale(
        cfg,
        lambda: scale_from_depth(model.c2w, model.points, model.observations, depth_for(model)),
        lambda: scale_from_camera_height(model.c2w[:, :3, 3], gravity.floor, cfg.camera_height))
    if not scale.metric:
        notes.append("no metric scale (no depth, camera height or --scale): units are arbitrary")
    if scale.source == "depth" and scale.spread > MAX_DEPTH_SPREAD:
        notes.append(f"the reconstruction disagrees with the depth maps (depth ratios deviate by "
                     f"{scale.spread:.0%} from their median): these poses are probably wrong")
        log.warning("%s: %s", root, notes[-1])
    yaw = 0.0
    if cfg.align_walls and len(model.points):
        yaw = wall_yaw((model.points @ gravity.rotation.T)[:, :2])
    world = _world_transform(gravity, scale, model.c2w, model.points, cfg.camera_height, yaw)
    to_file, file_notes = _file_transform(root)
    notes.extend(file_notes)
    to_file = to_file.compose(world)
    check(cancel)

    frames = []
    for j, row in enumerate(rows):
        f = scene.frames[row]
        frames.append(Frame(index=j, name=f.name, image_path=f.image_path,
                            intrinsics=model.intrinsics, c2w=to_file.apply_pose(model.c2w[j]),
                            depth_path=depth_paths[row], semantic_path=semantic_paths[row],
                            capture_point=f.capture_point))
    written = _write_outputs(root, model, to_file, frames, scale, force)
    if scale.metric and root / SCENE_JSON in written:
        notes.append(f"wrote {SCENE_JSON} with metric_scale 1.0 so the folder loads as metric")
    world_frames = tuple(dataclasses.replace(f, c2w=world.apply_pose(model.c2w[j]))
                         for j, f in enumerate(frames))
    result = PosesResult(
        root=root, frames=world_frames, total=len(names), unregistered=unregistered,
        model_sizes=model.model_sizes, reprojection_error_px=model.reprojection_error_px,
        points=int(len(model.points)), up_source=gravity.source,
        floor_found=gravity.floor is not None, wall_yaw_deg=float(np.degrees(yaw)), scale=scale, sim3=world,
        matcher=matcher_for(cfg, len(names)), intrinsics_refined=refine,
        seconds=time.perf_counter() - t_start, stage_seconds=model.seconds,
        written=written, notes=tuple(notes))
    storage.write_json(work / REPORT_JSON, result.to_dict())
    log.info("%s: %d of %d images registered (%s scale, up from %s) in %.1f s", root,
             result.registered, result.total, scale.source, gravity.source, result.seconds)
    return result


def _write_outputs(root: Path, model: SfmModel, to_file: Sim3, frames: list[Frame],
                   scale: MetricScale, force: bool) -> tuple[Path, ...]:
    """Write ``sparse/0`` (the model moved by ``to_file``), ``transforms.json`` and, when the
    folder has none and the scale is metric, a settings-only ``scene.json``."""
    import pycolmap

    from ..scene.transforms import write_transforms_json

    transforms = root / TRANSFORMS_JSON
    if transforms.exists() and not force:
        raise OutputExistsError("already exists (pass --force to replace it)", transforms)
    rec = model.reconstruction
    rec.transform(pycolmap.Sim3d(to_file.matrix()))
    sparse = root / COLMAP_MODEL_DIR
    with storage.atomic_folder(sparse, overwrite=force) as tmp:
        rec.write(str(tmp))
    write_transforms_json(transforms, frames, root, overwrite=True)
    written = [sparse, transforms]
    scene_json = root / SCENE_JSON
    if scale.metric and not scene_json.exists():
        storage.write_json(scene_json, {"up_axis": "z", "metric_scale": 1.0})
        written.append(scene_json)
    return tuple(written)


def ensure_poses(scene_root: str | Path, cfg: PosesConfig | None = None,
                 progress: Progress | None = None,
                 cancel: CancelToken | None = None) -> PosesResult | None:
    """Estimate poses first when ``scene_root`` holds images only; otherwise do nothing.

    For commands such as ``clr3d fit`` that need posed frames: returns the
    :class:`PosesResult` when poses were estimated (and logs a message saying so), None when
    the folder already had poses.
    """
    if detect_layout(scene_root) != "images":
        return None
    log.info("%s has images but no poses: estimating them with pycolmap first (clr3d poses)",
             scene_root)
    return estimate_poses(scene_root, cfg, progress, cancel)
