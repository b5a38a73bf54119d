"""``clr3d generate OUT``: one procedural scene captured by the exploring agent."""

from __future__ import annotations

import argparse
from typing import Any

from ..datagen.config import LEVELS
from .command import Command, ProgressBar

DEFAULT_SURFACE_DETAIL = 0.3
"""Contrast of ``--surface-detail`` given without a value."""


def add_scene_arguments(p: argparse.ArgumentParser, views_help: str) -> None:
    """Options shared by ``generate`` and ``dataset``."""
    p.add_argument("--level", choices=LEVELS, default="single-room",
                   help="single room, 2-3 rooms joined by doorways, or a whole house")
    p.add_argument("--seed", type=int, default=0, help="seed (same seed, same scene)")
    p.add_argument("--views", type=int, default=None, metavar="N", help=views_help)
    p.add_argument("--size", default="256x256", metavar="WxH",
                   help="image size in pixels (90 degree horizontal field of view)")
    p.add_argument("--no-questions", action="store_true",
                   help="do not write questions.json (templated questions answered on the "
                        "ground truth)")
    p.add_argument("--surface-detail", type=float, nargs="?", const=DEFAULT_SURFACE_DETAIL,
                   default=0.0, metavar="AMOUNT",
                   help="add fine solid-noise surface detail (plaster, grain) to the albedo, as "
                        "real captures have and flat renders lack (structure from motion needs "
                        f"it); AMOUNT is its contrast in [0, 1] (default {DEFAULT_SURFACE_DETAIL} "
                        "when the flag is given; off without it)")


def scene_config(args: argparse.Namespace, seed: int | None = None, preview: bool = False):
    """The :class:`GenerateConfig` the shared options describe."""
    from ..datagen.generate import GenerateConfig, parse_size

    from ..datagen.raycast import ShadingConfig

    w, h = parse_size(args.size)
    seed = args.seed if seed is None else seed
    shading = ShadingConfig()
    if args.surface_detail:
        # the noise is seeded by the scene seed (in a dataset: the base seed; each scene's own
        # geometry still gives it its own pattern)
        shading = ShadingConfig(surface_detail=args.surface_detail, surface_detail_seed=seed)
    return GenerateConfig(level=args.level, seed=seed, views=args.views, width=w, height=h,
                          preview=preview, questions=not args.no_questions, shading=shading)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("out", help="folder to create (refused if it exists and is not empty)")
    add_scene_arguments(p, "number of kept views (default 100 single-room, 300 multi-room, "
                           "600 house)")
    p.add_argument("--preview", action="store_true",
                   help="also write OUT/preview/floorplan.png and OUT/preview/views.png")
    p.add_argument("--force", action="store_true", help="replace an existing OUT")


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from ..datagen.generate import generate_scene

    cfg = scene_config(args, preview=args.preview)
    with ProgressBar("generate", enabled=True) as bar:
        result = generate_scene(cfg, args.out, progress=bar, overwrite=args.force)
    return result.to_dict()


def describe_scene(r: dict[str, Any]) -> str:
    text = (f"{r['scene_id']} ({r['level']}): {r['frames']} views at {r['size']}, "
            f"{r['n_rooms']} room(s), {r['n_objects']} objects, {r['triangles']} triangles, "
            f"{r['seconds']:.1f} s\n  -> {r['path']}")
    if r.get("questions"):
        text += f"\n  {r['questions']} questions in questions.json"
    if r["frames"] < r["views"]:
        text += f"\n  only {r['frames']} of the {r['views']} views asked for pass the depth rule"
    for p in r.get("previews", []):
        text += f"\n  preview: {p}"
    return text


COMMAND = Command(
    name="generate",
    help="generate a procedural indoor scene (house, agent capture, ground truth, questions) "
         "as a scene folder",
    add_arguments=_add_arguments,
    run=_run,
    describe=describe_scene,
)
