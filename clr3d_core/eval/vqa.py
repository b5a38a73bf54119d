"""Question answering on a dataset split, in the layout of the paper's Table 1.

Rows (methods) and what they see:

* ``Q-type (rand.)`` / ``Q-type (freq.)``: the question's template and the training split's
  answers only (:mod:`clr3d_core.reason.baselines`);
* ``LSTM (question only)``: the shipped question-only LSTM (:mod:`clr3d_core.reason.qa_lstm`);
* ``CLR3D``: the parsed program executed on the scene prepared with the default (``lseg``)
  pixel features — no ground truth is read;
* ``CLR3D w/ semantic``: the same with the ``semantic`` features (the scene's semantic masks,
  the paper's oracle features);
* ``CLR3D w/ instance``: the parsed program executed on the ground-truth instances and rooms
  (``scene.json``): oracle instances, so what is left to fail is the parser and the relations.

Columns: accuracy (percent) per family — concept, counting, relation, comparison — and overall.
An answer of "unknown" (the program needs an object the scene lacks) counts as wrong. On scenes
prepared with ``lseg`` labels, "the X" when no instance was labelled X is the instance most like
one (presupposition, :mod:`clr3d_core.reason.executor`; on the test splits of three generated
datasets, before the shipped size prior, 55 of 79 such answers became real ones: 28 more
right, none fewer). The
questions are the dataset's balanced ``questions.json`` (or ``questions_unseen.json``, whose
test concepts are replaced by synonyms) filtered to the split.
"""

from __future__ import annotations

import logging
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..jobs import CancelToken, Progress, check, report

log = logging.getLogger(__name__)

ROWS = ("Q-type (rand.)", "Q-type (freq.)", "LSTM (question only)", "CLR3D",
        "CLR3D w/ semantic", "CLR3D w/ instance")
SCENE_ROWS = ("CLR3D", "CLR3D w/ semantic", "CLR3D w/ instance")
COLUMNS = ("concept", "counting", "relation", "comparison", "overall")


@dataclass(frozen=True)
class EvalConfig:
    """What :func:`evaluate_dataset` runs."""

    split: str = "test"
    features: str = "lseg"
    parser: str = "grammar"
    relations: str = "geometric"
    rows: tuple[str, ...] = ROWS
    unseen: bool = False
    max_scenes: int = 0
    preset: str = "fast"
    iterations: int | None = None

    def __post_init__(self) -> None:
        unknown = [r for r in self.rows if r not in ROWS]
        if unknown:
            raise InputError(f"unknown Table 1 rows {unknown}; choose from {list(ROWS)}")
        if self.max_scenes < 0:
            raise InputError(f"max_scenes must be >= 0, got {self.max_scenes}")


def dataset_questions(dataset: str | Path, unseen: bool = False) -> list:
    """Every question of a dataset (``questions.json`` or ``questions_unseen.json``)."""
    from ..datagen.questions import read_questions
    from ..scene.folder import QUESTIONS_JSON

    path = Path(dataset) / ("questions_unseen.json" if unseen else QUESTIONS_JSON)
    if not path.is_file():
        raise InputError("the dataset has no questions (make it with 'clr3d dataset' without "
                         "--no-questions)", path)
    return read_questions(path)


def scene_predictions(scene_dir: Path, questions: Sequence, rows: Sequence[str],
                      features: str = "lseg", parser: str = "grammar",
                      relations: str = "geometric", preset: str = "fast",
                      iterations: int | None = None, progress: Progress | None = None,
                      cancel: CancelToken | None = None) -> dict[str, list[str]]:
    """Answers of the scene rows (``SCENE_ROWS``) to the ``questions`` of one scene.

    Returns row -> one predicted answer per question, in order. Preparing the scene (fitting its
    field when it has none) happens here and is cached in the scene folder.
    """
    from ..prepare import PreparedView, prepare_scene
    from ..prepare.ask import answer_questions
    from ..reason.sceneview import GroundTruthView
    from ..scene import load_scene

    scene = load_scene(scene_dir)
    out: dict[str, list[str]] = {}
    for row in rows:
        check(cancel)
        if row == "CLR3D w/ instance":
            if scene.ground_truth is None:
                raise InputError("'CLR3D w/ instance' needs the ground truth scene.json",
                                 scene.root)
            view = GroundTruthView(scene.ground_truth)
        elif row in ("CLR3D", "CLR3D w/ semantic"):
            feats = features if row == "CLR3D" else "semantic"
            view = PreparedView(prepare_scene(scene, feats, preset=preset, iterations=iterations,
                                              progress=progress, cancel=cancel))
        else:
            continue
        out[row] = answer_questions(view, [q.question for q in questions], parser, relations)
    return out


