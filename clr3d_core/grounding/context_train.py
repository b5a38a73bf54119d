"""Training data and training of the 3D context head (:mod:`clr3d_core.grounding.context_head`).

Data: for every training scene, its field (the checkpoint, or fitted with the ``fast`` preset),
``lseg`` features fused into it and pooled over superpoints — exactly what grounding computes
(:func:`~clr3d_core.grounding.scene_features.scene_features`, no head) — and the ground-truth
label of each voxel (the nearest ground-truth surface voxel within 1.5 voxels, as ``clr3d bench
ground`` scores). One ``.npz`` per scene (:class:`SceneSample`) is cached under
``cache_dir/<dataset>/<scene>.npz`` and keyed by the field checkpoint and the encoder's weights,
so reruns of training are cheap.

Label of a superpoint: the majority ground-truth label of its labelled voxels (unlabelled when
none is). Objective (LSeg's): softmax cross-entropy of ``out . t_k / T`` over the frozen MiniLM
text embeddings ``t_k`` of the vocabulary, each superpoint weighted by ``sqrt(voxels)`` times a
class weight (inverse square root of the class's share of that weight, clipped), so walls and
floors do not dominate.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..jobs import CancelToken, Progress, check
from .context_head import (ContextHead, ContextHeadConfig, SuperpointInputs, VoxelContext,
                           superpoint_inputs, voxel_context)
from .head_guard import GUARD_MIN_PROBABILITY, GUARD_SIDE_M, guard_from_prior

log = logging.getLogger(__name__)

SAMPLE_VERSION = 1


@dataclass(frozen=True)
class HeadTrainConfig:
    """How the context head is trained."""

    head: ContextHeadConfig = field(default_factory=ContextHeadConfig, metadata={
        "help": "shape of the head"})
    iterations: int = field(default=1500, metadata={"help": "optimiser steps"})
    scenes_per_step: int = field(default=4, metadata={
        "help": "scenes (whole superpoint graphs) per optimiser step"})
    lr: float = field(default=2e-3, metadata={"help": "peak learning rate (cosine decay)"})
    weight_decay: float = field(default=1e-4, metadata={"help": "AdamW weight decay"})
    temperature: float = field(default=0.07, metadata={
        "help": "softmax temperature T (the grounding classifier's)"})
    feature_dropout: float = field(default=0.1, metadata={
        "help": "probability of zeroing a superpoint's input feature (learn from context)"})
    feature_noise: float = field(default=0.05, metadata={
        "help": "std of Gaussian noise added to the unit input features (then re-normalised)"})
    neighbour_swap: float = field(default=0.25, metadata={
        "help": "probability of replacing a superpoint's input feature by a random graph "
                "neighbour's: the pixel encoder is far more accurate on its own training scenes "
                "than on new ones, where small objects take their support's label"})
    text_mix: float = field(default=0.15, metadata={
        "help": "probability of pulling a superpoint's input feature towards a random label's "
                "text embedding (by a uniform share in [0, 1]), a confusion with any label"})
    class_weight_clip: tuple[float, float] = field(default=(0.2, 5.0), metadata={
        "help": "range of the class weights"})
    val_fraction: float = field(default=0.1, metadata={
        "help": "share of the training scenes held back to report a validation accuracy"})
    val_scenes: tuple[str, ...] = field(default=(), metadata={
        "help": "names of the scenes held back for validation (replaces val_fraction, so that "
                "runs on different sample sets are validated on the same scenes)"})
    seed: int = field(default=0, metadata={"help": "seed"})
    threads: int = field(default=0, metadata={"help": "torch CPU threads (0: default)"})
    field_iterations: int = field(default=100, metadata={
        "help": "field iterations (preset 'fast') for scenes without a field; the same as at "
                "test time"})
    stride: int = field(default=2, metadata={"help": "pixel-feature stride"})
    guard_side: float = field(default=GUARD_SIDE_M, metadata={
        "help": "labels whose usual long side in the size prior is at most this (metres) are "
                "guarded at inference (the small-object guard written into the head's json; 0: no "
                "guard)"})
    guard_probability: float = field(default=GUARD_MIN_PROBABILITY, metadata={
        "help": "pooled softmax probability a guarded label needs to be kept"})

    def __post_init__(self) -> None:
        if self.iterations < 1 or self.scenes_per_step < 1:
            raise InputError("iterations and scenes_per_step must be at least 1")
        if not self.lr > 0 or not self.temperature > 0:
            raise InputError("lr and temperature must be positive")
        if not self.guard_side >= 0:
            raise InputError(f"guard_side must be >= 0, got {self.guard_side}")
        if not 0.0 <= self.guard_probability <= 1.0:
            raise InputError(f"guard_probability must lie in [0, 1], got "
                             f"{self.guard_probability}")
        for name in ("feature_dropout", "val_fraction", "neighbour_swap", "text_mix"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise InputError(f"{name} must lie in [0, 1), got {getattr(self, name)}")


@dataclass(frozen=True)
class SceneSample:
    """One training scene: its :class:`~clr3d_core.grounding.context_head.VoxelContext` and
    ``truth`` (M,) int64 vocabulary index of each voxel's ground-truth label (-1: none)."""

    name: str
    context: VoxelContext
    truth: np.ndarray
    vocabulary: tuple[str, ...]


