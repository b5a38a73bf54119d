"""``clr3d bench poses SCENE``: recover the poses of a posed scene from its images alone and
compare them with the scene's own (ground-truth) poses.

The scene's images (and depth maps, which give the metric scale) are copied into a folder
without poses (a temporary one, or ``--keep DIR``), with a ``scene.json`` that states the known
intrinsics unless ``--unknown-intrinsics``; :func:`clr3d_core.poses.estimate_poses` recovers
them; the registered camera centres are aligned to the ground truth with a Sim(3) (Umeyama) and
the figures printed: registered fraction, median camera position error (metres) and rotation
error (degrees) after alignment, seconds; and, as checks of the gravity alignment and metric
scale on their own, the tilt between the recovered and true z axes and the Sim(3) scale (1.0
when the recovered scale is metric and exact). The original scene is only read.

(The issue also asks to run ``clr3d eval`` on the recovered-pose scene beside the original; that
command does not exist yet.)
"""

from __future__ import annotations

import argparse
import logging
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .registry import Benchmark, register

log = logging.getLogger(__name__)


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..cli.cmd_poses import add_poses_options

    parser.add_argument("scene", help="a posed scene folder (e.g. from clr3d generate)")
    add_poses_options(parser)
    parser.add_argument("--unknown-intrinsics", action="store_true",
                        help="do not state the scene's intrinsics: start from COLMAP's guess and "
                             "refine them")
    parser.add_argument("--no-depth", action="store_true",
                        help="do not copy depth maps (no metric scale unless --camera-height or "
                             "--scale)")
    parser.add_argument("--keep", default=None, metavar="DIR",
                        help="build the pose-less copy here and keep it (refused if it exists)")


def strip_poses(scene, out: Path, *, depth: bool, intrinsics: bool) -> None:
    """Copy ``scene``'s images (and depth maps) into ``out`` as an images-only folder.

    Depth maps go to ``depth/<image stem><suffix>`` where :func:`~clr3d_core.scene.folder.
    depth_beside` finds them; with ``intrinsics`` a settings-only ``scene.json`` states the
    shared camera.
    """
    from ..scene.folder import DEPTH_DIR, IMAGES_DIR, SCENE_JSON
    from ..storage import write_json

    image_dir = scene.root / IMAGES_DIR
    (out / IMAGES_DIR).mkdir(parents=True)
    for f in scene.frames:
        rel = f.image_path.resolve().relative_to(image_dir.resolve())
        target = out / IMAGES_DIR / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(f.image_path, target)
        if depth and f.depth_path is not None:
            d = out / DEPTH_DIR / f"{Path(rel).stem}{f.depth_path.suffix}"
            d.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(f.depth_path, d)
    if intrinsics:
        k = scene.frames[0].intrinsics
        write_json(out / SCENE_JSON, {"intrinsics": {
            "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": k.width,
            "height": k.height}})


MIN_CAMERA_SPREAD_M = 0.05
"""Cameras whose centres spread less than this (second singular value, RMS metres) cannot be
Sim(3)-aligned by their positions: the rotation about their line is undetermined."""


