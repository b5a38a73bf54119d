"""``clr3d train pixel-encoder DATASET [DATASET ...]``: train the ``lseg`` pixel encoder;
``clr3d train score DATASET [DATASET ...]``: score weights (2D mIoU, pixel accuracy, synonyms)
on a held-out split."""

from __future__ import annotations

import argparse
from typing import Any

from .command import ProgressBar, add_json_flag, weights_out


def add_parsers(sub) -> None:
    """Add the ``pixel-encoder`` and ``score`` sub-commands to the ``train`` sub-parsers."""
    q = sub.add_parser("pixel-encoder",
                       help="the 'lseg' pixel encoder, against MiniLM text embeddings of labels",
                       description="Train the 'lseg' pixel encoder on generated datasets with "
                                   "LSeg's per-pixel softmax over label text embeddings; score it "
                                   "on the held-out split. The .json records the training "
                                   "frames' median focal length (focal_px): the 'lseg' "
                                   "extractor resizes every frame to it before the network.")
    q.add_argument("datasets", nargs="+", metavar="DATASET",
                   help="dataset folders written by 'clr3d dataset'")
    q.add_argument("--out", default="lseg_pixel_encoder.pt",
                   help="weights file (.pt); its config goes to the .json beside it "
                        "(default: %(default)s)")
    q.add_argument("--extra", action="append", default=[], metavar="DATASET",
                   help="a further dataset folder trained on in full (all its splits; its scenes "
                        "must not be held-out scenes of DATASET); repeatable")
    q.add_argument("--iterations", type=int, default=1500, help="optimiser steps")
    q.add_argument("--batch-size", type=int, default=6, help="crops per step")
    q.add_argument("--crop", type=int, default=112, help="side of a training crop in pixels")
    q.add_argument("--lr", type=float, default=5e-3, help="peak learning rate")
    q.add_argument("--warmup", type=int, default=20, help="linear warm-up steps")
    q.add_argument("--weight-decay", type=float, default=1e-4, help="AdamW weight decay")
    q.add_argument("--object-crops", type=float, default=0.5,
                   help="fraction of crops centred on a pixel of a uniformly drawn label "
                        "(class-balanced sampling)")
    q.add_argument("--loss-stride", type=int, default=2,
                   help="take the loss on every n-th label pixel (1: all)")
    q.add_argument("--widths", default="16,32,64,128,160",
                   help="channels of the five encoder stages (default: %(default)s)")
    q.add_argument("--blocks", default="0,1,1,1,1",
                   help="residual blocks of each stage (default: %(default)s)")
    q.add_argument("--dilations", default="1,1,1,1,1",
                   help="dilation of every second residual block of each stage "
                        "(default: %(default)s)")
    q.add_argument("--decoder-width", type=int, default=64,
                   help="channels of the decoder (default: %(default)s)")
    q.add_argument("--seed", type=int, default=0, help="seed")
    q.add_argument("--max-minutes", type=float, default=0.0,
                   help="stop early after this many minutes (0: no limit)")
    q.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: default)")
    q.add_argument("--eval-split", default="test",
                   help="held-out split scored after training ('' to skip)")
    q.add_argument("--eval-every", type=int, default=4,
                   help="score every n-th frame of the held-out scenes")
    q.add_argument("--init", default="", metavar="WEIGHTS",
                   help="continue training from these .pt weights")
    q.add_argument("--force", action="store_true", help="replace existing weights")
    add_json_flag(q)  # the flag main adds to 'train' itself is not seen after WHAT
    q.set_defaults(_train=_run_pixel_encoder)

    s = sub.add_parser("score", help="2D mIoU, pixel accuracy and synonym top-1 of pixel-encoder "
                                     "weights on a dataset split",
                       description="Score pixel-encoder weights on generated datasets: 2D mIoU, "
                                   "pixel accuracy, per-category IoU and a synonym test.")
    s.add_argument("datasets", nargs="+", metavar="DATASET",
                   help="dataset folders written by 'clr3d dataset'")
    s.add_argument("--weights", default=None,
                   help="the .pt weights (default: the shipped "
                        "assets/models/lseg_pixel_encoder.pt)")
    s.add_argument("--split", default="test", help="split to score (default: %(default)s)")
    s.add_argument("--every", type=int, default=1, help="score every n-th frame")
    add_json_flag(s)
    s.set_defaults(_train=_run_score)


