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
per-channel gain). With ``object_crops`` > 0 that fraction of the crops is *label-centred*
(class-balanced sampling: a uniformly drawn label, a frame that holds it, a crop around one of
its pixels), since wall, ceiling and floor are 84 % of all training pixels.

More scenes are the first lever against overfitting: ``extra_datasets`` (``--extra``) are
trained on in full (every split), and are refused when one of their scenes is a held-out scene
of the main datasets.

Speed (one CPU thread): the logits come from :meth:`Net.logits` (the 384-d head folded into the
K text embeddings, ~25 % of a step saved) and ``loss_stride`` 2 scores every second label pixel
(the full-resolution upsampling and softmax were a third of a step). Decoded frames are held in
memory for the whole run; a batch of 8 crops takes ~10 ms to cut. Where the rest goes, at
180 px crops with two threads (``torch.profiler``, 15 steps of 6 crops, twenty-second session):
convolution backward 33 %, forward 15 %, batch norm 8 %, bilinear upsampling 6 %, AdamW 7 %;
cutting the batch is ~8 % of a 112 px step. Flushing denormals (``torch.set_flush_denormal``)
changes nothing, for fresh or for fully trained weights (1 thread, 112 px, interleaved: 132 /
128 ms and 128 / 130 ms a step off / on): the slow-downs seen during runs are the host's.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..options import option
from ..jobs import CancelToken, Progress, check, report
from ..datagen.dataset import read_splits, refuse_held_out
from .labelled_frames import IGNORE, LabelledFrame, dataset_frames, vocabulary_of
from .lseg import PixelEncoder, PixelEncoderConfig, load_pixel_encoder
from .segmentation_scores import SegmentationScores, score_and_pool, score_frames

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainConfig:
    """How ``clr3d train pixel-encoder`` trains."""

    iterations: int = option(1500, "optimiser steps")
    batch_size: int = option(6, "crops per step")
    crop: int = option(112, "side of a training crop in pixels")
    lr: float = option(5e-3, "peak AdamW learning rate (cosine decay)")
    weight_decay: float = option(1e-4, "AdamW weight decay")
    warmup: int = option(20, "linear warm-up steps")
    loss_stride: int = option(2, "take the loss on every n-th label pixel (1: all; 2 is "
                                 "~25 % faster per step)")
    object_crops: float = option(0.5, "fraction of crops centred on a pixel of a uniformly "
                                      "drawn label (class-balanced sampling; the rest are "
                                      "uniform crops)")
    seed: int = option(0, "seed of the initialisation and the batches")
    max_minutes: float = option(0.0, "stop early after this many minutes of training "
                                     "(0: no limit)")
    threads: int = option(0, "torch CPU threads (0: torch's default)")
    train_splits: tuple[str, ...] = option(("train",), "dataset splits trained on")
    extra_datasets: tuple[str, ...] = option((), "further dataset folders trained on in full "
                                                 "(every split); none of their scenes may be "
                                                 "a held-out scene of the main datasets")
    eval_split: str = option("test", "held-out split scored after training ('' to skip)")
    eval_every: int = option(4, "score every n-th frame of the held-out scenes")
    model: PixelEncoderConfig = field(default_factory=PixelEncoderConfig, metadata={
        "help": "network shape and softmax temperature (ignored with init_weights)"})
    init_weights: str = option("", "continue from these .pt weights (and their network shape) "
                                   "instead of a random initialisation ('' for none)")

    def __post_init__(self) -> None:
        for name in ("iterations", "batch_size", "crop", "eval_every", "loss_stride"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.crop < 32:
            raise InputError(f"crop must be at least 32 pixels, got {self.crop}")
        if not 0.0 <= self.object_crops <= 1.0:
            raise InputError(f"object_crops must be in [0, 1], got {self.object_crops}")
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


def all_splits(dataset: str | Path) -> tuple[str, ...]:
    """Every split name of a dataset folder's ``splits.json``; InputError naming the file when it
    is missing or malformed."""
    return tuple(read_splits(dataset))


def extra_frames(extra: Sequence[str | Path], datasets: Sequence[str | Path],
                 held_split: str) -> list[LabelledFrame]:
    """Frames of every split of the ``extra`` dataset folders.

    Raises InputError naming the extra dataset when one of its scene ids is a scene of
    ``held_split`` of ``datasets`` (training on a held-out scene would void its scores).
    """
    if held_split:
        refuse_held_out(extra, datasets, held_split, "a main dataset",
                        "use another seed for the extra dataset")
    out: list[LabelledFrame] = []
    for ds in extra:
        out += dataset_frames([ds], all_splits(ds))
    return out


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


def frames_by_label(targets: Sequence[np.ndarray], n_labels: int) -> list[np.ndarray]:
    """For each label index 0..n_labels-1, the (m,) int64 indices of the frames whose targets
    (each (H, W) int64 label indices) hold at least one pixel of it."""
    holders: list[list[int]] = [[] for _ in range(n_labels)]
    for i, t in enumerate(targets):
        for k in np.unique(t):
            if k != IGNORE:
                holders[int(k)].append(i)
    return [np.asarray(h, np.int64) for h in holders]


def _crop_origin(rng: np.random.Generator, lab: np.ndarray, side: int, label: int | None
                 ) -> tuple[int, int]:
    """Top-left (y0, x0) of a ``side`` square in ``lab`` (H, W): uniform, or placed so that a
    random pixel of ``label`` falls at a uniform position inside the square."""
    h, w = lab.shape
    if label is None:
        return int(rng.integers(0, h - side + 1)), int(rng.integers(0, w - side + 1))
    pix = np.flatnonzero(lab.reshape(-1) == label)
    py, px = divmod(int(pix[rng.integers(len(pix))]), w)
    y0 = int(np.clip(py - rng.integers(0, side), 0, h - side))
    x0 = int(np.clip(px - rng.integers(0, side), 0, w - side))
    return y0, x0


def augmented_batch(frames: Sequence[LabelledFrame], targets: Sequence[np.ndarray],
                    rng: np.random.Generator, batch: int, crop: int, object_crops: float = 0.0,
                    holders: Sequence[np.ndarray] | None = None):
    """A batch of augmented crops.

    object_crops : fraction of the crops that are *label-centred*: a label drawn uniformly
        among those some frame holds, a frame holding it, and a crop around one of its pixels
        (so that a cup is seen as often as a wall); the others are uniform crops of uniform
        frames.
    holders : :func:`frames_by_label` of ``targets`` (computed here when None and needed).
    Returns rgb (B, 3, crop, crop) float32 tensor in [0, 1] and labels (B, crop, crop) int64
    tensor (IGNORE where unlabelled).
    """
    import torch
    from torch.nn import functional as F

    if object_crops > 0 and holders is None:
        holders = frames_by_label(targets, int(max(t.max(initial=0) for t in targets)) + 1)
    held = [k for k, h in enumerate(holders or ()) if len(h)]
    rgbs, labs = [], []
    for _ in range(batch):
        label = None
        if held and rng.random() < object_crops:
            label = held[int(rng.integers(len(held)))]
            i = int(holders[label][rng.integers(len(holders[label]))])
        else:
            i = int(rng.integers(0, len(frames)))
        img, lab = frames[i].image, targets[i]
        h, w = lab.shape
        side = max(8, int(min(h, w) * rng.uniform(0.55, 1.0)))
        y0, x0 = _crop_origin(rng, lab, side, label)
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

    return pixel_loss(torch.einsum("bdhw,kd->bkhw", embeddings, text) / temperature, labels,
                      weights)


def pixel_loss(logits, labels, weights=None, stride: int = 1):
    """Weighted cross-entropy of (B, K, h, w) logits against (B, H, W) int64 labels (IGNORE where
    unlabelled); returns (loss, pixel accuracy).

    stride : the loss is taken on every ``stride``-th label pixel (rows and columns from
        ``(stride - 1) // 2``), the logits upsampled bilinearly to that grid; 1 scores every
        pixel. Upsampling and the softmax over K labels at full resolution cost about a third of
        a training step; stride 2 makes that a quarter.
    """
    import torch
    from torch.nn import functional as F

    if stride > 1:
        o = (stride - 1) // 2
        labels = labels[:, o::stride, o::stride]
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
    if cfg.extra_datasets:
        frames += extra_frames(cfg.extra_datasets, datasets, cfg.eval_split)
    if not frames:
        raise InputError(f"the datasets hold no frames in split(s) {'/'.join(cfg.train_splits)}",
                         datasets[0])
    vocab = vocabulary_of(frames)
    if len(vocab) < 2:
        raise InputError(f"training needs at least two labels, found {list(vocab)}", datasets[0])
    targets = [f.label_index(vocab) for f in frames]
    text = torch.from_numpy(np.asarray(text_encoder.encode(list(vocab)), np.float32))
    weights = torch.from_numpy(class_weights(frames, vocab))
    holders = frames_by_label(targets, len(vocab)) if cfg.object_crops > 0 else None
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
        x, y = augmented_batch(frames, targets, rng, cfg.batch_size, cfg.crop,
                               cfg.object_crops, holders)
        loss, acc = pixel_loss(net.logits(x, text, enc.cfg.temperature), y, weights,
                               cfg.loss_stride)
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
    enc.meta["focal_px"] = training_focal(frames)
    figures = {
        "datasets": [str(Path(d)) for d in datasets],
        "train_splits": list(cfg.train_splits),
        "extra_datasets": [str(Path(d)) for d in cfg.extra_datasets],
        "train_frames": len(frames),
        "train_scenes": len({f.scene_id for f in frames}),
        "image_size": list(frames[0].image.shape[1::-1]),
        "iterations": done,
        "batch_size": cfg.batch_size,
        "crop": cfg.crop,
        "lr": cfg.lr,
        "warmup": cfg.warmup,
        "weight_decay": cfg.weight_decay,
        "object_crops": cfg.object_crops,
        "loss_stride": cfg.loss_stride,
        "steps_per_second": round(done / max(train_s, 1e-9), 3),
        "seed": cfg.seed,
        "torch_threads": torch.get_num_threads(),
        "train_seconds": round(train_s, 1),
        "final_loss": round(float(np.mean(losses[-20:])), 4),
        "final_batch_accuracy": round(float(np.mean(accs[-20:])), 4),
        "parameters": enc.n_parameters,
        "model": enc.cfg.to_dict(),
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


def training_focal(frames: Sequence[LabelledFrame]) -> float | None:
    """The focal length (pixels) the weights trained on ``frames`` are recorded with
    (``meta["focal_px"]``, :mod:`.lseg`): the frames' median fx, None when a frame's is unknown.
    """
    focals = [f.focal for f in frames]
    if not focals or any(f is None for f in focals):
        return None
    return float(np.median(np.asarray(focals, np.float64)))


def frame_embedder(encoder: PixelEncoder) -> Callable[[LabelledFrame], np.ndarray]:
    """frame -> (h, w, D) embeddings of its image at the encoder's input scale for its camera
    (:meth:`PixelEncoder.embed`), as the ``lseg`` extractor embeds scene frames."""
    return lambda f: encoder.embed(f.image, focal=f.focal)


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
    return score_frames(frame_embedder(encoder), text, vocab, frames)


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
    scores, pooled = score_and_pool(frame_embedder(enc), text, vocab, frames)
    syn = synonym_top1(pooled, vocab, text_encoder.encode)
    return {**scores.to_dict(), "synonym_top1": syn["top1"], "synonym_pairs": syn["pairs"],
            "label_top1": syn["label_top1"],
            "synonym_top1_where_label_top1": syn["top1_where_label_top1"],
            "synonyms": syn["results"], "split": split, "every": every,
            "weights": str(weights) if weights else "shipped"}