def _question_only_rows(rows: Sequence[str], train: list, test: list) -> dict[str, list[str]]:
    from ..reason.baselines import QTypeBaseline

    out: dict[str, list[str]] = {}
    for row, mode in (("Q-type (rand.)", "rand"), ("Q-type (freq.)", "freq")):
        if row in rows:
            base = QTypeBaseline(mode).fit(train)
            out[row] = [base.predict(q) for q in test]
    if "LSTM (question only)" in rows:
        from ..reason.qa_lstm import load_question_only_lstm

        model = load_question_only_lstm()
        out["LSTM (question only)"] = [model.predict(q.question) for q in test]
    return out


def evaluate_dataset(dataset: str | Path, cfg: EvalConfig | None = None,
                     progress: Progress | None = None, cancel: CancelToken | None = None,
                     scene_rows: Callable[..., dict[str, list[str]]] = scene_predictions
                     ) -> dict:
    """Table 1 on ``cfg.split`` of ``dataset``.

    scene_rows : computes the scene rows of one scene (:func:`scene_predictions`'s signature);
        a batch runner passes answers it computed elsewhere.

    Returns ``{"rows": {row: {column: percent}}, "n_questions": n, "n_scenes": s,
    "per_scene": {scene_id: {row: percent overall}}, "answers": [...], "split": ..., ...}``;
    ``answers`` holds, per question in scene order, ``{"scene_id", "question", "family",
    "template", "truth", "answers": {row: answer}}`` (what ``clr3d eval --answers`` writes).
    """
    return evaluate_datasets([dataset], cfg, progress, cancel, scene_rows)


