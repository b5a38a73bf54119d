"""``clr3d demo``: the whole path on a generated scene — fit, answer questions with highlight
renders, export segmented meshes, and an ``index.html`` and contact sheet that show them."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .command import Command, ProgressBar

DEFAULT_OUT = Path("demo-output")


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default=str(DEFAULT_OUT), metavar="DIR",
                   help="where the demo writes (the scene goes to DIR/scene, the page to "
                        "DIR/index.html)")
    p.add_argument("--force", action="store_true", help="replace an earlier demo in DIR")
    p.add_argument("--seed", type=int, default=0, help="seed of the demo scene (default 0)")
    p.add_argument("--features", default="lseg", choices=("lseg", "semantic"),
                   help="pixel features: lseg (default, reads no ground truth) or semantic "
                        "(the scene's semantic masks, an oracle)")
    p.add_argument("--per-family", type=int, default=2, metavar="N",
                   help="questions asked per question family (default 2)")
    p.add_argument("--format", default="glb", choices=("ply", "obj", "glb"),
                   help="format of the exported meshes (default glb)")
    p.add_argument("--views", type=int, default=None, metavar="N",
                   help="views of the demo scene (default: the single-room default, 100)")
    p.add_argument("--size", default="256x256", metavar="WxH",
                   help="image size of the demo scene (default 256x256)")
    p.add_argument("--iterations", type=int, default=None, metavar="N",
                   help="field optimisation steps (default: the fast preset's)")


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from ..demo import DemoConfig, run_demo
    from ..datagen.generate import parse_size

    width, height = parse_size(args.size)
    cfg = DemoConfig(seed=args.seed, features=args.features, per_family=args.per_family,
                     export_format=args.format, views=args.views, width=width, height=height,
                     iterations=args.iterations)
    with ProgressBar("demo", enabled=not getattr(args, "json", False)) as bar:
        return run_demo(args.out, cfg, force=args.force, progress=bar)


def _describe(r: dict[str, Any]) -> str:
    lines = [f"demo scene {r['scene_id']}: {r['instances']} instances, {r['rooms']} rooms "
             f"({r['features']} features); {r['right']}/{len(r['questions'])} answers match the "
             f"ground truth; {r['seconds']['total']:.0f} s"]
    for q in r["questions"]:
        mark = "ok " if q["right"] else "NO "
        lines.append(f"  {mark} {q['question']} -> {q['answer']} (truth {q['truth']})")
    lines.append(f"  meshes: {r['meshes']}")
    lines.append(f"  open {r['index']} (contact sheet: {r['contact_sheet']})")
    return "\n".join(lines)


COMMAND = Command(
    name="demo",
    help="run the whole path on a generated demo scene: fit, answer questions with highlighted "
         "renders, export segmented meshes, write index.html",
    add_arguments=_add_arguments,
    run=_run,
    describe=_describe,
)
