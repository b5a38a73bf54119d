"""``clr3d train context-head DATASET [DATASET ...]``: train the 3D context head that refines
pooled ``lseg`` superpoint features (:mod:`clr3d_core.grounding.context_head`)."""

from __future__ import annotations

import argparse
from typing import Any

from ..grounding.head_guard import GUARD_SIDE_M
from .command import ProgressBar, add_json_flag, weights_out


def add_parsers(sub) -> None:
    """Add the ``context-head`` sub-command to the ``train`` sub-parsers."""
    q = sub.add_parser("context-head",
                       help="the 3D context head over superpoints (refines pooled lseg features "
                            "in text space)",
                       description="Train the 3D context head on generated datasets (every "
                                   "split): per scene its field, fused lseg features and "
                                   "superpoints (cached per scene under --cache), then LSeg's "
                                   "softmax over label text embeddings per superpoint.")
    q.add_argument("datasets", nargs="+", metavar="DATASET",
                   help="dataset folders written by 'clr3d dataset' (all their splits are "
                        "trained on)")
    q.add_argument("--held-out", action="append", default=[], metavar="DATASET",
                   help="a dataset whose test split must not be trained on (a training scene "
                        "of the same name is refused); repeatable")
    q.add_argument("--out", default="context_head.pt",
                   help="weights file (.pt); its config goes to the .json beside it "
                        "(default: %(default)s)")
    q.add_argument("--cache", default=".clr3d_context_head",
                   help="folder of the per-scene training samples (default: %(default)s)")
    q.add_argument("--cached-only", action="store_true",
                   help="train only on the scenes whose sample is already in --cache")
    q.add_argument("--max-scenes", type=int, default=0,
                   help="use only the first N scenes (0: all)")
    q.add_argument("--iterations", type=int, default=1500, help="optimiser steps")
    q.add_argument("--scenes-per-step", type=int, default=4, help="scenes per step")
    q.add_argument("--lr", type=float, default=2e-3, help="peak learning rate")
    q.add_argument("--neighbour-swap", type=float, default=0.25,
                   help="probability of training on a graph neighbour's feature")
    q.add_argument("--text-mix", type=float, default=0.15,
                   help="probability of pulling a training feature towards a random label")
    q.add_argument("--hidden", type=int, default=128, help="channels of the head")
    q.add_argument("--rounds", type=int, default=2, help="message-passing rounds")
    q.add_argument("--field-iterations", type=int, default=100,
                   help="field iterations (preset 'fast') for scenes without a field")
    q.add_argument("--val-scene", action="append", default=[], metavar="NAME",
                   help="a scene (folder name) held back for validation instead of a random "
                        "tenth; repeatable")
    q.add_argument("--guard-side", type=float, default=GUARD_SIDE_M, metavar="M",
                   help="at inference the head may not take a small label from a superpoint "
                        "whose pooled feature names it: the labels whose usual long side in the "
                        "size prior is at most M metres (0: no guard; default: %(default)s)")
    q.add_argument("--seed", type=int, default=0, help="seed")
    q.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: default)")
    q.add_argument("--force", action="store_true", help="replace existing weights")
    add_json_flag(q)
    q.set_defaults(_train=_run)


def _run(args: argparse.Namespace) -> dict[str, Any]:
    import time

    from ..errors import InputError
    from ..grounding.context_head import ContextHeadConfig
    from ..grounding.context_train import (HeadTrainConfig, build_samples, train_context_head,
                                           training_scene_dirs)

    out = weights_out(args)
    if args.max_scenes < 0:
        raise InputError(f"--max-scenes must be >= 0, got {args.max_scenes}")
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    cfg = HeadTrainConfig(head=ContextHeadConfig(hidden=args.hidden, rounds=args.rounds),
                          iterations=args.iterations, scenes_per_step=args.scenes_per_step,
                          lr=args.lr, seed=args.seed, threads=args.threads,
                          neighbour_swap=args.neighbour_swap, text_mix=args.text_mix,
                          field_iterations=args.field_iterations,
                          val_scenes=tuple(args.val_scene), guard_side=args.guard_side)
    scenes = training_scene_dirs(args.datasets, args.held_out)
    if args.max_scenes:
        scenes = scenes[:args.max_scenes]
    t0 = time.perf_counter()
    with ProgressBar("scenes") as bar:
        samples = build_samples(scenes, args.cache, cfg, args.cached_only, progress=bar)
    data_seconds = time.perf_counter() - t0
    if not samples:
        raise InputError("no cached training sample (run without --cached-only first)",
                         args.cache)
    with ProgressBar("training") as bar:
        result = train_context_head(samples, cfg, progress=bar)
    result.head.meta["figures"]["data_seconds"] = round(data_seconds, 1)
    result.head.meta["datasets"] = [str(d) for d in args.datasets]
    result.head.meta["held_out"] = [str(d) for d in args.held_out]
    weights, meta = result.head.save(out, overwrite=args.force)
    return {"what": "context-head", "weights": str(weights), "config": str(meta),
            "size_mb": round(weights.stat().st_size / 1e6, 2), "scenes": len(samples),
            "data_seconds": round(data_seconds, 1), **result.figures}


def _describe(r: dict[str, Any]) -> str:
    lines = [f"trained {r['iterations']} steps on {r['train_superpoints']} superpoints of "
             f"{r['train_scenes']} scenes in {r['train_seconds']:.0f} s (loss "
             f"{r['first_loss']:.3f} -> {r['final_loss']:.3f}); data {r['data_seconds']:.0f} s"]
    val = r.get("val")
    if val:
        lines.append(f"validation ({r['val_scenes']} scenes): voxel accuracy "
                     f"{val['pooled_voxel_accuracy']:.3f} -> {val['head_voxel_accuracy']:.3f}, "
                     f"voxel mIoU {val['pooled_voxel_miou']:.3f} -> {val['head_voxel_miou']:.3f}")
    lines.append(f"  -> {r['weights']} ({r['size_mb']} MB) + {r['config']}")
    return "\n".join(lines)


DESCRIBERS = {"context-head": _describe}