def evaluate_datasets(datasets: Sequence[str | Path], cfg: EvalConfig | None = None,
                      progress: Progress | None = None, cancel: CancelToken | None = None,
                      scene_rows: Callable[..., dict[str, list[str]]] = scene_predictions
                      ) -> dict:
    """Table 1 on ``cfg.split`` of several datasets pooled into one table: a split of a few
    scenes leaves a family's figure to a handful of objects, and pooling the test splits of
    several datasets measures the same method on more of them.

    Each dataset is read as :func:`evaluate_dataset` reads one (its question-only baselines
    fitted on its own ``train`` questions, ``cfg.max_scenes`` scenes of it at most); the table
    is then taken over all their questions together. With one dataset the result is exactly
    :func:`evaluate_dataset`'s. With several, ``per_scene`` is keyed by
    ``"<dataset as given>/<scene_id>"`` (two folders of one name stay apart), each entry of
    ``answers`` also names its ``dataset``, and ``datasets`` lists the folders.
    """
    from ..reason.baselines import accuracy_by_family

    cfg = cfg or EvalConfig()
    if not datasets:
        raise InputError("give at least one dataset folder")
    pooled = len(datasets) > 1
    parts = [_split_questions(d, cfg) for d in datasets]
    total = sum(len(scenes) for scenes, _, _ in parts)
    test: list = []
    sources: list[str] = []
    predictions: dict[str, list[str]] = defaultdict(list)
    per_scene: dict[str, dict[str, float]] = {}
    wanted = [r for r in cfg.rows if r in SCENE_ROWS]
    k = 0
    for dataset, (scenes, by_scene, train) in zip(datasets, parts):
        part = [q for s in scenes for q in by_scene[s.name]]
        for row, answers in _question_only_rows(cfg.rows, train or part, part).items():
            predictions[row] += answers
        for scene in scenes:
            report(progress, k, total, scene.name)
            k += 1
            qs = by_scene[scene.name]
            answers = scene_rows(scene, qs, wanted, features=cfg.features, parser=cfg.parser,
                                 relations=cfg.relations, preset=cfg.preset,
                                 iterations=cfg.iterations, cancel=cancel)
            key = f"{dataset}/{scene.name}" if pooled else scene.name
            per_scene[key] = {}
            for row in wanted:
                predictions[row] += answers[row]
                per_scene[key][row] = accuracy_by_family(qs, answers[row])["overall"]
        test += part
        sources += [str(dataset)] * len(part)
    report(progress, total, total, "done")
    table = {row: _columns(accuracy_by_family(test, predictions[row]))
             for row in cfg.rows if row in predictions}
    families = {c: sum(1 for q in test if q.family_name == c) for c in COLUMNS[:-1]}
    answers = [{"scene_id": q.scene_id, "question": q.question, "family": q.family_name,
                "template": q.template, "truth": q.answer,
                "answers": {row: predictions[row][i] for row in table},
                **({"dataset": sources[i]} if pooled else {})}
               for i, q in enumerate(test)]
    result = {"rows": table, "n_questions": len(test), "n_scenes": total,
              "questions_per_family": families, "split": cfg.split, "features": cfg.features,
              "parser": cfg.parser, "relations": cfg.relations, "unseen": cfg.unseen,
              "per_scene": per_scene, "answers": answers}
    if pooled:
        result["datasets"] = [str(d) for d in datasets]
    return result


def _split_questions(dataset: str | Path, cfg: EvalConfig
                     ) -> tuple[list[Path], dict[str, list], list]:
    """The scenes of ``cfg.split`` of ``dataset`` that have questions (at most
    ``cfg.max_scenes`` of them), the split's questions by scene id, and the dataset's ``train``
    questions; InputError naming its ``splits.json`` when the split has no question."""
    from ..datagen.dataset import dataset_scene_dirs

    scenes = dataset_scene_dirs(dataset, (cfg.split,))
    questions = dataset_questions(dataset, cfg.unseen)
    if cfg.max_scenes:
        scenes = scenes[:cfg.max_scenes]
    by_scene: dict[str, list] = defaultdict(list)
    for q in questions:
        if q.split == cfg.split:
            by_scene[q.scene_id].append(q)
    scenes = [s for s in scenes if by_scene.get(s.name)]
    if not scenes:
        raise InputError(f"no questions of split {cfg.split!r} for its scenes",
                         Path(dataset) / "splits.json")
    return scenes, by_scene, [q for q in questions if q.split == "train"]


def _columns(acc: dict[str, float]) -> dict[str, float | None]:
    """Every column of the table (None where the split has no question of a family)."""
    return {c: (round(acc[c], 2) if c in acc else None) for c in COLUMNS}


def format_table(result: dict) -> str:
    """The Table 1 layout as text."""
    width = max(len(r) for r in result["rows"]) + 2
    head = f"{'method':{width}s}" + "".join(f"{c:>12s}" for c in COLUMNS)
    lines = [head, "-" * len(head)]
    for row, cols in result["rows"].items():
        cells = "".join(f"{'-' if v is None else f'{v:.1f}':>12s}" for v in cols.values())
        lines.append(f"{row:{width}s}{cells}")
    n = ", ".join(f"{v} {k}" for k, v in result["questions_per_family"].items())
    pooled = f" of {len(result['datasets'])} datasets" if "datasets" in result else ""
    lines.append(f"{result['n_questions']} questions ({n}) on {result['n_scenes']} "
                 f"{result['split']} scenes{pooled}; features {result['features']}, parser "
                 f"{result['parser']}, relations {result['relations']}"
                 f"{', unseen concepts' if result['unseen'] else ''}")
    return "\n".join(lines)


