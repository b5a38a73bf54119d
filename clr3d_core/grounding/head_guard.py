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

The guard is part of a head's weights metadata (``"guard"`` in its ``.json``: the labels and
the probability), so a weights file says how it is applied and cache keys follow it; weights
without the entry are applied unguarded.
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

GUARD_TEMPERATURE = 0.07
"""Softmax temperature of the guard's probability when a head records none (the context head's
and the pixel encoder's training temperature)."""


@dataclass(frozen=True)
class SmallObjectGuard:
    """Which labels the head may not take from a superpoint (see the module docstring).

    labels : the protected labels (a subset of the head's vocabulary).
    min_probability : pooled softmax probability (over the head's vocabulary at
        ``temperature``) the small label needs for the superpoint to keep it.
    """

    labels: tuple[str, ...]
    min_probability: float = GUARD_MIN_PROBABILITY
    temperature: float = GUARD_TEMPERATURE

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_probability <= 1.0:
            raise InputError(f"guard min_probability must be in [0, 1], got "
                             f"{self.min_probability}")
        if not self.temperature > 0:
            raise InputError(f"guard temperature must be positive, got {self.temperature}")

    def to_meta(self) -> dict:
        """The ``"guard"`` entry of a head's weights metadata."""
        return {"labels": sorted(self.labels), "min_probability": self.min_probability,
                "temperature": self.temperature}

    @classmethod
    def from_meta(cls, meta: dict | None) -> "SmallObjectGuard | None":
        """The guard a ``"guard"`` metadata entry describes; None for None."""
        if meta is None:
            return None
        if not isinstance(meta, dict) or not isinstance(meta.get("labels"), list):
            raise InputError(f"a context head's 'guard' entry must be an object with a "
                             f"'labels' list, got {meta!r}")
        return cls(tuple(str(w) for w in meta["labels"]),
                   float(meta.get("min_probability", GUARD_MIN_PROBABILITY)),
                   float(meta.get("temperature", GUARD_TEMPERATURE)))

    def keep(self, pooled: np.ndarray, refined: np.ndarray, vocabulary: Sequence[str],
             embed: Callable[[Sequence[str]], np.ndarray]) -> np.ndarray:
        """(S,) bool: the superpoints that keep their pooled feature.

        pooled, refined : (S, D) unit features before and after the head (zero rows: no
        pixel reached the superpoint; never kept). vocabulary : the head's labels, embedded by
        ``embed`` (words -> (K, D) unit text embeddings)."""
        protected = np.array([w in self.labels for w in vocabulary], bool)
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
                & (probability >= self.min_probability))


def guard_from_prior(vocabulary: Sequence[str], side: dict[str, float],
                     side_m: float = GUARD_SIDE_M,
                     min_probability: float = GUARD_MIN_PROBABILITY,
                     temperature: float = GUARD_TEMPERATURE) -> SmallObjectGuard:
    """The guard of the labels of ``vocabulary`` whose median long side in ``side`` (label ->
    metres, :attr:`~clr3d_core.segment.prior.SizePrior.side`) is at most ``side_m``;
    ``temperature``: the head's training softmax temperature."""
    labels = tuple(w for w in vocabulary if w in side and side[w] <= side_m)
    return SmallObjectGuard(labels, min_probability, temperature)
