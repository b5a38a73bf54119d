"""``clr3d train parser DATASET [DATASET ...]``: train the LSTM seq2seq question parser on the
datasets' generated (question, program) pairs and score exact programs on the held-out split."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .command import ProgressBar, add_json_flag, weights_out


def default_paraphrases() -> str:
    """The hand-written paraphrases kept with the tests, when this is a source checkout."""
    path = Path(__file__).resolve().parents[2] / "tests" / "data" / "paraphrases.json"
    return str(path) if path.is_file() else ""


def add_parsers(sub) -> None:
    """Add the ``parser`` sub-command to the ``train`` sub-parsers."""
    from ..reason.seq2seq_train import TrainConfig

    d = TrainConfig()
    q = sub.add_parser("parser", help="the LSTM seq2seq question parser ('--parser lstm')",
                       description="Train the LSTM encoder-decoder parser (attention, copy "
                                   "pointer for concept words) on the train split's "
                                   "(question, program) pairs; score exact programs on the "
                                   "test split, its unseen-concepts variant and paraphrases.")
    q.add_argument("datasets", nargs="+", metavar="DATASET",
                   help="dataset folders written by 'clr3d dataset' (with questions)")
    q.add_argument("--out", default="parser_lstm.pt",
                   help="weights file (.pt); its config and vocabulary go to the .json beside "
                        "it (default: %(default)s)")
    q.add_argument("--epochs", type=int, default=d.epochs, help="passes over the pairs")
    q.add_argument("--batch-size", type=int, default=d.batch_size, help="pairs per step")
    q.add_argument("--lr", type=float, default=d.lr, help="peak learning rate")
    q.add_argument("--seed", type=int, default=d.seed, help="seed")
    q.add_argument("--extra-rounds", type=int, default=d.extra_rounds,
                   help="more question sets generated per training scene (default: "
                        "%(default)s)")
    q.add_argument("--max-minutes", type=float, default=0.0,
                   help="stop early after this many minutes (0: no limit)")
    q.add_argument("--threads", type=int, default=d.threads,
                   help="torch CPU threads (default: %(default)s)")
    q.add_argument("--paraphrases", default=default_paraphrases(),
                   help="paraphrase file to score ('' to skip; default: the tests' own)")
    q.add_argument("--force", action="store_true", help="replace existing weights")
    add_json_flag(q)
    q.set_defaults(_train=_run)


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from ..reason.seq2seq_train import TrainConfig, train_and_score

    out = weights_out(args)
    cfg = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                      seed=args.seed, extra_rounds=args.extra_rounds,
                      max_minutes=args.max_minutes, threads=args.threads)
    with ProgressBar("training") as bar:
        result = train_and_score(args.datasets, cfg, args.paraphrases or None, progress=bar)
    weights, meta = result.parser.save(out, result.figures, overwrite=args.force)
    return {"what": "parser", "weights": str(weights), "config": str(meta),
            "size_mb": round(weights.stat().st_size / 1e6, 2), **result.figures}


def _describe(r: dict[str, Any]) -> str:
    lines = [f"trained {r['steps']} steps ({r['epochs_run']} epochs, best {r['best_epoch']}) on "
             f"{r['train_pairs']} pairs ({r['dataset_train_questions']} dataset + "
             f"{r['generated_train_questions']} generated questions) in "
             f"{r['train_seconds']:.0f} s, final loss {r['final_loss']:.3f}"]
    for name, s in r.get("exact_program_accuracy", {}).items():
        fam = ", ".join(f"{k} {v:.1f}" for k, v in s["lstm"]["by_family"].items())
        lines.append(f"{name} ({s['lstm']['n']} questions): exact program lstm "
                     f"{s['lstm']['overall']:.2f} % (grammar {s['grammar']['overall']:.2f} %)"
                     + (f"; {fam}" if fam else ""))
    lines.append(f"  -> {r['weights']} ({r['size_mb']} MB) + {r['config']}")
    return "\n".join(lines)


DESCRIBERS = {"parser": _describe}
