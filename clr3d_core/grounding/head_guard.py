"""The context head's guard of small objects: a head may not relabel a cup it can see.

The context head (:mod:`clr3d_core.grounding.context_head`) learns from a loss that weights
each superpoint by the square root of its voxel count, so what it learns best is to let a
large neighbour's context decide: on three training rooms of a generated single-room dataset
(``t_sr`` in the README's benchmark datasets) it brought the 3D IoU of cups from 0.17 to 0.0,
of books from 0.43 to 0.27 and of clocks from 0.52 to 0.41 while raising the mean over all
categories from 0.64 to 0.70. A small object is a few superpoints on a large support (a cup on
a table, a book on a shelf), and the head reads it as the support.

The guard undoes exactly that: a superpoint whose *pooled* feature (before the head) scores
highest against a **small** label — one whose usual footprint's long side is at most
:data:`GUARD_SIDE_M` in the size prior (:attr:`~clr3d_core.segment.prior.SizePrior.side`:
cup, vase, bowl, book, clock, plant, lamp, trash can, laptop in the shipped prior) — with a
softmax probability of at least ``min_probability`` keeps its pooled feature when the head's
output would score highest against another label. Everything else takes the head's output.

**Per voxel** (``voxel_labels``, since the twentieth session): a superpoint is pooled over many
voxels, so a book on a shelf whose voxels share a superpoint with the shelf is pooled into the
shelf before the guard sees it. A voxel whose own fused feature (rendering-weighted mean of its
pixels, before pooling) scores highest against one of ``voxel_labels`` with a softmax
probability of at least ``voxel_min_probability`` keeps that feature (as a unit vector) where
its refined feature would score highest against another label. The voxel labels are the guarded
ones that never stand on the floor (:func:`~clr3d_core.datagen.catalog.categories_for`
``"floor"``): what is pooled into its support. A lamp, plant or trash can on the floor is not
pooled into the floor, and the fused voxels of walls and floors are often read as "plant"
(the README of ``assets/models``, context head). Chosen on decision scenes, never a test split:
``clr3d bench ground`` 3D mIoU on the eleven training rooms of the ``t_sr`` benchmark dataset
(``--iterations 200``) 0.703 without it; with every guarded label 0.705, 0.710, 0.708 and 0.704
at 0.3, 0.5, 0.7 and 0.9 (book 0.38 -> 0.47 at 0.5), with the six that never stand on the floor
0.708 at 0.5; then the questions of the decision sets, where the six answer more than all nine
(README of ``assets/models``, context head).

The guard is part of a head's weights metadata (``"guard"`` in its ``.json``: the labels and
the probabilities), so a weights file says how it is applied and cache keys follow it; weights
without the entry are applied unguarded, and an entry without ``voxel_labels`` guards
superpoints only.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

GUARD_SIDE_M = 0.4
"""Largest usual long side (metres) of a footprint whose category the guard protects."""

GUARD_MIN_PROBABILITY = 0.3
"""Default pooled softmax probability of a small label above which the guard keeps it, chosen on
decision scenes, never a test split (``assets/models/README.md``, context head): 0.0, 0.15, 0.3
and 0.6 were compared on grounding and 0.0 and 0.3 on questions; 0.3 was the best of both."""

GUARD_VOXEL_MIN_PROBABILITY = 0.5
"""Default fused softmax probability of a small label above which a voxel keeps it (module
docstring, "Per voxel")."""

GUARD_TEMPERATURE = 0.07
"""Softmax temperature of the guard's probability when a head records none (the context head's
and the pixel encoder's training temperature)."""


