"""3DMV-VQA-style questions from a ground-truth scene graph, and the ``questions.json`` file.

:func:`generate_questions` fills the templates (:mod:`clr3d_core.datagen.templates_concepts`,
:mod:`clr3d_core.datagen.templates_relations`) with slots sampled from the scene, answers each
candidate with the executor on the ground truth (geometric relations) **under a decision
margin** (every relation decision, comparative and superlative clear by
``QuestionConfig.margin_m``, or ``contact_margin_m`` for contact relations; references to "the
X" unique), and keeps, per template, a set whose answers are as flat as the scene allows
(rejection sampling: candidates are grouped by answer and taken round-robin).
:func:`balance_answers` flattens the answer distribution of each template over a whole dataset;
:func:`answer_entropy` measures it and :func:`log_answer_entropy` logs it.

``questions.json`` is a JSON list of objects with the 3DMV-VQA field names::

    {"question": str, "program": {program JSON}, "answer": str, "family": 0..3,
     "family_name": "concept" | "counting" | "relation" | "comparison", "template": str,
     "scene_id": str, "hops": int, "split": "train" | "val" | "test" | ""}
"""

from __future__ import annotations

import json
import logging
import math
import re
from collections import Counter, defaultdict
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, OutputExistsError
from ..options import option
from ..reason.executor import ExecutionError, execute
from ..reason.lexicon import pluralize
from ..reason.program import Program, ProgramError, Step
from ..reason.relations import CONTACT_RELATIONS
from ..reason.sceneview import GroundTruthView, SceneView, normalize_concept
from ..scene.structures import GroundTruth
from ..storage import write_json
from .splits import SPLIT_RATIOS, split_scenes
from . import templates_concepts, templates_relations  # noqa: F401  (register templates)
from .templates import FAMILIES, TEMPLATES, Slots

log = logging.getLogger(__name__)

DEFAULT_VOCABULARY = (
    "bathtub", "bed", "book", "bookshelf", "bowl", "cabinet", "chair", "clock", "coffee table",
    "counter", "cup", "desk", "dresser", "lamp", "laptop", "microwave", "mirror", "monitor",
    "nightstand", "picture", "pillow", "plant", "refrigerator", "rug", "sink", "sofa", "stove",
    "table", "toilet", "trash can", "tv", "tv stand", "vase", "washing machine")
"""Concept words of the procedural generator; absent ones make "no" / "0" answers possible."""

DEFAULT_SYNONYMS = {
    "sofa": "couch", "tv": "television", "cup": "mug", "refrigerator": "fridge",
    "lamp": "light", "picture": "painting", "trash can": "garbage bin", "rug": "carpet",
    "bookshelf": "bookcase", "nightstand": "bedside table", "plant": "houseplant",
    "monitor": "screen", "stove": "cooker", "sink": "basin", "dresser": "bureau",
    "pillow": "cushion", "vase": "jug", "counter": "worktop", "clock": "timepiece",
}
"""Concept word -> a synonym never used in generated questions (the "unseen concepts" split)."""


