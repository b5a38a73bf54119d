"""``clr3d train qa-baseline DATASET [DATASET ...]``: train the "LSTM (question only)" baseline
of Table 1 and score it per family on the test split."""

from __future__ import annotations

import argparse
from typing import Any

from .command import ProgressBar, add_json_flag, weights_out


def add_parsers(sub) -> None:
    """Add the ``qa-baseline`` sub-command to the ``train`` sub-parsers."""
    from ..reason.qa_lstm import QATrainConfig

    d = QATrainConfig()
    q = sub.add_parser("qa-baseline", help="the 'LSTM (question only)' answer baseline",
                       description="Train an LSTM that answers from the question alone (one "
                                   "word among the train split's answers); score it per "
                                   "family on the test split beside the Q-type baselines.")
    q.add_argument("datasets", nargs="+", metavar="DATASET",
                   help="dataset folders written by 'clr3d dataset' (with questions)")
    q.add_argument("--out", default="qa_lstm.pt",
                   help="weights file (.pt); config, vocabulary and answers go to the .json "
                        "beside it (default: %(default)s)")
    q.add_argument("--epochs", type=int, default=d.epochs, help="passes over the questions")
    q.add_argument("--batch-size", type=int, default=d.batch_size, help="questions per step")
    q.add_argument("--lr", type=float, default=d.lr, help="peak learning rate")
    q.add_argument("--seed", type=int, default=d.seed, help="seed")
    q.add_argument("--max-minutes", type=float, default=0.0,
                   help="stop early after this many minutes (0: no limit)")
    q.add_argument("--threads", type=int, default=d.threads,
                   help="torch CPU threads (default: %(default)s)")
    q.add_argument("--force", action="store_true", help="replace existing weights")
    add_json_flag(q)
    q.set_defaults(_train=_run)


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from ..reason.qa_lstm import QATrainConfig, train_and_score_qa

    out = weights_out(args)
    cfg = QATrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                        seed=args.seed, threads=args.threads, max_minutes=args.max_minutes)
    with ProgressBar("training") as bar:
        model, figures = train_and_score_qa(args.datasets, cfg, progress=bar)
    weights, meta = model.save(out, figures, overwrite=args.force)
    return {"what": "qa-baseline", "weights": str(weights), "config": str(meta),
            "size_mb": round(weights.stat().st_size / 1e6, 2), **figures}


def _describe(r: dict[str, Any]) -> str:
    lines = [f"trained {r['steps']} steps ({r['epochs_run']} epochs, best {r['best_epoch']}) on "
             f"{r['train_questions']} questions, {r['answers']} answers, in "
             f"{r['train_seconds']:.0f} s"]
    cols = ("concept", "counting", "relation", "comparison", "overall")
    table = r.get("test_accuracy", {})
    if table:
        lines.append(f"test split ({r['test_questions']} questions), accuracy %:")
        lines.append(f"  {'':22s}" + "".join(f"{c:>11s}" for c in cols))
        for row, acc in table.items():
            lines.append(f"  {row:22s}" + "".join(
                f"{acc[c]:11.1f}" if c in acc else f"{'-':>11s}" for c in cols))
    lines.append(f"  -> {r['weights']} ({r['size_mb']} MB) + {r['config']}")
    return "\n".join(lines)


DESCRIBERS = {"qa-baseline": _describe}
