"""Per-voxel concept scores from voxel features and text embeddings; FILTER(concept).

A voxel's feature ``f`` (D,) and a word's text embedding ``t`` (D,) live in one space (the pixel
extractor's, see :mod:`clr3d_core.features.extractors`), so the voxel's score for the word is
``f . t``. A concept is grounded against a vocabulary (the generator's categories, the structure
classes and the concept itself) with LSeg's classifier: the probability of the concept at a voxel
is ``softmax_k(f . t_k / T)`` at the concept, over the concept and its competitors. Vocabulary
labels whose text is nearly the same as the concept's (cosine >= ``same_concept_similarity``)
are the same concept and do not compete with it; so is, for a word outside the vocabulary, the
label whose text is the most similar to it (:func:`nearest_label`: a typed "couch" names the
label "sofa", "dining table" names "table") when that similarity reaches ``name_similarity``
and no word of :data:`~clr3d_core.grounding.foreign.FOREIGN_WORDS` (common nouns for things
outside the vocabulary: "elephant", "car") is as similar to it (``open_set``; "purple
elephant" names nothing, where by similarity alone it named "chair");
the concept's logit is then the higher of its own text's and the named label's. A word never
seen in training is thus grounded through its text embedding alone.

FILTER(concept) returns the voxels where the concept has the highest probability and that
probability is at least ``threshold``.

The labels are the plain argmax of ``f . t_k``; a per-label additive bias was measured and not
kept (twenty-second session, ``lseg`` features with the context head, ``fast``, 3D mIoU as
``clr3d bench ground`` scores it). Biases fitted by coordinate ascent on the eleven ``t_sr``
training rooms raise their 3D mIoU 0.708 -> 0.729 and lower the held-out rooms' (``t_sr`` test
0.669 -> 0.627, the six test rooms of the encoder's data 0.700 -> 0.663; at a quarter of the
fitted size 0.664 and 0.700): they learn those rooms, not the classifier. One shift of the five
structure classes against the rest moves the training rooms by at most 0.002 over -1 to +1
(best +0.5: 0.708 -> 0.708, ``t_sr`` test 0.669 -> 0.669, the six rooms 0.700 -> 0.706), so
there is no calibration to choose there.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

log = logging.getLogger(__name__)

STRUCTURE_LABELS = ("wall", "floor", "ceiling", "door", "window")
# A word outside the vocabulary names its most similar label when their text cosine reaches this.
NAME_SIMILARITY = 0.35


def default_vocabulary() -> tuple[str, ...]:
    """The generator's object categories (sorted) followed by the structure classes."""
    from ..datagen.catalog import CATEGORIES

    return tuple(sorted(CATEGORIES)) + STRUCTURE_LABELS


@dataclass(frozen=True)
class GroundingConfig:
    """How concepts are scored."""

    temperature: float = field(default=0.07, metadata={
        "help": "softmax temperature T of the voxel classifier (the pixel encoder's)"})
    threshold: float = field(default=0.5, metadata={
        "help": "FILTER keeps voxels whose concept probability is at least this"})
    same_concept_similarity: float = field(default=0.8, metadata={
        "help": "vocabulary labels whose text cosine to the concept is at least this are the "
                "same concept (synonyms) and do not compete with it"})
    name_similarity: float = field(default=NAME_SIMILARITY, metadata={
        "help": "a concept outside the vocabulary names its most similar label (which then "
                "does not compete with it) when their text cosine is at least this"})
    open_set: bool = field(default=True, metadata={
        "help": "a concept outside the vocabulary names no label when a word for something "
                "outside it (FOREIGN_WORDS) is at least as similar to it as that label"})

    def __post_init__(self) -> None:
        if not self.temperature > 0:
            raise InputError(f"temperature must be positive, got {self.temperature}")
        if not 0.0 <= self.threshold <= 1.0:
            raise InputError(f"threshold must lie in [0, 1], got {self.threshold}")
        if not -1.0 <= self.same_concept_similarity <= 1.0:
            raise InputError("same_concept_similarity must lie in [-1, 1]")