@dataclass(frozen=True)
class QuestionConfig:
    """How questions are generated for one scene."""

    per_template: int = option(3, "Most questions kept per template per scene.")
    attempts: int = option(30, "Random slot fillings tried per template per scene.")
    margin_m: float = option(0.1, "Every distance, size and left/right decision, comparative and "
                                  "superlative must be clear by this much (metres); others are "
                                  "rejected as ambiguous.")
    contact_margin_m: float = option(0.02, "The same for the contact relations (inside, above, "
                                           "below, on top of), decided on a centimetre scale.")
    max_hops: int = option(3, "Most relation hops in one question (1 to 3).")
    families: tuple[int, ...] = option((0, 1, 2, 3), "Families to generate: 0 concept, 1 counting, "
                                                     "2 relation, 3 comparison.")
    templates: tuple[str, ...] = option((), "Template ids to use (empty: all).")
    vocabulary: tuple[str, ...] = option(DEFAULT_VOCABULARY, "Concept words that may be asked "
                                                             "about even when absent from the "
                                                             "scene.")

    def __post_init__(self) -> None:
        if self.per_template < 1 or self.attempts < 1:
            raise InputError("QuestionConfig.per_template and attempts must be >= 1")
        if not (self.margin_m >= 0 and self.contact_margin_m >= 0):
            raise InputError("QuestionConfig.margin_m and contact_margin_m must be >= 0")
        bad = [f for f in self.families if f not in range(4)]
        if bad:
            raise InputError(f"QuestionConfig.families: unknown family {bad}; use 0-3")
        if self.max_hops < 0:
            raise InputError(f"QuestionConfig.max_hops must be >= 0, not {self.max_hops}")
        unknown = [t for t in self.templates if t not in TEMPLATES]
        if unknown:
            raise InputError(f"QuestionConfig.templates: unknown template(s) {unknown}; known: "
                             f"{', '.join(TEMPLATES)}")


    @property
    def margins(self) -> dict[str, float]:
        """The executor's ``require_margin`` mapping (relation -> metres)."""
        return {"default": self.margin_m, **{r: self.contact_margin_m for r in CONTACT_RELATIONS}}


@dataclass(frozen=True)
class Question:
    """One question with its program and one-word answer (fields as in ``questions.json``)."""

    question: str
    program: Program
    answer: str
    family: int
    template: str
    scene_id: str
    hops: int = 0
    split: str = ""

    @property
    def family_name(self) -> str:
        return FAMILIES[self.family]

    def to_dict(self) -> dict[str, Any]:
        return {"question": self.question, "program": self.program.to_dict(),
                "answer": self.answer, "family": self.family, "family_name": self.family_name,
                "template": self.template, "scene_id": self.scene_id, "hops": self.hops,
                "split": self.split}

    @staticmethod
    def from_dict(obj: Any) -> "Question":
        if not isinstance(obj, dict):
            raise InputError(f"a question must be an object, got {type(obj).__name__}")
        missing = [k for k in ("question", "program", "answer", "family") if k not in obj]
        if missing:
            raise InputError(f"question {obj.get('question')!r} lacks {', '.join(missing)}")
        family = obj["family"]
        if family not in range(4):
            raise InputError(f"question {obj['question']!r}: family must be 0-3, not {family!r}")
        return Question(str(obj["question"]), Program.from_dict(obj["program"]),
                        str(obj["answer"]), int(family), str(obj.get("template", "")),
                        str(obj.get("scene_id", "")), int(obj.get("hops", 0)),
                        str(obj.get("split", "")))


def _round_robin(cands: dict[str, list], n: int, rng: np.random.Generator) -> list:
    """Up to ``n`` items taken one answer at a time, answers in random order."""
    order = [a for a in sorted(cands)]
    rng.shuffle(order)
    queues = {a: list(cands[a]) for a in order}
    out = []
    while len(out) < n and any(queues.values()):
        for a in order:
            if queues[a] and len(out) < n:
                out.append(queues[a].pop(0))
    return out


def generate_questions(gt: GroundTruth | SceneView, rng: np.random.Generator | int,
                       cfg: QuestionConfig | None = None) -> list[Question]:
    """Questions about one scene, answered on its ground truth.

    Parameters
    ----------
    gt : the ground-truth scene graph (or a scene view, e.g. one with aliases).
    rng : the random generator (or a seed).
    cfg : which templates, how many questions, the ambiguity margin.

    Returns
    -------
    Questions whose answers the executor reproduces on ``gt`` with geometric relations; per
    template at most ``cfg.per_template``, answers taken round-robin.
    """
    cfg = cfg or QuestionConfig()
    rng = np.random.default_rng(rng)
    view = gt if not isinstance(gt, GroundTruth) else GroundTruthView(gt)
    scene_id = gt.scene_id if isinstance(gt, GroundTruth) else getattr(
        getattr(view, "gt", None), "scene_id", "")
    slots = Slots(view, rng, tuple(normalize_concept(w) for w in cfg.vocabulary), cfg.margins)
    n_rooms = len(view.rooms())
    out: list[Question] = []
    for tid, t in TEMPLATES.items():
        if (cfg.templates and tid not in cfg.templates) or t.family not in cfg.families \
                or t.hops > cfg.max_hops or n_rooms < t.min_rooms or not slots.objects:
            continue
        by_answer: dict[str, list[Question]] = defaultdict(list)
        seen: set[str] = set()
        for _ in range(cfg.attempts):
            proposal = t.fn(slots)
            if proposal is None or proposal[0] in seen:
                continue
            text, program = proposal
            seen.add(text)
            try:
                res = execute(program, view, require_margin=cfg.margins)
            except ExecutionError:
                continue
            by_answer[res.answer].append(
                Question(text, program, res.answer, t.family, tid, scene_id, t.hops))
        out.extend(_round_robin(by_answer, cfg.per_template, rng))
    log.debug("scene %s: %d questions from %d templates", scene_id, len(out), len(TEMPLATES))
    log_answer_entropy(out, logging.DEBUG)
    return out


