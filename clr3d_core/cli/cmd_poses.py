"""``clr3d poses SCENE``: estimate camera poses from the images alone (pycolmap SfM).

Writes ``sparse/0`` and ``transforms.json`` beside ``images/`` (z-up world, metric when depth,
``--camera-height`` or ``--scale`` gives the scale); the images are not touched. Existing poses
are replaced only with ``--force``. See :mod:`clr3d_core.poses.job`.
"""

from __future__ import annotations

import argparse
from typing import Any

from .command import Command, ProgressBar


def add_poses_options(parser: argparse.ArgumentParser) -> None:
    """The options of ``clr3d poses`` that ``clr3d bench poses`` shares."""
    from ..poses.config import MATCHERS, PRESETS, SCALE_SOURCES, PosesConfig

    parser.add_argument("--matcher", choices=MATCHERS, default="auto",
                        help="exhaustive (every pair; small sets), sequential (neighbours in "
                             "file-name order; long captures) or auto (default)")
    parser.add_argument("--preset", choices=tuple(PRESETS), default="synthetic",
                        help="feature and mapper thresholds: synthetic (flat renders, default) "
                             "or colmap-defaults (textured photos)")
    parser.add_argument("--scale-source", choices=SCALE_SOURCES, default="auto",
                        help="where metric scale comes from (auto: depth maps if present, else "
                             "--camera-height, else --scale, else none)")
    parser.add_argument("--camera-height", type=float, default=None, metavar="M",
                        help="prior: height of the cameras above the floor, metres")
    parser.add_argument("--scale", type=float, default=None, metavar="S",
                        help="metres per reconstruction unit (when nothing else gives scale)")
    parser.add_argument("--threads", type=int, default=-1, metavar="N",
                        help="threads for COLMAP (default: all cores)")
    parser.add_argument("--no-align-walls", action="store_true",
                        help="keep the reconstruction's own turn about z (default: turn the "
                             "walls onto the x and y axes)")
    parser.add_argument("--max-mapping-seconds", type=float, default=None, metavar="S",
                        help="time budget of all mapping attempts together (default "
                             f"{PosesConfig().max_mapping_seconds:g}; 0: no limit, so that a "
                             "loaded machine registers as many images as an idle one)")


def config_from_args(args: argparse.Namespace):
    """The :class:`~clr3d_core.poses.PosesConfig` the options ask for."""
    from ..errors import InputError
    from ..poses import preset

    if args.threads == 0 or args.threads < -1:
        raise InputError(f"--threads must be >= 1 (or -1 for all cores), got {args.threads}")
    changes = {"align_walls": not args.no_align_walls}
    if args.max_mapping_seconds is not None:
        if args.max_mapping_seconds < 0:
            raise InputError(f"--max-mapping-seconds must be >= 0 (0: no limit), got "
                             f"{args.max_mapping_seconds}")
        changes["max_mapping_seconds"] = args.max_mapping_seconds
    return preset(args.preset, matcher=args.matcher, scale_source=args.scale_source,
                  camera_height=args.camera_height, scale=args.scale, num_threads=args.threads,
                  **changes)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="the scene folder (photos in images/; depth maps in depth/ "
                                      "give metric scale)")
    add_poses_options(parser)
    parser.add_argument("--force", action="store_true",
                        help="replace existing poses (transforms.json, sparse/0)")


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..poses import estimate_poses

    cfg = config_from_args(args)
    with ProgressBar("poses", enabled=True) as bar:
        res = estimate_poses(args.scene, cfg, progress=bar, force=args.force)
    return res.to_dict()


def describe(r: dict[str, Any]) -> str:
    lines = [f"registered {r['registered']} of {r['total']} images in {r['seconds']} s "
             f"({r['matcher']} matching), reprojection error {r['reprojection_error_px']} px",
             f"  up from {r['up_source']}; walls turned by {r['wall_yaw_deg']} deg onto x/y; "
             f"scale from {r['scale_source']} "
             f"({r['metres_per_unit']:.4g} m per unit)"]
    if r["unregistered"]:
        shown = ", ".join(r["unregistered"][:20])
        more = f" and {len(r['unregistered']) - 20} more" if len(r["unregistered"]) > 20 else ""
        lines.append(f"  not registered ({len(r['unregistered'])}): {shown}{more}")
    for note in r["notes"]:
        lines.append(f"  note: {note}")
    lines.append("  wrote " + ", ".join(r["written"]))
    return "\n".join(lines)


COMMAND = Command(name="poses", help="estimate camera poses from the images alone (pycolmap "
                                     "structure from motion); writes sparse/0 and "
                                     "transforms.json",
                  add_arguments=add_arguments, run=run, describe=describe)
