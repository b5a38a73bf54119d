"""3DMV-VQA-style questions from a ground-truth scene graph, and the ``questions.json`` file.

:func:`generate_questions` fills the templates (:mod:`clr3d_core.datagen.templates_concepts`,
:mod:`clr3d_core.datagen.templates_relations`) with slots sampled from the scene, answers each
candidate with the executor on the ground truth (geometric relations) **under a decision
margin** (every relation decision, comparative and superlative clear by
``QuestionConfig.margin_m``, or ``contact_margin_m`` for contact relations; references to "the
X" unique), and keeps, per template, a set whose answers are as flat as the scene allows
(rejection sampling: candidates are grouped by answer and taken round-robin).

Bias control (what a model that reads the question but not the scene can guess):

* two-way templates (yes/no, or one of two named objects: :func:`is_two_way`) keep
  ``binary_per_template`` questions per scene where their family also has open-answer questions
  (counting, "what is ...", superlatives), so that fewer questions are 50 % guesses;
* "Is there a cup on top of the table?" asks, in about half the cases, about a *foil*: a label
  that holds the relation elsewhere in the scene but not here
  (:meth:`~clr3d_core.datagen.templates.Slots.foil_label`), so that "yes" and "no" questions
  name the same kinds of objects; size comparisons name objects of similar sizes;
* :func:`balance_answers` flattens the answers over a whole dataset per question text, per
  template, and per template and concept word in its place.

:func:`answer_entropy` measures the result and :func:`log_answer_entropy` logs it; ``clr3d eval
DATASET --bias`` prints it beside what the question-only baselines score per template.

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

QUESTIONS_VERSION = 1
"""Version of what :func:`generate_questions` makes of a scene (templates, sampling, margins,
bias control). Recorded in a scene's ``generator.json`` and a dataset's ``dataset.json``; bump it
whenever the same scene would get other questions, so that a resumed ``clr3d dataset`` run
rewrites the questions of the scenes it keeps instead of merging stale ones."""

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
    binary_per_template: int = option(1, "Most questions kept per scene from a two-way "
                                         "template (yes/no, or one of two named objects) "
                                         "of a family that also has open-answer questions in "
                                         "the scene: a question-only guesser scores 50 % on "
                                         "two-way questions, so they are kept fewer (bias "
                                         "control).")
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
        if self.per_template < 1 or self.attempts < 1 or self.binary_per_template < 1:
            raise InputError("QuestionConfig.per_template, binary_per_template and attempts "
                             "must be >= 1")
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


TWO_WAY_OPS = ("EXIST", "EXIST_ROOM", "EXIST_RELATION", "LARGER_THAN", "SMALLER_THAN")
"""Answer operators whose answer is yes or no."""


def is_two_way(program: Program) -> bool:
    """Whether the answer is one of two: yes/no, or one of two named objects ("Which is larger,
    the bed or the sofa?": QUERY of RELATION_MORE)."""
    last = program.steps[-1]
    if last.op in TWO_WAY_OPS:
        return True
    return last.op == "QUERY" and program.steps[last.inputs[0]].op == "RELATION_MORE"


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
    template at most ``cfg.per_template`` (``cfg.binary_per_template`` for a two-way template
    of a family with open-answer questions in this scene), answers taken round-robin.
    """
    cfg = cfg or QuestionConfig()
    rng = np.random.default_rng(rng)
    view = gt if not isinstance(gt, GroundTruth) else GroundTruthView(gt)
    scene_id = gt.scene_id if isinstance(gt, GroundTruth) else getattr(
        getattr(view, "gt", None), "scene_id", "")
    slots = Slots(view, rng, tuple(normalize_concept(w) for w in cfg.vocabulary), cfg.margins)
    n_rooms = len(view.rooms())
    candidates: dict[str, dict[str, list[Question]]] = {}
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
        if by_answer:
            candidates[tid] = by_answer
    two_way = {tid: all(is_two_way(q.program) for qs in c.values() for q in qs)
               for tid, c in candidates.items()}
    open_families = {TEMPLATES[tid].family for tid, tw in two_way.items() if not tw}
    out: list[Question] = []
    for tid, by_answer in candidates.items():
        n = cfg.binary_per_template if two_way[tid] and TEMPLATES[tid].family in open_families \
            else cfg.per_template
        out.extend(_round_robin(by_answer, n, rng))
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
        h = 0.0 - sum(c / n * math.log2(c / n) for c in counts.values())  # never -0.0
        stats[tid] = {"n": n, "answers": len(counts), "entropy": h,
                      "max_entropy": math.log2(len(counts)) if counts else 0.0}
    return stats


def log_answer_entropy(questions: list[Question], level: int = logging.INFO) -> None:
    """Log the answer entropy of every template (one line each)."""
    for tid, s in answer_entropy(questions).items():
        log.log(level, "template %-22s n=%4d answers=%3d entropy=%.2f / %.2f bits", tid,
                s["n"], s["answers"], s["entropy"], s["max_entropy"])


def balance_answers(questions: list[Question], rng: np.random.Generator | int,
                    max_ratio: float = 1.5, concept_ratio: float = 1.5,
                    rounds: int = 10) -> list[Question]:
    """Flatten the answer distributions over a dataset by rejection (bias control).

    1. Per question text (a template with its concept words, e.g. "Is the trash can large?"):
       each answer keeps at most as many occurrences as the text's second most frequent answer
       has, and a text that recurs with one answer only is dropped (a text seen once is kept),
       so that no question can be answered from its words alone.
    2. Then two kinds of groups at once, until none needs a drop (at most ``rounds`` passes,
       since dropping a question for one group changes its others):

       * per template: each answer keeps at most ``max_ratio`` times the smaller of the
         median and the second largest count of that template's answers (a flat answer
         distribution per template: with the default 1.5 no answer of a template with two or
         more answers exceeds 60 %);
       * per template and concept word in its place (:func:`concept_slots`: "cup" as the
         subject of ``rel_exist_1hop``, "table" as its anchor): each answer keeps at most
         ``concept_ratio`` times the group's second most frequent answer, and a group of two or
         more with one answer only keeps one (caps are rounded down, never below the second
         most frequent answer). An answer that is one of the question's own
         concept words counts as its place (:func:`answer_key`: "Which is larger, the bed or
         the sofa?" answered "sofa" is "the second one"), so that no word predicts "yes",
         "no" or "the first one" across different texts (balanced concepts).

    Kept questions are a random subset; their order is kept.
    """
    rng = np.random.default_rng(rng)
    keep = _flatten_texts(questions, rng)
    kept = [q for i, q in enumerate(questions) if i in keep]
    return _flatten_groups(kept, rng, max_ratio, concept_ratio, rounds)


def concept_slots(q: Question) -> list[str]:
    """The concept words of a question's program in step order (FILTER and FILTER_ROOM
    arguments): ``["cup", "table"]`` for "Is there a cup on top of the table?"."""
    return [st.args[0] for st in q.program.steps if st.op in ("FILTER", "FILTER_ROOM")]


def answer_key(q: Question) -> str:
    """The answer as the concept groups of :func:`balance_answers` see it: ``"@k"`` when it is
    the question's k-th concept word (:func:`concept_slots`), otherwise the answer itself."""
    slots = concept_slots(q)
    return f"@{slots.index(q.answer)}" if q.answer in slots else q.answer


