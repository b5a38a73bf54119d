"""``clr3d eval DATASET [DATASET ...]``: question-answering accuracy per family, the paper's
Table 1 layout; several datasets are pooled into one table over all their questions of the split
(:func:`~clr3d_core.eval.vqa.evaluate_datasets`).

Every scene of the split is prepared first when needed (field fitted with the ``fast`` preset,
pixel features fused, instances and rooms segmented; cached in the scene folder), so a first run
on a dataset takes minutes per scene and later runs seconds. ``--bias`` prints instead, per
template of the split, the answer entropy and what the question-only baselines get right
(:func:`~clr3d_core.eval.vqa.bias_report`; no scene is prepared).
"""

from __future__ import annotations

import argparse
from typing import Any

from .command import Command, ProgressBar


def _add_arguments(p: argparse.ArgumentParser) -> None:
    from ..eval.vqa import ROWS
    from ..reason.parsers import parsers
    from ..reason.relations import relation_backends

    p.add_argument("dataset", nargs="+",
                   help="a dataset folder made by 'clr3d dataset'; several are pooled into one "
                        "table over all their questions of the split (a few test rooms leave a "
                        "family's figure to a handful of objects)")
    p.add_argument("--split", default="test", help="split to evaluate (default test)")
    p.add_argument("--features", default="lseg", choices=("lseg", "semantic"),
                   help="pixel features of the 'CLR3D' row (default lseg)")
    p.add_argument("--parser", default="grammar", choices=tuple(parsers()),
                   help="question parser of the CLR3D rows (default grammar)")
    p.add_argument("--relations", default="geometric", choices=tuple(relation_backends()),
                   help="relation back-end of the CLR3D rows (default geometric)")
    p.add_argument("--rows", default=",".join(ROWS), metavar="ROW,ROW",
                   help="comma-separated rows to compute (default: all of "
                        f"{', '.join(ROWS)})")
    p.add_argument("--unseen", action="store_true",
                   help="use questions_unseen.json (test concepts replaced by synonyms)")
    p.add_argument("--max-scenes", type=int, default=0, metavar="N",
                   help="only the first N scenes of the split of each dataset (0: all)")
    p.add_argument("--preset", default="fast", help="field preset for scenes without a field")
    p.add_argument("--iterations", type=int, default=None, metavar="N",
                   help="override the preset's optimisation steps when fitting")
    p.add_argument("--bias", action="store_true",
                   help="instead of Table 1, print per template of the split its answer "
                        "entropy, most frequent answer and what the question-only baselines "
                        "get right (no scene is prepared)")
    p.add_argument("--out", default=None, metavar="JSON",
                   help="also write the result here (refused if it exists)")
    p.add_argument("--answers", default=None, metavar="JSON",
                   help="also write every question of the split with its true answer and "
                        "each row's, to see which ones fail (refused if it exists)")


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from pathlib import Path

    from ..errors import InputError, OutputExistsError
    from ..eval.vqa import EvalConfig, evaluate_datasets
    from ..storage import write_json

    for path, flag in ((args.out, "--out"), (args.answers, "--answers")):
        if path and Path(path).exists():
            raise OutputExistsError(f"already exists; choose another {flag}", path)
    if args.bias:
        from ..eval.vqa import bias_report

        if len(args.dataset) > 1:
            raise InputError("--bias reports on one dataset; give one folder")
        result = bias_report(args.dataset[0], args.split, args.unseen)
        if args.out:
            write_json(args.out, result)
        return result
    rows = tuple(r.strip() for r in args.rows.split(",") if r.strip())
    cfg = EvalConfig(split=args.split, features=args.features, parser=args.parser,
                     relations=args.relations, rows=rows, unseen=args.unseen,
                     max_scenes=args.max_scenes, preset=args.preset,
                     iterations=args.iterations)
    with ProgressBar("scenes", enabled=not getattr(args, "json", False)) as bar:
        result = evaluate_datasets(args.dataset, cfg, progress=bar)
    answers = result.pop("answers")
    if args.answers:
        write_json(args.answers, answers)
        result["answers_file"] = str(args.answers)
    if args.out:
        write_json(args.out, result)
    return result


def _describe(r: dict[str, Any]) -> str:
    from ..eval.vqa import format_bias, format_table

    return format_bias(r) if "templates" in r else format_table(r)


COMMAND = Command(name="eval", help="question-answering accuracy on a dataset split, per "
                                    "question family (the paper's Table 1)",
                  add_arguments=_add_arguments, run=_run, describe=_describe)