@dataclass
class HeadTrainResult:
    head: ContextHead
    figures: dict


# ---------------------------------------------------------------------------------------------
# data


def training_scene_dirs(datasets: Sequence[str | Path], held_out: Sequence[str | Path] = (),
                        held_split: str = "test") -> list[Path]:
    """Scene folders of every split of ``datasets``.

    Raises InputError naming the dataset when one of its scenes is a scene of ``held_split`` of a
    ``held_out`` dataset (training on a held-out scene would void its scores).
    """
    from ..datagen.dataset import dataset_scene_dirs, refuse_held_out
    from ..features.lseg_train import all_splits

    refuse_held_out(datasets, held_out, held_split, "a --held-out dataset",
                    "train on other scenes")
    out: list[Path] = []
    for ds in datasets:
        out += dataset_scene_dirs(ds, all_splits(ds))
    if not out:
        raise InputError("no training scenes in the given datasets", Path(datasets[0]))
    return out


def _sample_key(scene) -> dict:
    """What a cached sample was built from: the field checkpoint, the pixel encoder, the fusion
    and the superpoints (the pooled features change with each)."""
    from ..features.extractors import extractor_key
    from ..features.fusion import FusionConfig
    from ..field import checkpoint_path
    from ..field.scene_field import checkpoint_key
    from .superpoints import superpoint_preset

    ckpt = checkpoint_path(scene.root)
    return {**(checkpoint_key(ckpt) if ckpt.is_file() else {}), **extractor_key("lseg"),
            "fusion": FusionConfig().key(), "superpoints": superpoint_preset("lseg").key(),
            "sample_version": SAMPLE_VERSION}


def save_sample(path: Path, sample: SceneSample, key: dict) -> None:
    from ..storage import json_array, write_npz

    c = sample.context
    write_npz(path, meta=json_array({"key": key, "name": sample.name,
                                     "vocabulary": list(sample.vocabulary),
                                     "count": c.count}),
              points=c.points.astype(np.float32), ijk=c.ijk.astype(np.int32),
              segment=c.segment.astype(np.int32), normals=c.normals.astype(np.float16),
              colours=c.colours.astype(np.float16), pooled=c.pooled.astype(np.float32),
              truth=sample.truth.astype(np.int16))


def load_sample(path: Path, key: dict | None = None) -> SceneSample | None:
    """A sample written by :func:`save_sample`, or None when missing, unreadable or (``key``
    given) stale."""
    from ..storage import array_json

    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = array_json(z["meta"])
            if key is not None and meta.get("key") != key:
                return None
            ctx = VoxelContext(z["points"].astype(np.float64), z["ijk"].astype(np.int64),
                               z["segment"].astype(np.int64), int(meta["count"]),
                               z["normals"].astype(np.float64), z["colours"].astype(np.float64),
                               z["pooled"].astype(np.float32))
            return SceneSample(str(meta["name"]), ctx, z["truth"].astype(np.int64),
                               tuple(meta["vocabulary"]))
    except (OSError, ValueError, KeyError) as exc:
        log.warning("ignoring an unreadable context-head sample %s (%s)", path, exc)
        return None


