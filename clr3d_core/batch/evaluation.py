"""Question answering on one prepared scene, its cached answers, and their dataset-level merge.

:func:`evaluate_scene` answers a scene's questions (``SCENE/questions.json``) with
:func:`clr3d_core.prepare.ask` on its prepared result; ``clr3d batch --stage eval`` and
``clr3d eval`` share it. The batch stage keeps the answers in
``SCENE/.clr3d/eval/<features>-<method>-<parser>.json`` together with the *key* they were made
for (the prepared cache's key and build time, the parser, the relation back-end and the
SHA-256 of the questions file), so a later run skips a scene whose answers are current and
redoes one whose field, prepared result or questions changed. :func:`merge_evaluations` reads those files and
computes accuracy per question family over the whole dataset
(:func:`clr3d_core.reason.baselines.accuracy_by_family`).
"""

from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path
from typing import Any, NamedTuple

from ..errors import InputError, SceneError
from ..storage import write_json

log = logging.getLogger(__name__)

FORMAT = "clr3d-scene-eval"
VERSION = 1


class EvalRow(NamedTuple):
    """One answered question; ``family`` is 0 concept, 1 counting, 2 relation, 3 comparison.

    ``predicted`` is ``"unknown"`` when the question could not be parsed or executed on the
    scene (a wrong answer, not a crash).
    """

    question: str
    predicted: str
    answer: str
    family: int


def eval_path(scene_dir: str | Path, features: str, method: str, parser: str) -> Path:
    """``SCENE/.clr3d/eval/<features>-<method>-<parser>.json``."""
    return Path(scene_dir) / ".clr3d" / "eval" / f"{features}-{method}-{parser}.json"


def _questions_file(scene_dir: Path) -> Path:
    from ..scene.folder import QUESTIONS_JSON

    path = scene_dir / QUESTIONS_JSON
    if not path.is_file():
        raise SceneError("the scene has no questions.json to evaluate on (generate scenes with "
                         "questions, or drop --stage eval)", path)
    return path


def evaluate_scene(scene_dir: str | Path, features: str = "lseg", parser: str = "grammar", *,
                   method: str | None = None, relations: str = "geometric",
                   questions: list | None = None) -> list[EvalRow]:
    """Answer a prepared scene's questions.

    Parameters
    ----------
    scene_dir : the scene folder; it must be prepared with ``features`` (``clr3d prepare``).
    features : the prepared result to use ("lseg" or "semantic").
    parser : the question parser (a name of :func:`clr3d_core.reason.parsers.parsers`).
    method : the instance method the prepared result must have (None: whichever is cached).
    relations : the relation back-end.
    questions : :class:`~clr3d_core.datagen.questions.Question` objects to ask instead of the
        scene's ``questions.json``.

    Returns
    -------
    list[EvalRow] : one ``(question, predicted, answer, family)`` per question, in order.

    Raises
    ------
    SceneError
        When the scene is not prepared with ``features`` (or its cache is stale), or has no
        questions.json.
    InputError
        For an unknown parser or a malformed questions.json.
    """
    from ..datagen.questions import read_questions
    from ..prepare import PreparedView, load_prepared
    from ..prepare.ask import answer_questions
    from ..reason.relations import get_relation_backend

    scene_dir = Path(scene_dir).absolute()
    get_relation_backend(relations)  # unknown names are the user's error, not every question's
    if questions is None:
        questions = read_questions(_questions_file(scene_dir))
    prepared = load_prepared(scene_dir, features, method)
    if prepared is None:
        raise SceneError(f"not prepared with {features} features (or the prepared result is "
                         f"stale); run 'clr3d prepare' or 'clr3d batch --stage prepare' first",
                         scene_dir)
    predicted = answer_questions(PreparedView(prepared), [q.question for q in questions],
                                 parser, relations)
    return [EvalRow(q.question, p, q.answer, int(q.family)) for q, p in zip(questions, predicted)]


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def eval_key(scene_dir: Path, cfg) -> dict[str, Any]:
    """The key current answers of ``scene_dir`` under the batch config ``cfg`` must carry."""
    from ..prepare.store import current_key, prepared_dir

    table = prepared_dir(scene_dir, cfg.features) / "prepared.json"
    built = table.stat().st_mtime_ns if table.is_file() else None  # a rebuilt cache is new
    return {"prepared": current_key(scene_dir, cfg.features, cfg.method),
            "prepared_mtime_ns": built, "parser": cfg.parser, "relations": cfg.relations,
            "questions_sha256": _sha256(_questions_file(scene_dir))}


def read_scene_eval(scene_dir: str | Path, cfg) -> list[EvalRow] | None:
    """The cached answers of a scene when they are current for ``cfg``, else None."""
    scene_dir = Path(scene_dir).absolute()
    path = eval_path(scene_dir, cfg.features, cfg.method, cfg.parser)
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get("format") != FORMAT or data.get("version") != VERSION:
            return None
        if data["key"] != eval_key(scene_dir, cfg):
            log.info("the answers in %s are stale", path)
            return None
        return [EvalRow(str(r[0]), str(r[1]), str(r[2]), int(r[3])) for r in data["rows"]]
    except (OSError, ValueError, KeyError, TypeError, IndexError, InputError) as exc:
        log.warning("ignoring unreadable answers %s (%s)", path, exc)
        return None


def write_scene_eval(scene_dir: str | Path, cfg, rows: list[EvalRow]) -> Path:
    """Keep ``rows`` with their key in the scene's eval file (atomically); returns its path."""
    scene_dir = Path(scene_dir).absolute()
    path = eval_path(scene_dir, cfg.features, cfg.method, cfg.parser)
    write_json(path, {"format": FORMAT, "version": VERSION, "key": eval_key(scene_dir, cfg),
                      "rows": [list(r) for r in rows]})
    return path


def scene_figures(rows: list[EvalRow]) -> dict[str, int]:
    """Questions and right answers of one scene."""
    return {"questions": len(rows), "correct": sum(r.predicted == r.answer for r in rows)}


def merge_evaluations(scene_dirs: list[Path], cfg) -> dict[str, Any]:
    """Accuracy per family (percent) over every scene with current answers.

    Returns ``{"questions", "scenes", "missing", "accuracy": {family name: %, "overall": %},
    "per_scene": {scene: {"questions", "correct"}}}``; ``missing`` lists the scenes without
    current answers (failed or not evaluated), which the accuracy leaves out.
    """
    from ..reason.baselines import accuracy_by_family

    rows: list[EvalRow] = []
    per_scene, missing = {}, []
    for d in scene_dirs:
        scene_rows = read_scene_eval(d, cfg)
        if scene_rows is None:
            missing.append(d.name)
            continue
        per_scene[d.name] = scene_figures(scene_rows)
        rows += scene_rows
    accuracy = ({k: round(v, 4) for k, v in accuracy_by_family(rows, [r.predicted for r in rows])
                 .items()} if rows else {})
    return {"features": cfg.features, "method": cfg.method, "parser": cfg.parser,
            "relations": cfg.relations, "questions": len(rows), "scenes": len(per_scene),
            "missing": missing, "accuracy": accuracy, "per_scene": per_scene}