@dataclass(frozen=True)
class SmallObjectGuard:
    """Which labels the head may not take from a superpoint (see the module docstring).

    labels : the protected labels (a subset of the head's vocabulary).
    min_probability : pooled softmax probability (over the head's vocabulary at
        ``temperature``) the small label needs for the superpoint to keep it.
    voxel_labels : the labels protected per voxel (empty: voxels are not guarded).
    voxel_min_probability : fused softmax probability one of them needs for a voxel to keep
        its own feature.
    """

    labels: tuple[str, ...]
    min_probability: float = GUARD_MIN_PROBABILITY
    temperature: float = GUARD_TEMPERATURE
    voxel_labels: tuple[str, ...] = ()
    voxel_min_probability: float = GUARD_VOXEL_MIN_PROBABILITY

    def __post_init__(self) -> None:
        for name in ("min_probability", "voxel_min_probability"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise InputError(f"guard {name} must be in [0, 1], got {getattr(self, name)}")
        if not self.temperature > 0:
            raise InputError(f"guard temperature must be positive, got {self.temperature}")

    def to_meta(self) -> dict:
        """The ``"guard"`` entry of a head's weights metadata."""
        meta = {"labels": sorted(self.labels), "min_probability": self.min_probability,
                "temperature": self.temperature}
        if self.voxel_labels:
            meta["voxel_labels"] = sorted(self.voxel_labels)
            meta["voxel_min_probability"] = self.voxel_min_probability
        return meta

    @classmethod
    def from_meta(cls, meta: dict | None) -> "SmallObjectGuard | None":
        """The guard a ``"guard"`` metadata entry describes; None for None."""
        if meta is None:
            return None
        if not isinstance(meta, dict) or not isinstance(meta.get("labels"), list):
            raise InputError(f"a context head's 'guard' entry must be an object with a "
                             f"'labels' list, got {meta!r}")
        voxel_labels = meta.get("voxel_labels", [])
        if not isinstance(voxel_labels, list):
            raise InputError(f"a context head's 'guard' entry must hold 'voxel_labels' as a "
                             f"list, got {voxel_labels!r}")
        return cls(tuple(str(w) for w in meta["labels"]),
                   float(meta.get("min_probability", GUARD_MIN_PROBABILITY)),
                   float(meta.get("temperature", GUARD_TEMPERATURE)),
                   tuple(str(w) for w in voxel_labels),
                   float(meta.get("voxel_min_probability", GUARD_VOXEL_MIN_PROBABILITY)))

    def keep(self, pooled: np.ndarray, refined: np.ndarray, vocabulary: Sequence[str],
             embed: Callable[[Sequence[str]], np.ndarray],
             labels: tuple[str, ...] | None = None,
             min_probability: float | None = None) -> np.ndarray:
        """(S,) bool: the superpoints that keep their pooled feature.

        pooled, refined : (S, D) unit features before and after the head (zero rows: no
        pixel reached the superpoint; never kept). vocabulary : the head's labels, embedded by
        ``embed`` (words -> (K, D) unit text embeddings). labels, min_probability : instead of
        ``self.labels`` and ``self.min_probability`` (:meth:`keep_voxels` passes the voxels'
        own)."""
        labels = self.labels if labels is None else labels
        if min_probability is None:
            min_probability = self.min_probability
        protected = np.array([w in labels for w in vocabulary], bool)
        if not protected.any() or len(pooled) == 0:
            return np.zeros(len(pooled), bool)
        text = np.asarray(embed(list(vocabulary)), np.float32)
        logits = pooled @ text.T / np.float32(self.temperature)
        before = logits.argmax(1)
        top = logits.max(1, keepdims=True)
        probability = 1.0 / np.exp(logits - top).sum(1)
        after = (refined @ text.T).argmax(1)
        seen = np.abs(pooled).sum(1) > 0
        return (seen & protected[before] & (after != before)
                & (probability >= min_probability))

    def keep_voxels(self, fused: np.ndarray, refined: np.ndarray, vocabulary: Sequence[str],
                    embed: Callable[[Sequence[str]], np.ndarray]) -> np.ndarray:
        """(M,) bool: the voxels that keep their own fused feature (module docstring, "Per
        voxel"); none without ``voxel_labels``.

        fused : (M, D) per-voxel fused features (not unit: the softmax is taken as they are);
        refined : (M, D) what the voxels would take otherwise (their superpoint's refined or
        guarded feature)."""
        return self.keep(fused, refined, vocabulary, embed, self.voxel_labels,
                         self.voxel_min_probability)


def guard_from_prior(vocabulary: Sequence[str], side: dict[str, float],
                     side_m: float = GUARD_SIDE_M,
                     min_probability: float = GUARD_MIN_PROBABILITY,
                     temperature: float = GUARD_TEMPERATURE,
                     voxel_min_probability: float = GUARD_VOXEL_MIN_PROBABILITY
                     ) -> SmallObjectGuard:
    """The guard of the labels of ``vocabulary`` whose median long side in ``side`` (label ->
    metres, :attr:`~clr3d_core.segment.prior.SizePrior.side`) is at most ``side_m``, guarded
    per voxel too where the generator never stands them on the floor (module docstring);
    ``temperature``: the head's training softmax temperature."""
    from ..datagen.catalog import categories_for

    labels = tuple(w for w in vocabulary if w in side and side[w] <= side_m)
    floor = set(categories_for("floor"))
    return SmallObjectGuard(labels, min_probability, temperature,
                            tuple(w for w in labels if w not in floor), voxel_min_probability)