def scene_sample(scene_dir: str | Path, cache_dir: str | Path, cfg: HeadTrainConfig,
                 progress: Progress | None = None,
                 cancel: CancelToken | None = None) -> SceneSample:
    """The :class:`SceneSample` of one scene folder, cached under
    ``cache_dir/<dataset>/<scene>.npz`` (see the module docstring)."""
    from ..eval.ground_bench import _gt_voxel_labels
    from ..features.extractors import get_extractor
    from ..scene import load_scene
    from .concepts import default_vocabulary
    from .scene_features import scene_features

    scene_dir = Path(scene_dir)
    scene = load_scene(scene_dir)
    if scene.ground_truth is None:
        raise InputError("a training scene needs scene.json ground truth", scene_dir)
    path = Path(cache_dir) / scene_dir.parent.parent.name / f"{scene_dir.name}.npz"
    key = _sample_key(scene)
    cached = load_sample(path, key)
    if cached is not None:
        return cached
    ext = get_extractor("lseg", stride=cfg.stride)
    sf = scene_features(scene, ext, "lseg", cfg.stride, iterations=cfg.field_iterations,
                        progress=progress, cancel=cancel, head="none")
    check(cancel)
    vocab = tuple(default_vocabulary())
    ctx = voxel_context(sf.field.cpu(), sf.fused, sf.superpoints)
    truth = _gt_voxel_labels(scene, ctx.points, sf.fused.geometry.voxel_size, list(vocab))
    sample = SceneSample(scene_dir.name, ctx, truth, vocab)
    save_sample(path, sample, _sample_key(scene))
    return sample


def superpoint_labels(segment: np.ndarray, truth: np.ndarray, count: int,
                      n_labels: int) -> np.ndarray:
    """(count,) int64 majority label of each superpoint's labelled voxels (-1 where none).

    segment : (M,) int64; truth : (M,) int64 in ``-1 .. n_labels - 1``."""
    keep = truth >= 0
    votes = np.bincount(segment[keep] * n_labels + truth[keep],
                        minlength=count * n_labels).reshape(count, n_labels)
    out = votes.argmax(1).astype(np.int64)
    out[votes.sum(1) == 0] = -1
    return out


@dataclass(frozen=True)
class _Graph:
    inputs: SuperpointInputs
    labels: np.ndarray   # (S,) int64, -1 unlabelled
    sizes: np.ndarray    # (S,) voxels per superpoint
    voxel_truth: np.ndarray
    segment: np.ndarray


def _graph(sample: SceneSample, vocab: Sequence[str]) -> _Graph:
    remap = np.array([list(vocab).index(v) if v in vocab else -1 for v in sample.vocabulary],
                     np.int64)
    truth = np.where(sample.truth >= 0, remap[np.maximum(sample.truth, 0)], -1)
    c = sample.context
    return _Graph(superpoint_inputs(c), superpoint_labels(c.segment, truth, c.count, len(vocab)),
                  np.bincount(c.segment, minlength=c.count), truth, c.segment)


def class_weights(graphs: Sequence[_Graph], n_labels: int,
                  clip: tuple[float, float]) -> np.ndarray:
    """(K,) float32: inverse square root of each class's share of the ``sqrt(voxels)`` weight
    of the labelled superpoints, median 1 over present classes, clipped to ``clip``."""
    mass = np.zeros(n_labels)
    for g in graphs:
        k = g.labels >= 0
        mass += np.bincount(g.labels[k], weights=np.sqrt(g.sizes[k]), minlength=n_labels)
    w = np.ones(n_labels)
    present = mass > 0
    w[present] = 1.0 / np.sqrt(mass[present] / mass[present].sum())
    w[present] /= np.median(w[present])
    return np.clip(w, *clip).astype(np.float32)


def head_loss(out, text, labels, weights, temperature: float):
    """Weighted softmax cross-entropy of ``out (S, D) . text (K, D) / T`` against ``labels``
    (S,) int64 (-1 ignored) with per-superpoint ``weights`` (S,); returns (loss, accuracy)."""
    import torch
    from torch.nn import functional as F

    keep = labels >= 0
    logits = out[keep] @ text.T / temperature
    ce = F.cross_entropy(logits, labels[keep], reduction="none")
    w = weights[keep]
    loss = (ce * w).sum() / w.sum().clamp(min=1e-12)
    with torch.no_grad():
        acc = float((logits.argmax(1) == labels[keep]).float().mean()) if keep.any() else 0.0
    return loss, acc


def voxel_accuracy(head: ContextHead | None, graphs: Sequence[_Graph], text: np.ndarray
                   ) -> tuple[float, float]:
    """(voxel accuracy, voxel mIoU) of the per-voxel argmax over ``text`` (K, D) on the labelled
    voxels of ``graphs``; ``head`` None scores the pooled features."""
    from ..features.segmentation_scores import confusion, scores_from_confusion

    k = len(text)
    conf = np.zeros((k, k), np.int64)
    for g in graphs:
        f = g.inputs.features if head is None else head.refine(g.inputs)
        pred = (f @ text.T).argmax(1)[g.segment]
        keep = g.voxel_truth >= 0
        conf += confusion(pred[keep], g.voxel_truth[keep], k)
    s = scores_from_confusion(conf, [str(i) for i in range(k)])
    return s.pixel_accuracy, s.miou