def nearest_label(word_embedding: np.ndarray, label_embeddings: np.ndarray,
                  min_similarity: float = NAME_SIMILARITY,
                  foreign: np.ndarray | None = None) -> int:
    """Index of the label (rows of ``label_embeddings`` (K, D), unit) whose text is the most
    similar to ``word_embedding`` (D,), or -1 when no cosine reaches ``min_similarity`` or,
    with ``foreign`` (F, D) unit embeddings of words for things outside the vocabulary
    (:func:`~clr3d_core.grounding.foreign.foreign_embeddings`), when one of them is at least
    as similar to the word as that label."""
    if len(label_embeddings) == 0:
        return -1
    word = np.asarray(word_embedding, np.float32)
    sims = np.asarray(label_embeddings, np.float32) @ word
    best = int(np.argmax(sims))
    if sims[best] < min_similarity:
        return -1
    if foreign is not None and len(foreign) and float(np.max(foreign @ word)) >= sims[best]:
        return -1
    return best


@dataclass(frozen=True)
class ConceptScores:
    """One concept grounded in M voxels.

    probability : (M,) float32 softmax probability of the concept at each voxel.
    score : (M,) float32 raw dot product voxel feature . concept text.
    selected : (M,) bool, FILTER's result (argmax is the concept and probability >= threshold).
    competitors : the vocabulary labels it competed with.
    names : the vocabulary label the word is or names ("couch" -> "sofa"); None when it names
        none and is grounded by its own text alone.
    """

    concept: str
    probability: np.ndarray
    score: np.ndarray
    selected: np.ndarray
    threshold: float
    competitors: tuple[str, ...]
    names: str | None = None

    @property
    def count(self) -> int:
        return int(self.selected.sum())


