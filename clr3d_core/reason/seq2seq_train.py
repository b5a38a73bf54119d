"""Training and scoring the LSTM parser on generated (question, program) pairs.

Data (:func:`dataset_questions`, :func:`extra_questions`): the ``questions.json`` of one or more
datasets written by ``clr3d dataset`` (their ``split`` field says train/val/test), plus, where
asked, more questions generated on the *training* scenes' ground truth with other seeds (the same
templates with other slot fillings; test scenes are never used).

Augmentation, redrawn every epoch so that concept words generalise:

* *pseudo concepts*: with probability ``pseudo_concepts`` per question, every concept (the
  argument of FILTER, and of FILTER_ROOM with mode has/lacks; not room types) is replaced in both
  the question and the program by a made-up word of one to three parts ("the dovakin stand");
  made-up words are unknown to the encoder, like a user's new word;
* *word dropout*: each concept word of the question becomes ``<unk>`` with probability
  ``unk_concepts``, any other word with ``unk_words``.

The loss is the negative log of the probability of the right output, summed over all source
positions a concept word can be copied from. :func:`exact_accuracy` scores exact programs
(equal canonical trees) overall and per family; :func:`paraphrase_pairs` reads the hand-written
paraphrases kept with the tests.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..jobs import CancelToken, Progress, check, report
from ..options import option
from .lexicon import pluralize, singularize
from .program import Program, ProgramError, Step
from .seq2seq import Seq2SeqParser
from .seq2seq_model import TOKEN_ID, BestWeights, Seq2SeqConfig, optimiser_step
from .seq2seq_tokens import (BOS, EOS, STRUCTURAL_TOKENS, UNK, Vocabulary, copy_matches,
                             program_tokens, question_tokens)

log = logging.getLogger(__name__)


# --- data ---------------------------------------------------------------------------------------

def dataset_questions(datasets: Sequence[str | Path], split: str | None = None,
                      file: str = "questions.json"):
    """The questions of the datasets' ``questions.json`` (only those of ``split`` if given;
    ``file="questions_unseen.json"`` reads the "unseen concepts" variant).

    Raises :class:`InputError` naming a folder without the file.
    """
    from ..datagen.questions import read_questions

    out = []
    for d in datasets:
        path = Path(d) / file
        if not path.is_file():
            raise InputError(f"no {file} here: expected a dataset folder written by "
                             f"'clr3d dataset' (with questions)", Path(d))
        qs = read_questions(path)
        out += [q for q in qs if split is None or q.split == split]
    return out


def extra_questions(datasets: Sequence[str | Path], rounds: int, seed: int = 0):
    """``rounds`` more question sets per *training* scene, generated on its ground truth.

    Scene ``k`` of a dataset in round ``r`` uses seed ``seed * 7919 + 1000 * r + k + 1`` (never
    the seed its own questions were made with, which is the scene's seed).
    """
    from ..datagen.questions import generate_questions
    from ..scene.folder import SCENE_JSON
    from ..scene.ground_truth import read_ground_truth

    out = []
    if rounds <= 0:
        return out
    for d in datasets:
        splits_path = Path(d) / "splits.json"
        try:
            train = json.loads(splits_path.read_text())["train"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InputError(f"cannot read the train split ({exc})", splits_path) from None
        for k, scene_id in enumerate(sorted(train)):
            root = Path(d) / "scenes" / scene_id
            gt = read_ground_truth(root / SCENE_JSON, root)
            for r in range(rounds):
                out += generate_questions(gt, seed * 7919 + 1000 * (r + 1) + k + 1)
    return out


def paraphrase_pairs(path: str | Path) -> list[tuple[str, Program]]:
    """(question, program) pairs of a paraphrase file (``tests/data/paraphrases.json``:
    ``{"groups": [{"program": TEXT, "questions": [...]}, ...], "heldout": {"groups": [...]}}``;
    the held-out groups, if any, are included)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        groups = data["groups"] + data.get("heldout", {}).get("groups", [])
        return [(q, Program.from_text(g["program"])) for g in groups for q in g["questions"]]
    except (OSError, ValueError, KeyError, TypeError, ProgramError) as exc:
        raise InputError(f"not a paraphrase file ({exc})", path) from None


def exact_accuracy(parser, pairs: Sequence[tuple[str, Program, int | None]]) -> dict[str, Any]:
    """Percent of questions parsed to exactly their program, overall and per family.

    ``pairs``: (question, program, family or None). ``parser`` is a :class:`Seq2SeqParser`
    (batched) or any ``fn(question) -> Program``. Returns ``{"overall", "n", "failed",
    "by_family": {name: percent}}``; ``failed`` counts ParseErrors.
    """
    from ..datagen.templates import FAMILIES
    from .phrases import ParseError

    questions = [p[0] for p in pairs]
    if isinstance(parser, Seq2SeqParser):
        results = parser.parse_many(questions)
    else:
        results = []
        for q in questions:
            try:
                results.append(parser(q))
            except ParseError as exc:
                results.append(exc)
    right: dict[str, list[bool]] = defaultdict(list)
    failed = 0
    for (q, program, family), got in zip(pairs, results):
        ok = isinstance(got, Program) and got.same_as(program)
        failed += not isinstance(got, Program)
        right["overall"].append(ok)
        if family is not None:
            right[FAMILIES[family]].append(ok)
    pct = {k: round(100.0 * float(np.mean(v)), 2) for k, v in right.items()}
    return {"overall": pct.get("overall", 0.0), "n": len(pairs), "failed": failed,
            "by_family": {k: v for k, v in pct.items() if k != "overall"}}


# --- examples and augmentation ----------------------------------------------------------------

@dataclass(frozen=True)
class TrainConfig:
    """How the LSTM parser is trained."""

    epochs: int = option(10, "Passes over the training pairs.")
    batch_size: int = option(64, "Pairs per optimiser step.")
    lr: float = option(2e-3, "Peak learning rate (AdamW; cosine decay to 5% over the run, or "
                             "over max_minutes when that ends it sooner).")
    weight_decay: float = option(1e-4, "AdamW weight decay.")
    seed: int = option(0, "Seed of the initialisation, the batches and the augmentation.")
    extra_rounds: int = option(1, "More question sets generated per training scene (0: only the "
                                  "datasets' own questions).")
    pseudo_concepts: float = option(0.35, "Chance that a pair's concepts become made-up words.")
    unk_concepts: float = option(0.2, "Chance that a concept word of the question is <unk>.")
    unk_words: float = option(0.02, "Chance that any other question word is <unk>.")
    min_count: int = option(2, "Question words seen fewer times are not in the vocabulary.")
    max_minutes: float = option(0.0, "Stop after this many minutes (0: no limit).")
    threads: int = option(1, "torch CPU threads.")
    val_every: int = option(1, "Score exact programs on the val split every n epochs and keep "
                               "the best weights (0: keep the last).")
    model: Seq2SeqConfig = option(Seq2SeqConfig(), "The network's shape.")

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1 or not self.lr > 0:
            raise InputError("TrainConfig: epochs, batch_size and lr must be positive")
        for name in ("pseudo_concepts", "unk_concepts", "unk_words"):
            if not 0 <= getattr(self, name) <= 1:
                raise InputError(f"TrainConfig.{name} must be in [0, 1]")
        if self.extra_rounds < 0 or self.threads < 0 or self.val_every < 0:
            raise InputError("TrainConfig: extra_rounds, threads, val_every must be >= 0")


_ONSETS = ("b", "d", "f", "g", "k", "l", "m", "n", "p", "r", "t", "v", "z", "br", "st", "gl")
_VOWELS = ("a", "e", "i", "o", "u")
_CODAS = ("b", "d", "g", "k", "l", "m", "n", "p", "r", "t")


def pseudo_word(rng: np.random.Generator) -> str:
    """A made-up lower-case word whose plural is +s (ends in a plain consonant)."""
    n = int(rng.integers(1, 4))
    return "".join(rng.choice(_ONSETS) + rng.choice(_VOWELS) for _ in range(n)) + \
        str(rng.choice(_CODAS))


def _pseudo_concept(rng: np.random.Generator) -> str:
    n = int(rng.choice([1, 2, 3], p=[0.6, 0.3, 0.1]))
    return " ".join(pseudo_word(rng) for _ in range(n))


def _concept_args(program: Program) -> list[str]:
    """The replaceable concepts: FILTER's and FILTER_ROOM's (has/lacks) first argument."""
    out = []
    for s in program.steps:
        if s.op == "FILTER" or (s.op == "FILTER_ROOM" and s.args[1] != "type"):
            out.append(s.args[0])
    return sorted(set(out), key=lambda c: -len(c.split()))


def substitute_concepts(words: list[str], program: Program, mapping: dict[str, str]
                        ) -> tuple[list[str], Program]:
    """Replace concepts (keys) by new ones (values) in the question words and the program.

    A question span matches a concept when its words are the concept's, the last possibly in
    the plural; the replacement keeps the number (plural spans get :func:`pluralize`).
    """
    concepts = sorted(mapping, key=lambda c: -len(c.split()))
    out: list[str] = []
    i = 0
    while i < len(words):
        for c in concepts:
            cw = c.split()
            n = len(cw)
            span = words[i:i + n]
            if len(span) == n and span[:-1] == cw[:-1] and (span[-1] == cw[-1] or
                                                            singularize(span[-1]) == cw[-1]):
                new = mapping[c]
                out += (new if span[-1] == cw[-1] else pluralize(new)).split()
                i += n
                break
        else:
            out.append(words[i])
            i += 1
    steps = tuple(Step(s.op, s.inputs, tuple(mapping.get(a, a) if k == 0 and (
        s.op == "FILTER" or (s.op == "FILTER_ROOM" and s.args[1] != "type")) else a
        for k, a in enumerate(s.args))) for s in program.steps)
    return out, Program(steps)


@dataclass
class Example:
    """One training pair as ids: ``src`` (S,), decoder inputs ``tok`` (T,) (-1: copy) with
    ``copy_from`` (per step, positions fed back), and per output step the right classes."""

    src: list[int]
    tok: list[int]
    copy_from: list[list[int]]
    targets: list[list[int]]


def make_example(words: list[str], program: Program, vocab: Vocabulary,
                 rng: np.random.Generator | None = None, cfg: TrainConfig | None = None
                 ) -> Example | None:
    """The pair as an :class:`Example` (augmented when ``rng`` and ``cfg`` are given); None when
    a concept word of the program cannot be copied from the question."""
    if rng is not None and cfg is not None and rng.random() < cfg.pseudo_concepts:
        concepts = _concept_args(program)
        if concepts:
            words, program = substitute_concepts(
                words, program, {c: _pseudo_concept(rng) for c in concepts})
    tokens, is_concept = program_tokens(program)
    V = len(STRUCTURAL_TOKENS)
    tok, copy_from, targets = [TOKEN_ID[BOS]], [[]], []
    concept_pos: set[int] = set()
    for t, c in zip(tokens, is_concept):
        if c:
            pos = copy_matches(t, words)
            if not pos:
                return None
            concept_pos.update(pos)
            targets.append([V + p for p in pos])
            tok.append(-1)
            copy_from.append(pos)
        else:
            targets.append([TOKEN_ID[t]])
            tok.append(TOKEN_ID[t])
            copy_from.append([])
    targets.append([TOKEN_ID[EOS]])
    src = vocab.ids(words)
    if rng is not None and cfg is not None:
        unk = vocab.ids([UNK])[0]
        for i in range(len(src)):
            p = cfg.unk_concepts if i in concept_pos else cfg.unk_words
            if rng.random() < p:
                src[i] = unk
    return Example(src, tok, copy_from, targets)


def _batch(examples: list[Example]):
    """Padded tensors of a batch (see :func:`_loss`)."""
    import torch

    B = len(examples)
    S = max(len(e.src) for e in examples)
    T = max(len(e.tok) for e in examples)
    V = len(STRUCTURAL_TOKENS)
    src = np.zeros((B, S), np.int64)
    tok = np.zeros((B, T), np.int64)
    copy_w = np.zeros((B, T, S), np.float32)
    right = np.zeros((B, T, V + S), bool)
    valid = np.zeros((B, T), bool)
    for b, e in enumerate(examples):
        src[b, :len(e.src)] = e.src
        tok[b, :len(e.tok)] = e.tok
        for t, pos in enumerate(e.copy_from):
            if pos:
                copy_w[b, t, pos] = 1.0 / len(pos)
        rows = [t for t, classes in enumerate(e.targets) for _ in classes]
        right[b, rows, [c for classes in e.targets for c in classes]] = True
        valid[b, :len(e.targets)] = True
    src_len = torch.tensor([len(e.src) for e in examples])
    return (torch.from_numpy(src), src_len, torch.from_numpy(tok), torch.from_numpy(copy_w),
            torch.from_numpy(right), torch.from_numpy(valid))


def _loss(net, batch):
    import torch

    src, src_len, tok, copy_w, right, valid = batch
    logp = torch.log_softmax(net(src, src_len, tok, copy_w), -1)
    picked = torch.logsumexp(logp.masked_fill(~right, float("-inf")), -1)
    return -(picked[valid]).mean()


# --- training -----------------------------------------------------------------------------------

@dataclass
class TrainResult:
    parser: Seq2SeqParser
    figures: dict[str, Any]


def train_parser(train_pairs: Sequence[tuple[str, Program]], cfg: TrainConfig | None = None,
                 val_pairs: Sequence[tuple[str, Program, int | None]] = (),
                 progress: Progress | None = None, cancel: CancelToken | None = None
                 ) -> TrainResult:
    """Train a :class:`Seq2SeqParser` on (question, program) pairs.

    Parameters
    ----------
    train_pairs : training questions and their programs (duplicates of a question are dropped).
    cfg : the training settings.
    val_pairs : (question, program, family) scored every ``cfg.val_every`` epochs; the best
        weights are kept (the last ones when empty).
    progress : ``progress(step, total_steps, "loss ...")``.

    Raises
    ------
    InputError : no pair whose concept words can be copied from its question.
    """
    import torch

    cfg = cfg or TrainConfig()
    t0 = time.perf_counter()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    seen: dict[str, Program] = {}
    for q, p in train_pairs:
        seen.setdefault(q, p)
    pairs = [(question_tokens(q), p) for q, p in seen.items()]
    vocab = Vocabulary.build((w for w, _ in pairs), cfg.min_count)
    copyable = [(w, p) for w, p in pairs if make_example(w, p, vocab) is not None]
    if not copyable:
        raise InputError("no training pair whose concept words appear in its question")
    if len(copyable) < len(pairs):
        log.warning("%d of %d pairs skipped: a concept word of the program is not in the "
                    "question", len(pairs) - len(copyable), len(pairs))
    parser = Seq2SeqParser(cfg.model, vocab)
    net = parser.net
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = math.ceil(len(copyable) / cfg.batch_size)
    total = cfg.epochs * steps_per_epoch
    step, losses, history = 0, [], []
    best = BestWeights()
    stopped = ""
    for epoch in range(cfg.epochs):
        net.train()
        order = rng.permutation(len(copyable))
        examples = [make_example(*copyable[i], vocab, rng, cfg) for i in order]
        examples = [e for e in examples if e is not None]
        # batches of similar length (less padding), in random order
        examples.sort(key=lambda e: len(e.tok) + 0.1 * rng.random())
        chunks = [examples[i:i + cfg.batch_size] for i in range(0, len(examples),
                                                                  cfg.batch_size)]
        epoch_loss = []
        for k in rng.permutation(len(chunks)):
            check(cancel)
            frac = step / max(total, 1)
            if cfg.max_minutes:  # the decay ends with the clock when that comes first
                frac = max(frac, (time.perf_counter() - t0) / (60 * cfg.max_minutes))
            lr = cfg.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * min(frac, 1.0))))
            for g in opt.param_groups:
                g["lr"] = lr
            loss = _loss(net, _batch(chunks[k]))
            epoch_loss.append(optimiser_step(net, opt, loss))
            step += 1
            report(progress, step, total, f"epoch {epoch + 1} loss {np.mean(epoch_loss):.3f}")
            if cfg.max_minutes and time.perf_counter() - t0 > 60 * cfg.max_minutes:
                stopped = "max_minutes"
                break
        losses.append(float(np.mean(epoch_loss)))
        entry: dict[str, Any] = {"epoch": epoch + 1, "loss": round(losses[-1], 4)}
        if val_pairs and cfg.val_every and ((epoch + 1) % cfg.val_every == 0 or stopped
                                            or epoch == cfg.epochs - 1):
            net.eval()
            acc = exact_accuracy(parser, val_pairs)["overall"]
            entry["val_exact"] = acc
            best.offer(acc, net, epoch + 1)
        history.append(entry)
        log.info("epoch %d: %s", epoch + 1, entry)
        if stopped:
            break
    figures = {
        "train_pairs": len(copyable), "skipped_pairs": len(pairs) - len(copyable),
        "source_vocabulary": len(vocab), "final_loss": round(losses[-1], 4),
        **best.finish(net, history, step, t0, stopped, cfg)}
    return TrainResult(parser, figures)