def _flatten_groups(questions: list[Question], rng: np.random.Generator, max_ratio: float,
                    concept_ratio: float, rounds: int) -> list[Question]:
    """Step 2 of :func:`balance_answers`: the questions kept when every template group and
    every (template, place, concept word) group is capped."""
    # group key -> per question; a key's first element says which cap rule it follows
    keys = [[("template", q.template)]
            + [("concept", q.template, k, w) for k, w in enumerate(concept_slots(q))]
            for q in questions]
    answers = [(q.answer, answer_key(q)) for q in questions]
    alive = np.ones(len(questions), dtype=bool)
    for round_ in range(max(0, rounds)):
        groups: dict[tuple, dict[str, list[int]]] = defaultdict(lambda: defaultdict(list))
        for i in np.flatnonzero(alive):
            for key in keys[i]:
                groups[key][answers[i][key[0] == "concept"]].append(int(i))
        dropped = 0
        for key in sorted(groups, key=str):
            by_answer = {a: [i for i in idx if alive[i]] for a, idx in groups[key].items()}
            sizes = sorted((len(v) for v in by_answer.values() if v), reverse=True)
            if sum(sizes) < 2:
                continue
            if len(sizes) == 1:
                cap = sizes[0] if key[0] == "template" else 1
            elif key[0] == "template":
                cap = _cap(max_ratio * min(sizes[1], float(np.median(sizes))), sizes[1])
            else:
                cap = _cap(concept_ratio * sizes[1], sizes[1])
            for answer in sorted(by_answer):
                idx = by_answer[answer]
                if len(idx) > cap:
                    drop = rng.choice(idx, len(idx) - cap, replace=False)
                    alive[drop] = False
                    dropped += len(drop)
        if not dropped:
            break
    else:
        log.info("answer balancing stopped after %d rounds with groups still over their cap",
                 rounds)
    return [q for i, q in enumerate(questions) if alive[i]]


def _cap(limit: float, second: int) -> int:
    """The most questions an answer keeps: ``limit`` rounded down, but never below the
    group's second most frequent answer (rounding down keeps e.g. a 2:1 group from passing
    a ratio of 1.5)."""
    return max(second, int(math.floor(limit + 1e-9)))


def _flatten_texts(questions: list[Question], rng: np.random.Generator) -> set[int]:
    """Indices kept by step 1 of :func:`balance_answers`: per question text, each answer capped
    at the text's second most frequent answer; a text that recurs with a single answer keeps
    none, one seen once is kept."""
    groups: dict[str, dict[str, list[int]]] = defaultdict(lambda: defaultdict(list))
    for i, q in enumerate(questions):
        groups[q.question][q.answer].append(i)
    keep: set[int] = set()
    for text in sorted(groups):
        by_answer = groups[text]
        sizes = sorted((len(v) for v in by_answer.values()), reverse=True)
        cap = sizes[1] if len(sizes) > 1 else (1 if sizes[0] == 1 else 0)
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