def answer_entropy(questions: list[Question]) -> dict[str, dict[str, float]]:
    """Per template: ``n`` questions, ``answers`` distinct, ``entropy`` and ``max_entropy`` (bits).

    ``max_entropy`` is log2 of the number of distinct answers: equal means a flat distribution.
    """
    groups: dict[str, Counter] = defaultdict(Counter)
    for q in questions:
        groups[q.template][q.answer] += 1
    stats = {}
    for tid, counts in sorted(groups.items()):
        n = sum(counts.values())
        h = -sum(c / n * math.log2(c / n) for c in counts.values())
        stats[tid] = {"n": n, "answers": len(counts), "entropy": h,
                      "max_entropy": math.log2(len(counts)) if counts else 0.0}
    return stats


def log_answer_entropy(questions: list[Question], level: int = logging.INFO) -> None:
    """Log the answer entropy of every template (one line each)."""
    for tid, s in answer_entropy(questions).items():
        log.log(level, "template %-22s n=%4d answers=%3d entropy=%.2f / %.2f bits", tid,
                s["n"], s["answers"], s["entropy"], s["max_entropy"])


def balance_answers(questions: list[Question], rng: np.random.Generator | int,
                    max_ratio: float = 1.5) -> list[Question]:
    """Flatten the answer distributions over a dataset by rejection, in two passes.

    1. Per question text (a template with its concept words, e.g. "Is the trash can large?"):
       each answer keeps at most as many occurrences as the text's second most frequent answer
       has, and a text that recurs with one answer only is dropped (a text seen once is kept),
       so that no question can be answered from its words alone.
    2. Per template: each answer keeps at most ``max_ratio`` times the median count of that
       template's answers.

    Kept questions are a random subset; their order is kept.
    """
    rng = np.random.default_rng(rng)
    keep = _flatten(questions, lambda q: q.question, rng, 1.0, second=True)
    kept = [q for i, q in enumerate(questions) if i in keep]
    keep = _flatten(kept, lambda q: q.template, rng, max_ratio, second=False)
    return [q for i, q in enumerate(kept) if i in keep]


def _flatten(questions: list[Question], key, rng: np.random.Generator, max_ratio: float,
             second: bool) -> set[int]:
    """Indices kept when each (key, answer) group is capped (see :func:`balance_answers`):
    at ``max_ratio`` x the second largest group of the key (``second``) or x the median."""
    groups: dict[object, dict[str, list[int]]] = defaultdict(lambda: defaultdict(list))
    for i, q in enumerate(questions):
        groups[key(q)][q.answer].append(i)
    keep: set[int] = set()
    for k in sorted(groups, key=str):
        by_answer = groups[k]
        sizes = sorted((len(v) for v in by_answer.values()), reverse=True)
        if second:
            # a text that recurs with a single answer is dropped; one seen once is kept
            cap = int(math.ceil(max_ratio * sizes[1])) if len(sizes) > 1 else \
                (1 if sizes[0] == 1 else 0)
        else:
            cap = max(1, int(math.ceil(max_ratio * float(np.median(sizes)))))
        for answer in sorted(by_answer):
            idx = by_answer[answer]
            keep.update(idx if len(idx) <= cap else rng.choice(idx, cap, replace=False).tolist())
    return keep


