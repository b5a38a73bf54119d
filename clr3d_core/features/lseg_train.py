"""Training the ``lseg`` pixel encoder with LSeg's objective on generated scenes.

For a batch of augmented crops, the encoder gives unit embeddings ``e_p`` per pixel (stride 4);
the frozen, unit MiniLM embeddings ``t_k`` of the training vocabulary are the classifier. The
loss is the per-pixel cross-entropy of ``softmax_k(e_p . t_k / T)`` against the pixel's label
(from the semantic masks through ``semantic.json``), with the stride-4 logits upsampled
bilinearly to the crop. Classes are weighted by inverse square-root pixel frequency (clipped), so
that walls and floors do not drown cups and books. Because the classifier is the text embedding,
a word never seen in training (a synonym) is scored the same way and lands near its meaning.

Augmentation per crop: a random crop of 55-100 % of the shorter side resized to ``crop`` pixels,
a horizontal flip with probability 1/2, and colour jitter (brightness, contrast, saturation and a
per-channel gain).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..jobs import CancelToken, Progress, check, report
from .labelled_frames import IGNORE, LabelledFrame, dataset_frames, vocabulary_of
from .lseg import PixelEncoder, PixelEncoderConfig, load_pixel_encoder
from .segmentation_scores import SegmentationScores, score_and_pool, score_frames

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainConfig:
    """How ``clr3d train pixel-encoder`` trains."""

    iterations: int = field(default=1500, metadata={"help": "optimiser steps"})
    batch_size: int = field(default=8, metadata={"help": "crops per step"})
    crop: int = field(default=112, metadata={"help": "side of a training crop in pixels"})
    lr: float = field(default=3e-3, metadata={"help": "peak AdamW learning rate (cosine decay)"})
    weight_decay: float = field(default=1e-4, metadata={"help": "AdamW weight decay"})
    warmup: int = field(default=50, metadata={"help": "linear warm-up steps"})
    seed: int = field(default=0, metadata={"help": "seed of the initialisation and the batches"})
    max_minutes: float = field(default=0.0, metadata={
        "help": "stop early after this many minutes of training (0: no limit)"})
    threads: int = field(default=0, metadata={"help": "torch CPU threads (0: torch's default)"})
    train_splits: tuple[str, ...] = field(default=("train",), metadata={
        "help": "dataset splits trained on"})
    eval_split: str = field(default="test", metadata={
        "help": "held-out split scored after training ('' to skip)"})
    eval_every: int = field(default=4, metadata={
        "help": "score every n-th frame of the held-out scenes"})
    model: PixelEncoderConfig = field(default_factory=PixelEncoderConfig, metadata={
        "help": "network shape and softmax temperature (ignored with init_weights)"})
    init_weights: str = field(default="", metadata={
        "help": "continue from these .pt weights (and their network shape) instead of a "
                "random initialisation ('' for none)"})

    def __post_init__(self) -> None:
        for name in ("iterations", "batch_size", "crop", "eval_every"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.crop < 32:
            raise InputError(f"crop must be at least 32 pixels, got {self.crop}")
        if not self.lr > 0 or self.max_minutes < 0:
            raise InputError("lr must be positive and max_minutes non-negative")


@dataclass
class TrainResult:
    """A trained encoder and the figures of its run (``figures`` is JSON-serialisable)."""

    encoder: PixelEncoder
    figures: dict
    scores: SegmentationScores | None = None


# ---------------------------------------------------------------------------------------------
# batches


def class_weights(frames: Sequence[LabelledFrame], vocabulary: Sequence[str],
                  clip: tuple[float, float] = (0.2, 5.0)) -> np.ndarray:
    """(K,) float32 inverse square-root pixel-frequency weights, mean 1 over present labels."""
    counts = np.zeros(len(vocabulary), np.float64)
    for f in frames:
        idx = f.label_index(vocabulary)
        counts += np.bincount(idx[idx != IGNORE], minlength=len(vocabulary))
    present = counts > 0
    w = np.ones(len(vocabulary))
    w[present] = 1.0 / np.sqrt(counts[present] / counts[present].sum())
    w[present] /= np.median(w[present])
    return np.clip(w, *clip).astype(np.float32)


def augmented_batch(frames: Sequence[LabelledFrame], targets: Sequence[np.ndarray],
                    rng: np.random.Generator, batch: int, crop: int):
    """A batch of augmented crops.

    Returns rgb (B, 3, crop, crop) float32 tensor in [0, 1] and labels (B, crop, crop) int64
    tensor (IGNORE where unlabelled).
    """
    import torch
    from torch.nn import functional as F

    rgbs, labs = [], []
    for i in rng.integers(0, len(frames), batch):
        img, lab = frames[i].image, targets[i]
        h, w = lab.shape
        side = max(8, int(min(h, w) * rng.uniform(0.55, 1.0)))
        y0, x0 = rng.integers(0, h - side + 1), rng.integers(0, w - side + 1)
        x = torch.from_numpy(np.ascontiguousarray(img[y0:y0 + side, x0:x0 + side]))
        x = x.permute(2, 0, 1)[None].float() / 255.0
        y = torch.from_numpy(np.ascontiguousarray(lab[y0:y0 + side, x0:x0 + side]))[None, None]
        x = F.interpolate(x, size=(crop, crop), mode="bilinear", align_corners=False)
        y = F.interpolate(y.float(), size=(crop, crop), mode="nearest").long()
        if rng.random() < 0.5:
            x, y = x.flip(-1), y.flip(-1)
        rgbs.append(x[0])
        labs.append(y[0, 0])
    x = torch.stack(rgbs)
    b = x.shape[0]
    grey = x.mean(1, keepdim=True)
    sat = torch.from_numpy(rng.uniform(0.6, 1.4, (b, 1, 1, 1)).astype(np.float32))
    x = grey + (x - grey) * sat
    mean = x.mean((1, 2, 3), keepdim=True)
    con = torch.from_numpy(rng.uniform(0.7, 1.3, (b, 1, 1, 1)).astype(np.float32))
    bri = torch.from_numpy(rng.uniform(0.75, 1.25, (b, 1, 1, 1)).astype(np.float32))
    gain = torch.from_numpy(rng.uniform(0.92, 1.08, (b, 3, 1, 1)).astype(np.float32))
    x = (((x - mean) * con + mean) * bri * gain).clamp(0.0, 1.0)
    return x, torch.stack(labs)


def lseg_loss(embeddings, text, labels, temperature: float, weights=None):
    """LSeg's per-pixel softmax cross-entropy.

    embeddings : (B, D, h, w) unit pixel embeddings (stride s of the labels).
    text : (K, D) unit text embeddings.
    labels : (B, H, W) int64 label indices, IGNORE where unlabelled.
    Returns the mean loss (a scalar tensor) and the pixel accuracy of the batch (float).
    """
    import torch
    from torch.nn import functional as F

    logits = torch.einsum("bdhw,kd->bkhw", embeddings, text) / temperature
    logits = F.interpolate(logits, size=labels.shape[-2:], mode="bilinear", align_corners=False)
    loss = F.cross_entropy(logits, labels, weight=weights, ignore_index=IGNORE)
    with torch.no_grad():
        keep = labels != IGNORE
        acc = float((logits.argmax(1)[keep] == labels[keep]).float().mean()) if keep.any() else 0.0
    return loss, acc


# ---------------------------------------------------------------------------------------------
# training


def train_pixel_encoder(datasets: Sequence[str | Path], cfg: TrainConfig | None = None,
                        text_encoder=None, progress: Progress | None = None,
                        cancel: CancelToken | None = None) -> TrainResult:
    """Train a :class:`PixelEncoder` on the ``cfg.train_splits`` of dataset folders.

    Parameters
    ----------
    datasets : folders written by ``clr3d dataset`` (scenes with semantic images).
    cfg : the training configuration.
    text_encoder : something with ``encode(words) -> (n, 384)``; the default MiniLM if None.
    progress, cancel : see :mod:`clr3d_core.jobs`.

    Returns
    -------
    TrainResult with the encoder (in eval mode), its run's figures and, when ``cfg.eval_split``
    is set, its 2D scores on that held-out split.
    """
    import torch

    cfg = cfg or TrainConfig()
    if not datasets:
        raise InputError("give at least one dataset folder to train on")
    if text_encoder is None:
        from .text import default_text_encoder

        text_encoder = default_text_encoder()
    if cfg.threads:
        torch.set_num_threads(int(cfg.threads))
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    t_load = time.perf_counter()
    frames = dataset_frames(datasets, cfg.train_splits)
    if not frames:
        raise InputError(f"the datasets hold no frames in split(s) {'/'.join(cfg.train_splits)}",
                         datasets[0])
    vocab = vocabulary_of(frames)
    if len(vocab) < 2:
        raise InputError(f"training needs at least two labels, found {list(vocab)}", datasets[0])
    targets = [f.label_index(vocab) for f in frames]
    text = torch.from_numpy(np.asarray(text_encoder.encode(list(vocab)), np.float32))
    weights = torch.from_numpy(class_weights(frames, vocab))
    log.info("training on %d frames, %d labels (%.1f s to load)", len(frames), len(vocab),
             time.perf_counter() - t_load)

    if cfg.init_weights:
        enc = load_pixel_encoder(cfg.init_weights)
        enc.vocabulary, enc.meta = vocab, {"init_training": enc.meta.get("training")}
    else:
        enc = PixelEncoder(cfg.model, vocab)
    if text.shape[1] != enc.cfg.dim:
        raise InputError(f"text embeddings are {text.shape[1]}-d, the model {enc.cfg.dim}-d")
    net = enc.module
    net.train()
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)

    def lr_at(it: int, elapsed: float) -> float:
        # Cosine decay over the run; with a time limit the run's end is whichever comes first,
        # so a run stopped by the clock still ends at a low learning rate.
        if it < cfg.warmup:
            return cfg.lr * (it + 1) / cfg.warmup
        frac = (it - cfg.warmup) / max(cfg.iterations - cfg.warmup, 1)
        if cfg.max_minutes:
            frac = max(frac, elapsed / (cfg.max_minutes * 60))
        return cfg.lr * (0.02 + 0.98 * 0.5 * (1 + np.cos(np.pi * min(frac, 1.0))))

    t0 = time.perf_counter()
    losses, accs = [], []
    done = 0
    for it in range(cfg.iterations):
        check(cancel)
        for g in opt.param_groups:
            g["lr"] = lr_at(it, time.perf_counter() - t0)
        x, y = augmented_batch(frames, targets, rng, cfg.batch_size, cfg.crop)
        loss, acc = lseg_loss(net(x), text, y, enc.cfg.temperature, weights)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
        accs.append(acc)
        done = it + 1
        if done % 10 == 0 or done == cfg.iterations:
            report(progress, done, cfg.iterations,
                   f"loss {np.mean(losses[-10:]):.3f} acc {np.mean(accs[-10:]):.2f}")
        if cfg.max_minutes and time.perf_counter() - t0 > cfg.max_minutes * 60:
            log.warning("stopping after %d of %d steps: --max-minutes %.1f reached", done,
                        cfg.iterations, cfg.max_minutes)
            break
    train_s = time.perf_counter() - t0
    net.eval()
    figures = {
        "datasets": [str(Path(d)) for d in datasets],
        "train_splits": list(cfg.train_splits),
        "train_frames": len(frames),
        "train_scenes": len({f.scene_id for f in frames}),
        "image_size": list(frames[0].image.shape[1::-1]),
        "iterations": done,
        "batch_size": cfg.batch_size,
        "crop": cfg.crop,
        "lr": cfg.lr,
        "seed": cfg.seed,
        "torch_threads": torch.get_num_threads(),
        "train_seconds": round(train_s, 1),
        "final_loss": round(float(np.mean(losses[-20:])), 4),
        "final_batch_accuracy": round(float(np.mean(accs[-20:])), 4),
        "parameters": enc.n_parameters,
        "init_weights": cfg.init_weights or None,
    }
    scores = None
    if cfg.eval_split:
        held = dataset_frames(datasets, (cfg.eval_split,), every=cfg.eval_every)
        if held:
            scores = evaluate_pixel_encoder(enc, held, text_encoder)
            figures["eval"] = {"split": cfg.eval_split, "every": cfg.eval_every,
                               **scores.to_dict()}
            log.info("held-out %s: mIoU %.3f, pixel accuracy %.3f on %d frames",
                     cfg.eval_split, scores.miou, scores.pixel_accuracy, scores.frames)
    enc.meta.update({"training": figures})
    return TrainResult(enc, figures, scores)


def evaluate_pixel_encoder(encoder: PixelEncoder, frames: Sequence[LabelledFrame],
                           text_encoder=None,
                           vocabulary: Sequence[str] | None = None) -> SegmentationScores:
    """2D mIoU / pixel accuracy of ``encoder`` on labelled frames.

    vocabulary : labels to choose among; by default the encoder's training vocabulary plus every
        label the frames carry (so a label never trained on still competes through its text).
    """
    if text_encoder is None:
        from .text import default_text_encoder

        text_encoder = default_text_encoder()
    vocab = tuple(vocabulary) if vocabulary is not None else \
        tuple(sorted(set(encoder.vocabulary) | set(vocabulary_of(frames))))
    text = np.asarray(text_encoder.encode(list(vocab)), np.float32)
    return score_frames(encoder.embed, text, vocab, frames)


def score_pixel_encoder(datasets: Sequence[str | Path], weights: str | Path | None = None,
                        split: str = "test", every: int = 1, text_encoder=None) -> dict:
    """2D scores of weights on a dataset split, and a synonym test.

    Segments every ``every``-th frame of the split's scenes against the encoder's vocabulary plus
    the labels present, and, for each (label, synonym) pair of :mod:`.synonyms` whose label
    occurs, checks that the label's mean pixel embedding scores highest against the synonym when
    the synonym replaces the label in the vocabulary.

    Returns ``{"miou", "pixel_accuracy", "per_category", "frames", "synonym_top1",
    "synonym_pairs", "synonyms": [...], "weights", "split"}``.
    """
    from .synonyms import synonym_top1

    if text_encoder is None:
        from .text import default_text_encoder

        text_encoder = default_text_encoder()
    enc = load_pixel_encoder(weights)
    frames = dataset_frames(datasets, (split,), every=every)
    if not frames:
        raise InputError(f"no frames in split {split!r}", datasets[0] if datasets else None)
    vocab = tuple(sorted(set(enc.vocabulary) | set(vocabulary_of(frames))))
    text = np.asarray(text_encoder.encode(list(vocab)), np.float32)
    scores, pooled = score_and_pool(enc.embed, text, vocab, frames)
    syn = synonym_top1(pooled, vocab, text_encoder.encode)
    return {**scores.to_dict(), "synonym_top1": syn["top1"], "synonym_pairs": syn["pairs"],
            "label_top1": syn["label_top1"],
            "synonym_top1_where_label_top1": syn["top1_where_label_top1"],
            "synonyms": syn["results"], "split": split, "every": every,
            "weights": str(weights) if weights else "shipped"}