def pose_errors(estimated: dict[str, np.ndarray], truth: dict[str, np.ndarray]) -> dict[str, Any]:
    """Sim(3)-align estimated camera centres to the truth and measure the remaining errors.

    estimated, truth : image name -> (4, 4) OpenCV camera-to-world (estimated: CLR3D world of
    the recovery; truth: the scene's world). Only names in both are compared (>= 3 needed).
    """
    from ..poses.align import rotation_angle_deg, umeyama

    names = sorted(set(estimated) & set(truth))
    est = np.array([estimated[n] for n in names]).reshape(-1, 4, 4)
    gt = np.array([truth[n] for n in names]).reshape(-1, 4, 4)
    centred = gt[:, :3, 3] - gt[:, :3, 3].mean(axis=0) if len(names) else np.zeros((0, 3))
    spread = np.linalg.svd(centred, compute_uv=False) / np.sqrt(max(len(names), 1))
    if len(names) < 3 or len(spread) < 2 or spread[1] < MIN_CAMERA_SPREAD_M:
        # a Sim(3) from camera centres needs them spread over a plane at least
        return {"compared": len(names), "position_err_median_m": None,
                "rotation_err_median_deg": None,
                "alignment": "not possible: fewer than 3 cameras, or all on a line or at one "
                             "point"}
    sim = umeyama(est[:, :3, 3], gt[:, :3, 3], with_scale=True)
    aligned = np.array([sim.apply_pose(c) for c in est])
    pos = np.linalg.norm(aligned[:, :3, 3] - gt[:, :3, 3], axis=1)
    rot = np.array([rotation_angle_deg(a[:3, :3].T @ g[:3, :3]) for a, g in zip(aligned, gt)])
    tilt = float(np.degrees(np.arccos(np.clip(sim.rotation[2, 2], -1.0, 1.0))))
    return {"compared": len(names), "alignment": "Sim(3) Umeyama on camera centres",
            "position_err_median_m": round(float(np.median(pos)), 4),
            "position_err_max_m": round(float(pos.max()), 4),
            "rotation_err_median_deg": round(float(np.median(rot)), 3),
            "rotation_err_max_deg": round(float(rot.max()), 3),
            "sim3_scale": round(sim.scale, 4), "gravity_tilt_deg": round(tilt, 3)}


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..cli.cmd_poses import config_from_args
    from ..cli.command import ProgressBar
    from ..errors import InputError, OutputExistsError
    from ..poses import estimate_poses
    from ..scene import load_scene

    scene = load_scene(args.scene)
    if not scene.has_poses:
        raise InputError("the benchmark needs a scene with poses to compare against", scene.root)
    cfg = config_from_args(args)
    if args.keep is not None:
        out = Path(args.keep).absolute()
        if out.exists():
            raise OutputExistsError("already exists; choose another --keep folder", out)
        tmp_parent = None
    else:
        tmp_parent = Path(tempfile.mkdtemp(prefix="clr3d-bench-poses-"))
        out = tmp_parent / "scene"
    try:
        strip_poses(scene, out, depth=not args.no_depth, intrinsics=not args.unknown_intrinsics)
        with ProgressBar("poses", enabled=True) as bar:
            res = estimate_poses(out, cfg, progress=bar)
    finally:
        if tmp_parent is not None:
            shutil.rmtree(tmp_parent, ignore_errors=True)
    truth = {f.name: f.c2w for f in scene.frames}
    estimated = {f.name: f.c2w for f in res.frames}
    r = res.to_dict()
    return {"scene": str(scene.root), "frames": len(scene.frames),
            "size": f"{scene.frames[0].intrinsics.width}x{scene.frames[0].intrinsics.height}",
            "registered": res.registered, "total": res.total,
            "registered_fraction": round(res.registered / max(res.total, 1), 4),
            **pose_errors(estimated, truth), "seconds": r["seconds"],
            "stage_seconds": r["stage_seconds"], "model_sizes": r["model_sizes"],
            "reprojection_error_px": r["reprojection_error_px"], "points": r["points"],
            "scale_source": r["scale_source"], "scale_spread": r["scale_spread"],
            "up_source": r["up_source"], "focal_px": r["focal_px"],
            "intrinsics_refined": r["intrinsics_refined"], "matcher": r["matcher"],
            "kept": str(out) if args.keep is not None else None,
            "eval": "not run: clr3d eval does not exist yet"}


def describe(r: dict[str, Any]) -> str:
    def fmt(v, unit=""):
        return "n/a" if v is None else f"{v}{unit}"

    return "\n".join([
        f"poses benchmark on {r['scene']} ({r['frames']} frames {r['size']}, {r['matcher']} "
        f"matching)",
        f"  registered {r['registered']}/{r['total']} ({100 * r['registered_fraction']:.1f}%), "
        f"models {r['model_sizes']}, {r['points']} points, reprojection "
        f"{r['reprojection_error_px']} px",
        f"  after Sim(3): median position error {fmt(r['position_err_median_m'], ' m')}, "
        f"median rotation error {fmt(r['rotation_err_median_deg'], ' deg')} "
        f"({r.get('alignment', 'n/a')})",
        f"  gravity: up from {r['up_source']}, tilt {fmt(r.get('gravity_tilt_deg'), ' deg')}; "
        f"scale from {r['scale_source']}, Sim(3) scale {fmt(r.get('sim3_scale'))}",
        f"  {r['seconds']} s ({r['stage_seconds']}); {r['eval']}",
    ])


BENCHMARK = register(Benchmark(
    name="poses", help="strip a scene's poses, recover them from the images with pycolmap and "
                       "compare with the originals (registered fraction, position and rotation "
                       "errors after Sim(3) alignment, seconds)",
    add_arguments=_add_arguments, run=run, describe=describe))