class Grounder:
    """Grounds concepts in a set of voxel features.

    Parameters
    ----------
    features : (M, D) float voxel features (e.g. ``FeatureGrid.features``), unit or zero rows.
    embed : words -> (n, D) unit text embeddings in the features' space (an extractor's
        ``text_embeddings``).
    vocabulary : the competing labels; :func:`default_vocabulary` when None.
    cfg : :class:`GroundingConfig`.

    The vocabulary's logits ``features @ text.T / T`` (M, K) are computed once, so grounding a
    newly typed concept costs one text embedding and one (R, D) x (D,) product, R being the
    number of distinct feature rows (:func:`distinct_rows`): features pooled over superpoints
    (:mod:`.superpoints`) share one row per segment, so R is the number of segments.
    """

    def __init__(self, features: np.ndarray, embed: Callable[[Sequence[str]], np.ndarray],
                 vocabulary: Sequence[str] | None = None,
                 cfg: GroundingConfig | None = None) -> None:
        feats = np.asarray(features, np.float32)
        if feats.ndim != 2:
            raise InputError(f"voxel features must be (M, D), got shape {feats.shape}")
        self.cfg = cfg or GroundingConfig()
        self.features = feats
        self.embed = embed
        self.vocabulary = tuple(vocabulary) if vocabulary is not None else default_vocabulary()
        if len(set(self.vocabulary)) != len(self.vocabulary) or not self.vocabulary:
            raise InputError("the vocabulary must hold distinct labels")
        self.text = np.asarray(embed(list(self.vocabulary)), np.float32)
        if self.text.shape != (len(self.vocabulary), feats.shape[1]):
            raise InputError(f"text embeddings are {self.text.shape}, expected "
                             f"({len(self.vocabulary)}, {feats.shape[1]}): the extractor of the "
                             f"features and of the text must be the same")
        # Voxels that share one feature (pooled over a superpoint) are scored once: ``_rep``
        # (R, D) holds the distinct rows, ``_inverse`` (M,) maps voxels to them (None: R = M).
        self._rep, self._inverse = distinct_rows(feats)
        self._foreign_text: np.ndarray | None = None
        rep = self._rep
        logits = rep @ self.text.T / np.float32(self.cfg.temperature)
        self.logits = logits if self._inverse is None else logits[self._inverse]
        # Per distinct row, exp of the vocabulary logits relative to their maximum and their
        # sum: a concept's rivals are the vocabulary minus a few "same concept" columns, so
        # their softmax mass is the total minus those columns (no (R, K) exp per concept).
        self._logits = logits
        self._argmax = logits.argmax(1)
        self._max = logits.max(1).astype(np.float64) if len(rep) else np.zeros(0)
        self._exp = np.exp(logits - self._max[:, None])
        self._exp_total = self._exp.sum(1)
        self._nonzero = np.abs(rep).sum(1) > 0

    def _per_voxel(self, values: np.ndarray) -> np.ndarray:
        """Rows of the distinct features -> (M, ...) per voxel."""
        return values if self._inverse is None else values[self._inverse]

    def _concept(self, concept: str) -> tuple[str, np.ndarray, np.ndarray, int]:
        """The normalised word, its (D,) text embedding, the (K,) bool "same concept" mask and
        the vocabulary label the word names (-1: none, or the word is a label itself)."""
        from ..features.text import normalise_text

        word = normalise_text(concept)
        t = np.asarray(self.embed([word]), np.float32).reshape(-1)
        same = self.text @ t >= self.cfg.same_concept_similarity
        same |= np.array([v == word for v in self.vocabulary])
        named = -1
        if word not in self.vocabulary:
            named = nearest_label(t, self.text, self.cfg.name_similarity, self._foreign())
            if named >= 0:
                same[named] = True
        return word, t, same, named

    def _foreign(self) -> np.ndarray | None:
        """(F, D) embeddings of the foreign words by ``embed`` (None without ``open_set``),
        encoded on first use."""
        if not self.cfg.open_set:
            return None
        if self._foreign_text is None:
            from .foreign import foreign_embeddings

            self._foreign_text = foreign_embeddings(self.embed)
        return self._foreign_text

    def _own_logits(self, feats: np.ndarray, t: np.ndarray, named: int) -> np.ndarray:
        """(n,) logit of the concept: its own text's, or the named label's when higher (a
        feature trained on "sofa" answers "couch" through the label it names)."""
        own = feats @ t / np.float32(self.cfg.temperature)
        if named >= 0:
            own = np.maximum(own, feats @ self.text[named] / np.float32(self.cfg.temperature))
        return own

    def _probability(self, feats: np.ndarray, rival_logits: np.ndarray, t: np.ndarray,
                     named: int):
        own = self._own_logits(feats, t, named)
        best_rival = rival_logits.max(1) if rival_logits.shape[1] else np.full(len(own), -np.inf)
        top = np.maximum(own, best_rival)
        denom = np.exp(own - top) + np.exp(rival_logits - top[:, None]).sum(1)
        return (np.exp(own - top) / denom).astype(np.float32), own >= best_rival

    def probability(self, concept: str, features: np.ndarray) -> np.ndarray:
        """(n,) float32 probability of ``concept`` for other (n, D) features (e.g. looked up
        for the pixels of a camera)."""
        _, t, same, named = self._concept(concept)
        f = np.asarray(features, np.float32)
        rival = f @ self.text[~same].T / np.float32(self.cfg.temperature)
        return self._probability(f, rival, t, named)[0]

    def ground(self, concept: str) -> ConceptScores:
        """Per-voxel probability of ``concept`` against the vocabulary, and FILTER's voxels."""
        word, t, same, named = self._concept(concept)
        own = self._own_logits(self._rep, t, named).astype(np.float64)
        rival_mass = np.maximum(self._exp_total - self._exp[:, same].sum(1), 0.0)
        rival_max = self._max.copy()
        redo = same[self._argmax]  # rows whose best label is the concept itself: find the rival
        if redo.any():
            sub = self._logits[redo][:, ~same]
            rival_max[redo] = sub.max(1) if sub.shape[1] else -np.inf
        top = np.maximum(own, self._max)
        mine = np.exp(own - top)
        prob = (mine / (mine + rival_mass * np.exp(self._max - top))).astype(np.float32)
        beats = own >= rival_max
        selected = beats & (prob >= self.cfg.threshold) & self._nonzero
        competitors = tuple(v for v, s in zip(self.vocabulary, same) if not s)
        score = (self._rep @ t).astype(np.float32)
        prob, selected, score = (self._per_voxel(x) for x in (prob, selected, score))
        log.debug("%r: %d of %d voxels (same concept as %s)", word, int(selected.sum()),
                  len(prob), [v for v, s in zip(self.vocabulary, same) if s])
        names = (word if word in self.vocabulary
                 else self.vocabulary[named] if named >= 0 else None)
        return ConceptScores(word, prob, score, selected, self.cfg.threshold, competitors, names)

    def filter(self, concept: str) -> np.ndarray:
        """FILTER(concept): (n,) int64 indices of the voxels of ``concept``."""
        return np.flatnonzero(self.ground(concept).selected)

    def label_voxels(self) -> np.ndarray:
        """(M,) int64 argmax vocabulary index per voxel (-1 where the feature is zero)."""
        lab = self._argmax.astype(np.int64)
        lab[~self._nonzero] = -1
        return self._per_voxel(lab)

    def label_probabilities(self) -> np.ndarray:
        """(M, K) float32 softmax probability of every vocabulary label at each voxel (rows of
        zeros where the feature is zero)."""
        probs = (self._exp / self._exp_total[:, None]).astype(np.float32)
        probs[~self._nonzero] = 0.0
        return self._per_voxel(probs)

    def label_confidence(self) -> np.ndarray:
        """(M,) float32 softmax probability of each voxel's :meth:`label_voxels` label over the
        vocabulary, in [1/K, 1] (0 where the feature is zero)."""
        conf = np.where(self._nonzero, 1.0 / self._exp_total, 0.0).astype(np.float32)
        return self._per_voxel(conf)


