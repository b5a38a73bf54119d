"""``clr3d info SCENE``: what a scene folder holds, as CLR3D reads it (writes nothing)."""

from __future__ import annotations

import argparse
from typing import Any

from .command import Command


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="the scene folder (transforms.json, COLMAP sparse/0 + "
                                      "images/, 3DMV-VQA N.png + N.json views, or images/)")
    parser.add_argument("--no-check-images", action="store_true",
                        help="only check that image files exist, do not open them")
    parser.add_argument("--no-depth-bounds", action="store_true",
                        help="bound the scene by its cameras only (skip reading depth maps)")


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..scene import load_scene
    from ..scene.summary import scene_summary

    scene = load_scene(args.scene, check_images=not args.no_check_images)
    return scene_summary(scene, use_depth=not args.no_depth_bounds)


def describe(r: dict[str, Any]) -> str:
    from ..scene.summary import summary_rows

    rows = summary_rows(r)
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"{name:<{width}}  {value}" for name, value in rows)


COMMAND = Command(name="info", help="show what a scene folder holds: layout, frames, cameras, "
                                    "depth, ground truth, bounds",
                  add_arguments=add_arguments, run=run, describe=describe)
