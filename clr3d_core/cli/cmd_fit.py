"""``clr3d fit SCENE``: fit the voxel radiance field of a scene folder and evaluate it.

The checkpoint goes to ``SCENE/.clr3d/field/field.npz`` and the figures to
``SCENE/.clr3d/field/metrics.json``. An existing checkpoint is resumed (a finished one is only
evaluated again); ``--restart`` discards it and fits anew.
"""

from __future__ import annotations

import argparse
import logging
import resource
from typing import Any

from .command import Command, ProgressBar

log = logging.getLogger(__name__)


def add_field_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``clr3d fit`` and ``clr3d bench fit``."""
    parser.add_argument("scene", help="the scene folder (posed frames; depth enables the "
                                      "depth-guided fit)")
    parser.add_argument("--preset", choices=("fast", "quality"), default="fast",
                        help="named field configuration (default fast)")
    parser.add_argument("--rgb-only", action="store_true",
                        help="ignore depth when fitting (the paper's setting); depth, when "
                             "present, still scores the result")
    parser.add_argument("--device", default="cpu", help="cpu or cuda (default cpu)")
    parser.add_argument("--holdout", type=int, default=8, metavar="N",
                        help="hold out every N-th frame for evaluation (0: train on all; "
                             "default 8)")
    parser.add_argument("--novel-points", type=int, default=0, metavar="N",
                        help="also hold out every N-th capture point entirely, to score views "
                             "from places no training frame was taken (psnr_novel; default 0)")
    parser.add_argument("--iterations", type=int, default=None, metavar="N",
                        help="override the preset's number of optimisation steps")
    parser.add_argument("--voxel", type=float, default=None, metavar="M",
                        help="override the preset's final voxel size, metres")
    parser.add_argument("--threads", type=int, default=None, metavar="N",
                        help="torch CPU threads (default: torch's choice)")


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, MiB (Linux reports KiB)."""
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)


def prepare(args: argparse.Namespace):
    """Load the scene and its frames and pick the configuration: (scene, data, split, cfg)."""
    import torch

    from ..errors import InputError
    from ..field import frame_data_from_scene, preset, split_frames
    from ..scene import load_scene

    if args.threads is not None:
        if args.threads < 1:
            raise InputError(f"--threads must be >= 1, got {args.threads}")
        torch.set_num_threads(args.threads)
    if args.device not in ("cpu", "cuda") and not args.device.startswith("cuda:"):
        raise InputError(f"--device must be cpu or cuda, not {args.device!r}")
    scene = load_scene(args.scene)
    data = frame_data_from_scene(scene)
    split = split_frames(data, args.holdout, args.novel_points)
    cfg = preset(args.preset, rgb_only=args.rgb_only or not data.has_depth)
    if args.iterations is not None:
        if args.iterations < 0:
            raise InputError(f"--iterations must be >= 0, got {args.iterations}")
        cfg = cfg.replace(iterations=args.iterations)
    if args.voxel is not None:
        if not args.voxel > 0:
            raise InputError(f"--voxel must be > 0, got {args.voxel}")
        cfg = cfg.replace(voxel_size=args.voxel)
    return scene, data, split, cfg


def result_figures(res) -> dict[str, Any]:
    """The figures of a :class:`~clr3d_core.field.FieldResult` as JSON-ready values."""
    return {"mode": res.mode, "seconds": round(res.seconds, 2),
            "cpu_seconds": round(res.cpu_seconds, 2), **res.metrics,
            "grid_shape": list(res.grid_shape), "voxel_size_m": res.field.geometry.voxel_size,
            "steps": res.steps, "eval_seconds": round(res.eval_seconds, 2),
            "n_train": len(res.split.train)}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_field_arguments(parser)
    parser.add_argument("--restart", action="store_true",
                        help="discard an existing checkpoint and fit from scratch")


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..field import checkpoint_path, fit
    from ..storage import write_json

    from ..poses import ensure_poses

    with ProgressBar("poses") as bar:
        ensure_poses(args.scene, progress=bar)  # an images-only folder gets SfM poses first
    scene, data, split, cfg = prepare(args)
    ckpt = checkpoint_path(scene.root)
    with ProgressBar("fit", enabled=True) as bar:
        res = fit(data, cfg, split, progress=bar, checkpoint=ckpt, resume=not args.restart,
                  rgb_only=args.rgb_only, device=args.device)
    out = {"scene": str(scene.root), **result_figures(res), "checkpoint": str(ckpt),
           "resumed_from": res.resumed_from, "preset": args.preset,
           "peak_rss_mb": peak_rss_mb()}
    write_json(ckpt.parent / "metrics.json", out)
    return out


def describe(r: dict[str, Any]) -> str:
    def fmt(v, unit=""):
        return "n/a" if v is None else f"{v}{unit}"

    return "\n".join([
        f"fitted {r['scene']} ({r['mode']}, {r['steps']} steps, grid {r['grid_shape']}) in "
        f"{r['seconds']} s",
        f"  held-out PSNR {fmt(r['psnr_heldout'], ' dB')}, median depth error "
        f"{fmt(r['depth_err_median_m'], ' m')} ({r['n_heldout']} frames)",
        f"  novel capture points: PSNR {fmt(r['psnr_novel'], ' dB')}, median depth error "
        f"{fmt(r['depth_err_novel_m'], ' m')} ({r['n_novel']} frames)",
        f"  peak memory {r['peak_rss_mb']} MiB; checkpoint {r['checkpoint']}",
    ])


COMMAND = Command(name="fit", help="fit the voxel radiance field of a scene folder (checkpoint "
                                   "under SCENE/.clr3d/field, resumable)",
                  add_arguments=add_arguments, run=run, describe=describe)