def distinct_rows(features: np.ndarray, min_share: float = 0.5
                  ) -> tuple[np.ndarray, np.ndarray | None]:
    """The distinct rows of ``features`` (M, D) and the (M,) int64 index of each row's copy,
    when they number at most ``min_share * M`` (else ``(features, None)``: nothing to gain).

    Rows are grouped by a hash of their bits; the grouping is then checked
    against every column and a row that differs from its group's first row keeps a row of its
    own, so rows share a row only when exactly equal (NaN rows never do).
    """
    feats = np.ascontiguousarray(features, np.float32)
    m = len(feats)
    if m < 2 or feats.shape[1] == 0:
        return feats, None
    bits = feats.view(np.uint32)
    mult = np.random.default_rng(0).integers(1, 2 ** 62, feats.shape[1], dtype=np.uint64) | 1
    key = np.empty(m, np.uint64)
    with np.errstate(over="ignore"):
        for s in range(0, m, 8192):  # a wrapping (mod 2**64) hash of every row's bits
            key[s:s + 8192] = bits[s:s + 8192].astype(np.uint64) @ mult
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    if len(first) > min_share * m:
        return feats, None
    inverse = inverse.reshape(-1).astype(np.int64)
    rep = feats[first]
    # rows whose hash collides with a different row's keep rows of their own
    odd = np.flatnonzero((rep[inverse] != feats).any(1))
    if len(odd):
        inverse[odd] = len(rep) + np.arange(len(odd))
        rep = np.concatenate([rep, feats[odd]])
    return rep, inverse
