"""``clr3d batch DATASET --stage fit|prepare|eval|all``: every scene of a dataset, one task each.

On Ray when it is installed (a local instance by default, a cluster with ``--address``),
otherwise (or with ``--jobs 1``) one scene after the other in this process, with the same
outputs. Scenes whose outputs are current are skipped; failed scenes are listed at the end.
``--json`` keys: ``scenes``, ``done``, ``skipped`` (counts), ``failed`` (scene and error),
``seconds``, plus ``evaluation`` (accuracy per family) with the eval stage.
"""

from __future__ import annotations

import argparse
from typing import Any

from .command import Command, ProgressBar


def _add_arguments(p: argparse.ArgumentParser) -> None:
    from ..batch.config import STAGES

    p.add_argument("dataset", help="dataset folder (DATASET/scenes/<scene_id>/, as 'clr3d "
                                   "dataset' writes it) or a folder of scene folders")
    p.add_argument("--stage", choices=STAGES, default="all",
                   help="fit: field checkpoints; prepare: prepared scenes; eval: answers to "
                        "each scene's questions, merged into accuracy per family; all: every "
                        "stage (each stage runs the earlier ones a scene lacks; default all)")
    p.add_argument("--split", choices=("train", "val", "test"), default=None,
                   help="only the scenes of this split of DATASET/splits.json")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="scenes at once (default: every core with Ray, 1 without; 1 runs in "
                        "this process)")
    p.add_argument("--address", default=None, metavar="auto|HOST:PORT",
                   help="join this Ray cluster instead of starting a local Ray instance")
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="torch threads per scene (default: cores // jobs locally, 1 on a "
                        "cluster, where each task reserves this many CPUs)")
    p.add_argument("--preset", choices=("fast", "quality"), default="fast",
                   help="field preset (default fast)")
    p.add_argument("--iterations", type=int, default=None, metavar="N",
                   help="override the preset's optimisation steps")
    p.add_argument("--voxel", type=float, default=None, metavar="M",
                   help="override the preset's final voxel size, metres")
    p.add_argument("--holdout", type=int, default=0, metavar="N",
                   help="hold out every N-th frame from fitting and score it (default 0: fit "
                        "on every frame)")
    p.add_argument("--device", default="cpu", help="cpu or cuda (default cpu)")
    p.add_argument("--features", choices=("lseg", "semantic"), default="lseg",
                   help="pixel features of the prepared scenes (default lseg; semantic: the "
                        "paper's 'w/ Semantic' oracle)")
    p.add_argument("--method", choices=("default", "dbscan"), default="default",
                   help="instance segmentation method (default default)")
    p.add_argument("--parser", default="grammar", help="question parser (default grammar)")
    p.add_argument("--relations", default="geometric",
                   help="relation back-end (default geometric)")
    p.add_argument("--force", action="store_true",
                   help="redo every stage of every scene even when its outputs are current "
                        "(refits the fields from scratch)")


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from ..batch import BatchConfig, ExecutorConfig, run_batch

    cfg = BatchConfig(stage=args.stage, preset=args.preset, iterations=args.iterations,
                      voxel_size=args.voxel, holdout=args.holdout, device=args.device,
                      features=args.features, method=args.method, parser=args.parser,
                      relations=args.relations, force=args.force)
    ex = ExecutorConfig(jobs=args.jobs, address=args.address, threads=args.threads,
                        use_ray=False if args.jobs == 1 and args.address is None else None)
    with ProgressBar(f"batch {args.stage}") as bar:
        return run_batch(args.dataset, cfg, ex, split=args.split, progress=bar).to_dict()


def _describe(r: dict[str, Any]) -> str:
    lines = [f"{r['stage']} on {r['scenes']} scenes of {r['dataset']}: {r['done']} done, "
             f"{r['skipped']} skipped (current), {len(r['failed'])} failed, "
             f"{r['seconds']:.1f} s ({r['executor']}, {r['jobs']} at once, "
             f"{r['threads']} thread(s) each)"]
    ev = r.get("evaluation")
    if ev:
        acc = ", ".join(f"{k} {v:.1f}%" for k, v in sorted(ev["accuracy"].items(),
                                                              key=lambda kv: kv[0] == "overall"))
        lines.append(f"  accuracy over {ev['questions']} questions of {ev['scenes']} scenes "
                     f"({ev['features']}, {ev['parser']}): {acc or 'no answers'}")
        if ev["missing"]:
            lines.append(f"  without answers: {', '.join(ev['missing'])}")
    for f in r["failed"]:
        lines.append(f"  failed {f['scene']}: {f['error']}")
    lines.append(f"  report: {r['report']}")
    return "\n".join(lines)


COMMAND = Command(
    name="batch",
    help="fit, prepare or evaluate every scene of a dataset, one task per scene on Ray "
         "(local or a cluster) or in this process; resumable",
    add_arguments=_add_arguments,
    run=_run,
    describe=_describe,
)
