"""``clr3d train relations DATASET [DATASET ...]``: train the learned relation modules (one 3D
conv net per relation, the ``learned`` relation back-end); ``clr3d train relations-score
DATASET [DATASET ...]``: score weights on a held-out split (per-relation accuracy against the
geometric definitions, and one-hop relation questions answered on ground-truth scene graphs)."""

from __future__ import annotations

import argparse
from typing import Any

from .command import ProgressBar, add_json_flag, weights_out


def add_parsers(sub) -> None:
    """Add the ``relations`` and ``relations-score`` sub-commands to the ``train`` sub-parsers."""
    from ..reason.relations import RELATIONS

    q = sub.add_parser("relations",
                       help="the learned relation modules (3D conv nets over instance voxel "
                            "grids), against the geometric definitions",
                       description="Train one small 3D conv net per relation on object pairs and "
                                   "triples of generated scenes, labelled by the geometric "
                                   "definitions (balanced yes/no, ambiguous cases left out); "
                                   "score them on the held-out split.")
    q.add_argument("datasets", nargs="+", metavar="DATASET",
                   help="dataset folders written by 'clr3d dataset' (scene.json and the "
                        "ground-truth mesh are what is read)")
    q.add_argument("--out", default="relations.pt",
                   help="weights file (.pt); its config goes to the .json beside it "
                        "(default: %(default)s)")
    q.add_argument("--relations", nargs="+", default=list(RELATIONS), choices=list(RELATIONS),
                   metavar="REL", help="relations to train (default: all 11)")
    q.add_argument("--steps", type=int, default=400, help="optimiser steps per relation")
    q.add_argument("--batch-size", type=int, default=32, help="examples per step")
    q.add_argument("--lr", type=float, default=2e-3, help="peak learning rate")
    q.add_argument("--seed", type=int, default=0, help="seed")
    q.add_argument("--threads", type=int, default=1, help="torch CPU threads (0: default)")
    q.add_argument("--max-minutes", type=float, default=0.0,
                   help="stop after this many minutes of training, shared among the relations "
                        "(0: no limit)")
    q.add_argument("--eval-split", default="test",
                   help="held-out split scored after training ('' to skip)")
    q.add_argument("--questions", action="store_true",
                   help="also score one-hop relation questions on the held-out split")
    q.add_argument("--force", action="store_true", help="replace existing weights")
    add_json_flag(q)
    q.set_defaults(_train=_run_relations)

    s = sub.add_parser("relations-score",
                       help="per-relation accuracy and one-hop relation-question accuracy of "
                            "relation-net weights on a dataset split",
                       description="Score relation-net weights on generated datasets: accuracy "
                                   "against the geometric definitions (balanced yes/no), and "
                                   "generated one-hop relation questions answered on "
                                   "ground-truth scene graphs with the learned back-end.")
    s.add_argument("datasets", nargs="+", metavar="DATASET",
                   help="dataset folders written by 'clr3d dataset'")
    s.add_argument("--weights", default=None,
                   help="the .pt weights (default: the shipped assets/models/relations.pt)")
    s.add_argument("--split", default="test", help="split to score (default: %(default)s)")
    s.add_argument("--seed", type=int, default=0, help="seed of example and question sampling")
    add_json_flag(s)
    s.set_defaults(_train=_run_score)


def _questions(scenes, backend, seed: int) -> dict[str, Any]:
    from ..reason.relation_train import relation_question_accuracy

    return {"boxes": relation_question_accuracy(scenes, backend, seed=seed),
            "points": relation_question_accuracy(scenes, backend, seed=seed, as_points=True),
            "geometric": relation_question_accuracy(scenes, "geometric", seed=seed)}


def _run_score(args: argparse.Namespace) -> dict[str, Any]:
    from ..reason.relation_nets import LearnedRelations, load_relation_modules
    from ..reason.relation_train import (RelationTrainConfig, evaluate_relation_modules,
                                         load_relation_scenes)

    modules = load_relation_modules(args.weights)
    with ProgressBar("voxelising") as bar:
        scenes = load_relation_scenes(args.datasets, (args.split,), progress=bar)
    cfg = RelationTrainConfig(seed=args.seed)
    return {"what": "relations-score", "split": args.split, "scenes": len(scenes),
            **evaluate_relation_modules(modules, scenes, cfg),
            "questions": _questions(scenes, LearnedRelations(modules), args.seed)}


def _run_relations(args: argparse.Namespace) -> dict[str, Any]:
    from ..reason.relation_nets import LearnedRelations
    from ..reason.relation_train import (RelationTrainConfig, load_relation_scenes,
                                         train_relation_modules)

    out = weights_out(args)
    cfg = RelationTrainConfig(relations=tuple(args.relations), steps=args.steps,
                              batch_size=args.batch_size, lr=args.lr, seed=args.seed,
                              threads=args.threads, max_minutes=args.max_minutes,
                              eval_split=args.eval_split)
    with ProgressBar("training") as bar:
        result = train_relation_modules(args.datasets, cfg, progress=bar)
    figures = result.figures
    if args.questions and args.eval_split:
        held = load_relation_scenes(args.datasets, (args.eval_split,), cfg.voxel_size)
        figures["questions"] = _questions(held, LearnedRelations(result.modules), args.seed)
        result.modules.meta["training"] = figures
    weights, meta = result.modules.save(out, overwrite=args.force)
    return {"what": "relations", "weights": str(weights), "config": str(meta),
            "size_mb": round(weights.stat().st_size / 1e6, 2), **figures}


def _accuracy_lines(r: dict[str, Any]) -> list[str]:
    lines = []
    per = r.get("per_relation") or {}
    if per:
        lines.append("relation     n   boxes  points   (accuracy vs the geometric definitions)")
        for rel, v in per.items():
            if v["n"]:
                lines.append(f"{rel:<10} {v['n']:>4}   {v['boxes']:.3f}   {v['points']:.3f}")
            else:
                lines.append(f"{rel:<10}    0   (no held-out yes/no examples)")
        lines.append(f"mean            {r['mean_boxes']:.3f}   {r['mean_points']:.3f}")
    qs = r.get("questions")
    if qs:
        for name, q in qs.items():
            if q["n"]:
                lines.append(f"one-hop relation questions ({name}): {q['accuracy']:.3f} of "
                             f"{q['n']}")
    return lines


def _describe(r: dict[str, Any]) -> str:
    if r.get("what") == "relations-score":
        return "\n".join([f"{r['split']} split, {r['scenes']} scenes"] + _accuracy_lines(r))
    lines = [f"trained {len(r['relations'])} relation nets on {r['train_scenes']} scenes in "
             f"{r['train_seconds']:.0f} s"]
    for rel, v in r["relations"].items():
        lines.append(f"  {rel:<10} {v['steps']} steps, loss {v['final_loss']:.3f}, examples "
                     f"{v['examples']['yes']} yes / {v['examples']['no']} no")
    ev = r.get("eval")
    if ev:
        lines.append(f"held-out {ev['split']} ({ev['scenes']} scenes):")
        lines += _accuracy_lines({**ev, "questions": r.get("questions")})
    lines.append(f"  -> {r['weights']} ({r['size_mb']} MB) + {r['config']}")
    return "\n".join(lines)


DESCRIBERS = {"relations": _describe, "relations-score": _describe}