def _run_score(args: argparse.Namespace) -> dict[str, Any]:
    from ..features.lseg_train import score_pixel_encoder

    if args.every < 1:
        from ..errors import InputError

        raise InputError(f"--every must be at least 1, got {args.every}")
    return {"what": "score", **score_pixel_encoder(args.datasets, args.weights, args.split,
                                                    args.every)}


def _ints(text: str, flag: str) -> tuple[int, ...]:
    """'16,32,64' -> (16, 32, 64); InputError naming ``flag`` otherwise."""
    from ..errors import InputError

    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"{flag} takes comma-separated integers, got {text!r}") from None


def _run_pixel_encoder(args: argparse.Namespace) -> dict[str, Any]:
    from ..features.lseg import PixelEncoderConfig
    from ..features.lseg_train import TrainConfig, train_pixel_encoder

    out = weights_out(args)
    model = PixelEncoderConfig(widths=_ints(args.widths, "--widths"),
                               blocks=_ints(args.blocks, "--blocks"),
                               dilations=_ints(args.dilations, "--dilations"),
                               decoder_width=args.decoder_width)
    cfg = TrainConfig(model=model, iterations=args.iterations, batch_size=args.batch_size,
                      crop=args.crop, lr=args.lr, warmup=args.warmup,
                      weight_decay=args.weight_decay, object_crops=args.object_crops,
                      loss_stride=args.loss_stride, seed=args.seed, max_minutes=args.max_minutes,
                      threads=args.threads, eval_split=args.eval_split,
                      eval_every=args.eval_every, init_weights=args.init,
                      extra_datasets=tuple(args.extra))
    with ProgressBar("training") as bar:
        result = train_pixel_encoder(args.datasets, cfg, progress=bar)
    weights, meta = result.encoder.save(out, overwrite=args.force)
    return {"what": "pixel-encoder", "weights": str(weights), "config": str(meta),
            "size_mb": round(weights.stat().st_size / 1e6, 2), **result.figures}


def _describe(r: dict[str, Any]) -> str:
    if r.get("what") == "score":
        per = ", ".join(f"{k} {v:.2f}" for k, v in sorted(r["per_category"].items(),
                                                         key=lambda kv: -kv[1]))
        wrong = [f"{x['synonym']}->{x['best']}" for x in r["synonyms"] if not x["top1"]]
        return (f"{r['split']} split, {r['frames']} frames: mIoU {r['miou']:.3f}, pixel accuracy "
                f"{r['pixel_accuracy']:.3f}\nsynonym top-1 {r['synonym_top1']:.2f} over "
                f"{r['synonym_pairs']} pairs (label itself top-1: {r['label_top1']:.2f}; synonym "
                f"top-1 where it is: {r['synonym_top1_where_label_top1']:.2f})"
                + (f" (missed: {', '.join(wrong)})" if wrong else "")
                + f"\nper category: {per}")
    lines = [f"trained {r['iterations']} steps on {r['train_frames']} frames of "
             f"{r['train_scenes']} scenes in {r['train_seconds']:.0f} s "
             f"(final loss {r['final_loss']:.3f})"]
    ev = r.get("eval")
    if ev:
        lines.append(f"held-out {ev['split']}: mIoU {ev['miou']:.3f}, pixel accuracy "
                     f"{ev['pixel_accuracy']:.3f} on {ev['frames']} frames")
    lines.append(f"  -> {r['weights']} ({r['size_mb']} MB) + {r['config']}")
    return "\n".join(lines)


DESCRIBERS = {"pixel-encoder": _describe, "score": _describe}