def bias_report(dataset: str | Path, split: str = "test", unseen: bool = False,
                lstm: bool = True) -> dict:
    """Where a question-only guesser's accuracy comes from, per template of ``split``.

    For each template: its family, ``n`` questions, distinct ``answers``, answer ``entropy``
    and ``max_entropy`` (bits, :func:`~clr3d_core.datagen.questions.answer_entropy`),
    ``top_share`` (percent of its most frequent answer), ``two_way`` (yes/no or one of two
    named objects), and the accuracy (percent) of ``Q-type (freq.)`` (fitted on the train
    split) and, with ``lstm``, of the shipped question-only LSTM. ``overall`` holds both
    baselines' overall accuracy and the share of two-way questions.
    """
    from ..datagen.questions import answer_entropy, is_two_way
    from ..reason.baselines import QTypeBaseline

    questions = dataset_questions(dataset, unseen)
    test = [q for q in questions if q.split == split]
    if not test:
        raise InputError(f"no questions of split {split!r}", Path(dataset) / "questions.json")
    train = [q for q in questions if q.split == "train"] or test
    freq = QTypeBaseline("freq").fit(train)
    rows = {"Q-type (freq.)": [freq.predict(q) == q.answer for q in test]}
    if lstm:
        from ..reason.qa_lstm import load_question_only_lstm

        pred = load_question_only_lstm().predict_many([q.question for q in test])
        rows["LSTM (question only)"] = [p == q.answer for p, q in zip(pred, test)]
    stats = answer_entropy(test)
    templates: dict[str, dict] = {}
    for tid, st in stats.items():
        idx = [i for i, q in enumerate(test) if q.template == tid]
        counts: dict[str, int] = defaultdict(int)
        for i in idx:
            counts[test[i].answer] += 1
        templates[tid] = {
            "family": test[idx[0]].family_name, **st,
            "top_share": round(100.0 * max(counts.values()) / len(idx), 1),
            "two_way": all(is_two_way(test[i].program) for i in idx),
            **{row: round(100.0 * sum(ok[i] for i in idx) / len(idx), 1)
               for row, ok in rows.items()}}
    two_way = sum(t["n"] for t in templates.values() if t["two_way"])
    overall = {row: round(100.0 * sum(ok) / len(ok), 2) for row, ok in rows.items()}
    overall["two_way_share"] = round(100.0 * two_way / len(test), 1)
    return {"templates": templates, "overall": overall, "n_questions": len(test),
            "split": split, "unseen": unseen}


def format_bias(result: dict) -> str:
    """:func:`bias_report` as text, templates by what the LSTM (else Q-type) gets right."""
    rows = [r for r in ("LSTM (question only)", "Q-type (freq.)")
            if r in result["overall"]]
    order = sorted(result["templates"].items(),
                   key=lambda kv: -kv[1][rows[0]] * kv[1]["n"])
    head = (f"{'template':24s}{'family':>11s}{'n':>5s}{'answers':>8s}{'entropy':>9s}"
            f"{'max':>6s}{'top %':>7s}{'2-way':>6s}" + "".join(
                f"{'LSTM %' if r.startswith('LSTM') else 'freq %':>8s}" for r in rows))
    lines = [head, "-" * len(head)]
    for tid, t in order:
        lines.append(f"{tid:24s}{t['family']:>11s}{t['n']:5d}{t['answers']:8d}"
                     f"{t['entropy']:9.2f}{t['max_entropy']:6.2f}{t['top_share']:7.1f}"
                     f"{'yes' if t['two_way'] else '':>6s}"
                     + "".join(f"{t[r]:8.1f}" for r in rows))
    o = result["overall"]
    lines.append(f"{result['n_questions']} {result['split']} questions, "
                 f"{o['two_way_share']:.1f} % two-way; overall "
                 + ", ".join(f"{r} {o[r]:.1f} %" for r in rows))
    return "\n".join(lines)
