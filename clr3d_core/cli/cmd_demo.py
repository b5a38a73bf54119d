"""``clr3d demo``: a demo scene with preview pictures (later: fit, answer questions, export)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .command import Command, ProgressBar

DEFAULT_OUT = Path("demo-output")


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default=str(DEFAULT_OUT), metavar="DIR",
                   help="where the demo writes (the scene goes to DIR/scene)")
    p.add_argument("--force", action="store_true", help="replace an earlier demo in DIR")


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from ..datagen.generate import GenerateConfig, generate_scene

    cfg = GenerateConfig(level="single-room", seed=0, preview=True)
    with ProgressBar("demo: generate") as bar:
        result = generate_scene(cfg, Path(args.out) / "scene", progress=bar, overwrite=args.force)
    out = result.to_dict()
    out["pictures"] = out.pop("previews")
    return out


def _describe(r: dict[str, Any]) -> str:
    lines = [f"demo scene {r['scene_id']}: {r['frames']} views, {r['n_objects']} objects, "
             f"{r['seconds']:.1f} s", f"  scene folder: {r['path']}"]
    lines += [f"  picture: {p}" for p in r["pictures"]]
    return "\n".join(lines)


COMMAND = Command(
    name="demo",
    help="run the demo: generate a small scene and write its preview pictures",
    add_arguments=_add_arguments,
    run=_run,
    describe=_describe,
)