def split_by_scene(questions: list[Question], seed: int,
                   ratios: tuple[float, float, float] = SPLIT_RATIOS) -> list[Question]:
    """Assign train/val/test by scene (7:1:2 by default, :func:`~.splits.split_scenes`): no
    scene is in two splits."""
    splits = split_scenes(sorted({q.scene_id for q in questions}), seed, ratios)
    return assign_splits(questions, splits)


def assign_splits(questions: list[Question], splits: dict[str, list[str]]) -> list[Question]:
    """Set each question's ``split`` from ``splits`` (split name -> scene ids)."""
    of_scene = {scene: name for name, scenes in splits.items() for scene in scenes}
    return [replace(q, split=of_scene.get(q.scene_id, "")) for q in questions]


def _swap_words(text: str, mapping: dict[str, str], vocabulary: tuple[str, ...]) -> str:
    """Replace whole concept words (singular or plural) by their synonyms.

    Every vocabulary word takes part in the match, longest first, so that a word inside a
    longer concept ("tv" in "tv stand") is left alone.
    """
    forms: dict[str, str] = {}
    for word in set(vocabulary) | set(mapping):
        syn = mapping.get(word, word)
        forms[pluralize(word)] = pluralize(syn)
        forms[word] = syn
    pattern = re.compile(r"\b(" + "|".join(re.escape(w) for w in
                                          sorted(forms, key=len, reverse=True)) + r")\b")
    return pattern.sub(lambda m: forms[m.group(1)], text)


def unseen_concepts(questions: list[Question], synonyms: dict[str, str] | None = None,
                    split: str = "test",
                    vocabulary: tuple[str, ...] = DEFAULT_VOCABULARY) -> list[Question]:
    """The "unseen concepts" variant: in ``split``, concept words become synonyms.

    The question text and the program's concept arguments are rewritten (``synonyms``: word ->
    synonym, default :data:`DEFAULT_SYNONYMS`; ``vocabulary`` and the questions' own concept
    words keep longer concepts such as "tv stand" whole); answers keep the scene's own label
    words (a "what is ..." answer names the instance's category); other splits are kept.
    Answer these with ``GroundTruthView(gt, aliases={synonym: word})`` on ground truth.
    """
    synonyms = {normalize_concept(k): normalize_concept(v)
                for k, v in (synonyms or DEFAULT_SYNONYMS).items()}
    words = tuple(normalize_concept(w) for w in vocabulary)
    words += tuple({a for q in questions for s in q.program.steps if s.op == "FILTER"
                    for a in s.args})
    out = []
    for q in questions:
        if q.split != split:
            out.append(q)
            continue
        steps = tuple(Step(s.op, s.inputs, tuple(synonyms.get(a, a) if s.op in (
            "FILTER", "FILTER_ROOM") and k == 0 else a for k, a in enumerate(s.args)))
            for s in q.program.steps)
        out.append(replace(q, question=_swap_words(q.question, synonyms, words),
                           program=Program(steps)))
    return out


def write_questions(path: str | Path, questions: list[Question], overwrite: bool = False) -> Path:
    """Write ``questions.json`` atomically (a JSON list, fields in the module docstring).

    Raises :class:`OutputExistsError` if ``path`` exists and ``overwrite`` is false.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise OutputExistsError("already exists (use --force to replace it)", path)
    write_json(path, [q.to_dict() for q in questions])
    return path


def read_questions(path: str | Path) -> list[Question]:
    """Read a ``questions.json``; :class:`InputError` names the file and the bad entry."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("file not found", path) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"not readable JSON ({exc})", path) from None
    if not isinstance(data, list):
        raise InputError("expected a JSON list of questions", path)
    out = []
    for i, obj in enumerate(data):
        try:
            out.append(Question.from_dict(obj))
        except (InputError, ProgramError) as exc:
            raise InputError(f"question {i}: {exc}", path) from None
    return out
