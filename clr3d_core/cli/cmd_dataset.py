"""``clr3d dataset OUT --scenes N``: many generated scenes and their 7:1:2 split."""

from __future__ import annotations

import argparse
from typing import Any

from .cmd_generate import add_scene_arguments, scene_config
from .command import Command, ProgressBar


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("out", help="dataset folder (OUT/scenes/<scene_id>/, OUT/splits.json); "
                               "an earlier run of the same dataset is resumed")
    p.add_argument("--scenes", type=int, default=10, metavar="N", help="number of scenes")
    add_scene_arguments(p, "kept views per scene (default 100 single-room, 300 multi-room, "
                           "600 house)")
    p.add_argument("--force", action="store_true",
                   help="regenerate every scene, even in a folder that holds other data")


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from ..datagen.dataset import DatasetConfig, generate_dataset

    cfg = DatasetConfig(scenes=args.scenes, scene=scene_config(args))
    with ProgressBar("scenes") as bar:
        return generate_dataset(cfg, args.out, progress=bar, overwrite=args.force).to_dict()


def _describe(r: dict[str, Any]) -> str:
    s = r["splits"]
    return (f"{r['scenes']} scenes ({r['generated']} generated, {r['skipped']} already there), "
            f"{r['frames']} views, {r['questions']} questions, "
            f"split {s['train']}/{s['val']}/{s['test']} train/val/test, "
            f"{r['seconds']:.1f} s\n  -> {r['path']}")


COMMAND = Command(
    name="dataset",
    help="generate many procedural scenes, a 7:1:2 train/val/test split by scene and their "
         "questions",
    add_arguments=_add_arguments,
    run=_run,
    describe=_describe,
)