def question_pairs(questions) -> list[tuple[str, Program, int]]:
    """(question, program, family) of generated questions."""
    return [(q.question, q.program, q.family) for q in questions]


def train_and_score(datasets: Sequence[str | Path], cfg: TrainConfig | None = None,
                    paraphrases: str | Path | None = None, max_val: int = 400,
                    progress: Progress | None = None, cancel: CancelToken | None = None
                    ) -> TrainResult:
    """Train on the datasets' train split (plus ``cfg.extra_rounds`` generated sets), keep the
    best weights on (up to ``max_val`` questions of) the val split, and score exact programs on
    the test split, its "unseen concepts" variant and the ``paraphrases`` file, beside the
    grammar parser on the same questions (the reference). The figures go in the result."""
    from .grammar import parse as grammar_parse

    cfg = cfg or TrainConfig()
    t0 = time.perf_counter()
    own = dataset_questions(datasets, "train")
    extra = extra_questions(datasets, cfg.extra_rounds, cfg.seed)
    val = dataset_questions(datasets, "val")
    rng = np.random.default_rng(cfg.seed)
    if len(val) > max_val:
        val = [val[i] for i in sorted(rng.choice(len(val), max_val, replace=False))]
    log.info("%d train questions + %d generated (%.1f s)", len(own), len(extra),
             time.perf_counter() - t0)
    result = train_parser([(q.question, q.program) for q in own + extra], cfg,
                          question_pairs(val), progress, cancel)
    figures = result.figures
    figures.update({"datasets": [str(Path(d)) for d in datasets],
                    "dataset_train_questions": len(own), "generated_train_questions": len(extra),
                    "val_questions": len(val)})
    scores: dict[str, Any] = {}
    sets = {"test": question_pairs(dataset_questions(datasets, "test"))}
    try:
        sets["test_unseen"] = question_pairs(dataset_questions(datasets, "test",
                                                               "questions_unseen.json"))
    except InputError as exc:
        log.warning("no unseen-concepts split scored: %s", exc)
    if paraphrases:
        sets["paraphrases"] = [(q, p, None) for q, p in paraphrase_pairs(paraphrases)]
    for name, pairs in sets.items():
        check(cancel)
        scores[name] = {"lstm": exact_accuracy(result.parser, pairs),
                        "grammar": exact_accuracy(grammar_parse, pairs)}
        log.info("%s: lstm %.2f %%, grammar %.2f %% exact of %d", name,
                 scores[name]["lstm"]["overall"], scores[name]["grammar"]["overall"],
                 len(pairs))
    figures["exact_program_accuracy"] = scores
    figures["total_seconds"] = round(time.perf_counter() - t0, 1)
    return result
