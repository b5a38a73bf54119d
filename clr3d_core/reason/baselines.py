"""Question-type baselines of the paper's Table 1: Q-type (rand.) and Q-type (freq.).

Both look only at a question's type (its template id) and the answers seen for that type in the
training split: *rand.* answers with one of them drawn uniformly, *freq.* with the most frequent
one (ties broken by the answer word). A type never seen in training falls back to the answers of
all training questions of the same family. They measure how much an answer can be guessed
without looking at the scene: with a flat answer distribution per template they score about
1 / (number of answers).
"""

from __future__ import annotations

from collections import Counter, defaultdict
from typing import Protocol

import numpy as np

from ..errors import InputError


class AskedQuestion(Protocol):
    """What the baselines read from a question (``clr3d_core.datagen.questions.Question``)."""

    template: str
    family: int
    answer: str


class QTypeBaseline:
    """Answers from the training answers of the question's type.

    mode : "rand" (uniform over the answers seen for the type) or "freq" (the most frequent).
    """

    def __init__(self, mode: str = "freq", seed: int = 0) -> None:
        if mode not in ("rand", "freq"):
            raise InputError(f"Q-type baseline mode must be 'rand' or 'freq', not {mode!r}")
        self.mode = mode
        self.rng = np.random.default_rng(seed)
        self.by_template: dict[str, Counter] = defaultdict(Counter)
        self.by_family: dict[int, Counter] = defaultdict(Counter)
        self.overall: Counter = Counter()

    def fit(self, train: list[AskedQuestion]) -> "QTypeBaseline":
        """Count the answers of each type in the training questions."""
        if not train:
            raise InputError("the Q-type baseline needs at least one training question")
        for q in train:
            self.by_template[q.template][q.answer] += 1
            self.by_family[q.family][q.answer] += 1
            self.overall[q.answer] += 1
        return self

    def _counts(self, q: AskedQuestion) -> Counter:
        return self.by_template.get(q.template) or self.by_family.get(q.family) or self.overall

    def predict(self, q: AskedQuestion) -> str:
        """The baseline's one-word answer to ``q``."""
        counts = self._counts(q)
        if not counts:
            raise InputError("the Q-type baseline was not fitted")
        answers = sorted(counts)
        if self.mode == "rand":
            return answers[int(self.rng.integers(len(answers)))]
        return min(answers, key=lambda a: (-counts[a], a))


def accuracy_by_family(questions: list[AskedQuestion], predictions: list[str]) -> dict[str, float]:
    """Accuracy (percent) per family name and ``overall``, as in Table 1."""
    from ..datagen.templates import FAMILIES

    if len(questions) != len(predictions):
        raise InputError(f"{len(questions)} questions but {len(predictions)} predictions")
    right: dict[str, list[bool]] = defaultdict(list)
    for q, p in zip(questions, predictions):
        ok = p == q.answer
        right[FAMILIES[q.family]].append(ok)
        right["overall"].append(ok)
    return {k: 100.0 * float(np.mean(v)) for k, v in right.items()}