def _neighbours(pairs: np.ndarray, s: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR of the superpoint graph: (S + 1,) offsets and the neighbour list."""
    src = np.concatenate([pairs[:, 0], pairs[:, 1]])
    dst = np.concatenate([pairs[:, 1], pairs[:, 0]])
    order = np.argsort(src, kind="stable")
    return np.r_[0, np.cumsum(np.bincount(src, minlength=s))], dst[order]


def corrupt_features(feats: np.ndarray, graph: tuple[np.ndarray, np.ndarray], text: np.ndarray,
                     cfg: HeadTrainConfig, rng: np.random.Generator) -> np.ndarray:
    """(S, D) float32 training-time input features: ``feats`` (S, D) unit with the
    augmentations of ``cfg`` (neighbour swap, text mix, Gaussian noise, dropout), re-normalised;
    ``graph`` from :func:`_neighbours`, ``text`` (K, D) the label embeddings."""
    out = np.array(feats, np.float32)
    s = len(out)
    offsets, nbr = graph
    deg = np.diff(offsets)
    if cfg.neighbour_swap:
        pick = np.flatnonzero((rng.random(s) < cfg.neighbour_swap) & (deg > 0))
        if len(pick):
            out[pick] = feats[nbr[offsets[pick] + (rng.random(len(pick)) * deg[pick])
                                  .astype(np.int64)]]
    if cfg.text_mix:
        pick = np.flatnonzero(rng.random(s) < cfg.text_mix)
        if len(pick):
            share = rng.random((len(pick), 1)).astype(np.float32)
            out[pick] = (1 - share) * out[pick] + share * text[rng.integers(0, len(text),
                                                                           len(pick))]
    if cfg.feature_noise:
        out += cfg.feature_noise * rng.standard_normal(out.shape).astype(np.float32)
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    out = np.where(norm > 0, out / np.maximum(norm, 1e-12), 0.0).astype(np.float32)
    if cfg.feature_dropout:
        out[rng.random(s) < cfg.feature_dropout] = 0.0
    return out


def _named_split(samples: Sequence[SceneSample], names: Sequence[str],
                 order: np.ndarray) -> tuple[np.ndarray, int]:
    """``order`` rearranged so that the samples named ``names`` come first (in that order),
    and their count; InputError naming the missing scenes when a name has no sample or when
    nothing would be left to train on."""
    index = {s.name: i for i, s in enumerate(samples)}
    missing = [n for n in names if n not in index]
    if missing:
        raise InputError(f"validation scenes without a training sample: {missing} (build "
                         f"their samples or name other scenes)")
    val = [index[n] for n in dict.fromkeys(names)]
    if len(val) == len(samples):
        raise InputError("every training scene is a validation scene; name fewer")
    chosen = set(val)
    rest = [i for i in order if i not in chosen]
    return np.array(val + rest, np.int64), len(val)


def train_context_head(samples: Sequence[SceneSample], cfg: HeadTrainConfig | None = None,
                       text: np.ndarray | None = None, progress: Progress | None = None,
                       cancel: CancelToken | None = None) -> HeadTrainResult:
    """Train a :class:`ContextHead` on ``samples`` (see the module docstring). The scenes named
    ``val_scenes``, else a share ``val_fraction`` of them (none when there are fewer than 5),
    are held back and scored before and after (``figures``).

    text : (K, D) unit text embeddings of the samples' vocabulary (None: MiniLM's,
        :func:`~clr3d_core.features.text.encode_texts`).
    """
    import torch

    from ..features.text import encode_texts

    cfg = cfg or HeadTrainConfig()
    if not samples:
        raise InputError("no training scenes for the context head")
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    vocab = tuple(samples[0].vocabulary)
    text_np = np.asarray(encode_texts(list(vocab)) if text is None else text, np.float32)
    if text_np.shape != (len(vocab), cfg.head.feature_dim):
        raise InputError(f"text embeddings of shape {text_np.shape} for {len(vocab)} labels of "
                         f"{cfg.head.feature_dim}-d features")
    graphs = [_graph(s, vocab) for s in samples]
    order = rng.permutation(len(graphs))
    n_val = int(round(cfg.val_fraction * len(graphs))) if len(graphs) >= 5 else 0
    if cfg.val_scenes:
        order, n_val = _named_split(samples, cfg.val_scenes, order)
    val = [graphs[i] for i in order[:n_val]]
    train = [graphs[i] for i in order[n_val:]]
    cw = class_weights(train, len(vocab), cfg.class_weight_clip)
    head = ContextHead(cfg.head)
    net = head.module
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    text = torch.from_numpy(text_np)
    tensors = [(head.tensors(g.inputs), torch.from_numpy(g.labels),
                torch.from_numpy((np.sqrt(g.sizes) * cw[np.maximum(g.labels, 0)])
                                 .astype(np.float32))) for g in train]
    nbrs = [_neighbours(g.inputs.pairs, len(g.labels)) for g in train]
    before = voxel_accuracy(None, val, text_np) if val else None
    t0 = time.perf_counter()
    losses, accs = [], []
    net.train()
    for it in range(cfg.iterations):
        check(cancel)
        lr = cfg.lr * 0.5 * (1 + np.cos(np.pi * it / cfg.iterations))
        for group in opt.param_groups:
            group["lr"] = lr
        opt.zero_grad()
        total, acc_sum = 0.0, 0.0
        for j in rng.choice(len(tensors), min(cfg.scenes_per_step, len(tensors)),
                            replace=False):
            (feats, geo, pairs, heights), labels, weights = tensors[j]
            feats = torch.from_numpy(corrupt_features(train[j].inputs.features, nbrs[j],
                                                      text_np, cfg, rng))
            loss, acc = head_loss(net(feats, geo, pairs, heights), text, labels, weights,
                                  cfg.temperature)
            (loss / cfg.scenes_per_step).backward()
            total += float(loss.detach()) / cfg.scenes_per_step
            acc_sum += acc / cfg.scenes_per_step
        opt.step()
        losses.append(total)
        accs.append(acc_sum)
        if progress is not None:
            progress(it + 1, cfg.iterations, f"loss {total:.3f} acc {acc_sum:.2f}")
    net.eval()
    seconds = time.perf_counter() - t0
    figures = {"train_scenes": len(train), "val_scenes": len(val),
               "train_superpoints": int(sum(len(g.labels) for g in train)),
               "iterations": cfg.iterations, "train_seconds": round(seconds, 1),
               "first_loss": float(np.mean(losses[:10])),
               "final_loss": float(np.mean(losses[-20:])),
               "final_batch_accuracy": float(np.mean(accs[-20:])),
               "class_weights": dict(zip(vocab, map(float, cw)))}
    if val:
        after = voxel_accuracy(head, val, text_np)
        figures["val"] = {"pooled_voxel_accuracy": before[0], "pooled_voxel_miou": before[1],
                          "head_voxel_accuracy": after[0], "head_voxel_miou": after[1],
                          "scenes": [samples[i].name for i in order[:n_val]]}
    head.meta = {"vocabulary": list(vocab), "figures": figures,
                 "train_config": {k: v for k, v in vars(cfg).items() if k != "head"}}
    if cfg.guard_side > 0:
        from ..segment.prior import default_prior

        head.meta["guard"] = guard_from_prior(vocab, default_prior().side, cfg.guard_side,
                                              cfg.guard_probability, cfg.temperature).to_meta()
    return HeadTrainResult(head, figures)


def build_samples(scene_dirs: Sequence[Path], cache_dir: str | Path, cfg: HeadTrainConfig,
                  cached_only: bool = False, progress: Progress | None = None,
                  cancel: CancelToken | None = None) -> list[SceneSample]:
    """The :class:`SceneSample` of every scene folder (:func:`scene_sample`, cached);
    ``cached_only``: only the scenes whose sample is already in ``cache_dir`` and up to date
    (nothing is fitted or fused)."""
    from ..scene import load_scene

    out = []
    for i, d in enumerate(scene_dirs):
        check(cancel)
        d = Path(d)
        if cached_only:
            path = Path(cache_dir) / d.parent.parent.name / f"{d.name}.npz"
            s = load_sample(path, _sample_key(load_scene(d)))
        else:
            s = scene_sample(d, cache_dir, cfg, cancel=cancel)
        if s is not None:
            out.append(s)
        if progress is not None:
            progress(i + 1, len(scene_dirs), d.name)
    return out
