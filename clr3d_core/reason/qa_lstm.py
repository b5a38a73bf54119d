"""The "LSTM (question only)" baseline of the paper's Table 1: an answer from the question alone.

:class:`QuestionOnlyLSTM` reads the question's words (:func:`~.seq2seq_tokens.question_tokens`)
with a bidirectional LSTM and classifies its final states among the one-word answers of the
training split (yes/no, numbers, concept words) with a two-layer head. It never sees the scene,
so it measures how much of an answer the wording gives away: with the generator's bias control
(flat answers per template) it should stay far below the models that look.

Network: word embeddings (E) -> bidirectional LSTM (H/2 per direction) -> [h_fwd; h_bwd] (H)
-> Linear(H, H) + ReLU + dropout -> Linear(H, n_answers).

Weights ship as ``qa_lstm.pt`` + ``qa_lstm.json`` (found like the ``lseg`` weights:
``$CLR3D_QA_LSTM_WEIGHTS``, ``assets/models/`` of a checkout, ``share/clr3d/models/`` of an
installed wheel), made by ``clr3d train qa-baseline`` (:func:`train_and_score_qa`).
"""

from __future__ import annotations

import functools
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..jobs import CancelToken, Progress, check, report
from ..model_files import load_state, read_model_files, save_model_files
from ..options import option
from .seq2seq_model import BestWeights, optimiser_step
from .seq2seq_tokens import Vocabulary, question_tokens

log = logging.getLogger(__name__)

FORMAT = "clr3d-qa-lstm"
VERSION = 1
WEIGHTS_NAME = "qa_lstm.pt"
WEIGHTS_ENV = "CLR3D_QA_LSTM_WEIGHTS"
"""Environment variable naming other ``.pt`` weights for the question-only baseline."""


def shipped_qa_path() -> Path:
    """Where the shipped baseline weights are (see the module docstring)."""
    from ..features.lseg import shipped_weights_path

    return shipped_weights_path(WEIGHTS_NAME, WEIGHTS_ENV)


@dataclass(frozen=True)
class QAConfig:
    """Shape of the question-only network (saved beside its weights)."""

    embed: int = option(64, "Word embedding width E.")
    hidden: int = option(128, "LSTM state width H (H/2 per direction) and head width.")
    dropout: float = option(0.2, "Dropout on embeddings and the head while training.")

    def __post_init__(self) -> None:
        if self.embed < 1 or self.hidden < 2 or self.hidden % 2 or not 0 <= self.dropout < 1:
            raise InputError("QAConfig: embed >= 1, hidden even >= 2, dropout in [0, 1)")

    @classmethod
    def from_dict(cls, d: dict) -> "QAConfig":
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


@dataclass(frozen=True)
class QATrainConfig:
    """How the question-only baseline is trained."""

    epochs: int = option(15, "Passes over the training questions.")
    batch_size: int = option(64, "Questions per optimiser step.")
    lr: float = option(2e-3, "Peak learning rate (AdamW, cosine decay to 5%).")
    weight_decay: float = option(1e-4, "AdamW weight decay.")
    seed: int = option(0, "Seed of the initialisation and the batches.")
    min_count: int = option(2, "Question words seen fewer times are <unk>.")
    threads: int = option(1, "torch CPU threads.")
    max_minutes: float = option(0.0, "Stop after this many minutes (0: no limit).")
    model: QAConfig = option(QAConfig(), "The network's shape.")

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1 or not self.lr > 0 or self.threads < 0:
            raise InputError("QATrainConfig: epochs, batch_size, lr must be positive, "
                             "threads >= 0")


def _build(cfg: QAConfig, n_words: int, n_answers: int):
    from torch import nn

    class QuestionNet(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.embed = nn.Embedding(n_words, cfg.embed, padding_idx=0)
            self.lstm = nn.LSTM(cfg.embed, cfg.hidden // 2, batch_first=True,
                                bidirectional=True)
            self.head = nn.Sequential(nn.Linear(cfg.hidden, cfg.hidden), nn.ReLU(),
                                      nn.Dropout(cfg.dropout), nn.Linear(cfg.hidden, n_answers))
            self.drop = nn.Dropout(cfg.dropout)

        def forward(self, src, src_len):
            """src (B, S) int64 word ids, src_len (B,) -> logits (B, n_answers)."""
            import torch

            packed = nn.utils.rnn.pack_padded_sequence(self.drop(self.embed(src)),
                                                       src_len.cpu(), batch_first=True,
                                                       enforce_sorted=False)
            _, (h, _) = self.lstm(packed)
            return self.head(torch.cat([h[0], h[1]], -1))

    return QuestionNet()


def _pad(ids: list[list[int]]):
    import torch

    S = max(1, max(len(s) for s in ids))
    src = torch.zeros(len(ids), S, dtype=torch.long)
    for b, s in enumerate(ids):
        src[b, :len(s)] = torch.tensor(s, dtype=torch.long)
    return src, torch.tensor([max(1, len(s)) for s in ids])


class QuestionOnlyLSTM:
    """The question-only answerer; ``predict(question_text) -> answer word``.

    Parameters
    ----------
    cfg : the network's shape.
    vocab : the question words it knows.
    answers : the answer classes (the training split's answers).
    net : the network (None: freshly initialised).
    meta : what its weights file says (training figures).
    """

    def __init__(self, cfg: QAConfig, vocab: Vocabulary, answers: Sequence[str], net=None,
                 meta: dict[str, Any] | None = None) -> None:
        if not answers:
            raise InputError("the question-only baseline needs at least one answer class")
        self.cfg, self.vocab, self.answers = cfg, vocab, tuple(answers)
        self.net = net if net is not None else _build(cfg, len(vocab), len(self.answers))
        self.net.eval()
        self.meta = dict(meta or {})

    def _ids(self, question: str) -> list[int]:
        return self.vocab.ids(question_tokens(question)) if isinstance(question, str) else []

    def predict(self, question_text: str) -> str:
        """The most likely answer word for the question (an empty question gets one too)."""
        return self.predict_many([question_text])[0]

    def predict_many(self, questions: Sequence[str], batch_size: int = 256) -> list[str]:
        """Answers for many questions, in order."""
        import torch

        out: list[str] = []
        self.net.eval()
        with torch.no_grad():
            for start in range(0, len(questions), batch_size):
                src, src_len = _pad([self._ids(q) for q in questions[start:start + batch_size]])
                out += [self.answers[i] for i in self.net(src, src_len).argmax(-1).tolist()]
        return out

    def save(self, path: str | Path, figures: dict[str, Any] | None = None,
             overwrite: bool = False) -> tuple[Path, Path]:
        """Write the ``.pt`` state dict and the ``.json`` (config, vocabulary, answers, and the
        training ``figures`` under ``"training"``)."""
        meta = {"format": FORMAT, "version": VERSION, "config": asdict(self.cfg),
                "vocabulary": list(self.vocab.words), "answers": list(self.answers),
                "training": dict(figures or {})}
        self.meta = meta
        return save_model_files(self.net, path, meta, overwrite=overwrite)


def load_question_only_lstm(path: str | Path | None = None) -> QuestionOnlyLSTM:
    """Load baseline weights (None: the shipped ones, :func:`shipped_qa_path`).

    Raises :class:`InputError` naming the file when it is missing, of another kind or version,
    or does not match its ``.json``.
    """
    path = Path(path) if path is not None else shipped_qa_path()
    meta, state = read_model_files(path, FORMAT, VERSION)
    try:
        cfg = QAConfig.from_dict(meta["config"])
        vocab = Vocabulary(tuple(meta["vocabulary"]))
        answers = tuple(str(a) for a in meta["answers"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"baseline config is incomplete or malformed ({exc})",
                         path.with_suffix(".json")) from None
    model = QuestionOnlyLSTM(cfg, vocab, answers, meta=meta)
    load_state(model.net, state, path)
    model.net.eval()
    return model


@functools.lru_cache(maxsize=1)
def shipped_qa_lstm() -> QuestionOnlyLSTM:
    """The shipped baseline, loaded once per process."""
    path = shipped_qa_path()
    if not path.is_file():
        raise InputError("the question-only LSTM's weights are not installed; train them with "
                         "'clr3d train qa-baseline DATASET --out assets/models/qa_lstm.pt'", path)
    return load_question_only_lstm(path)


# --- training ----------------------------------------------------------------------------------

def train_qa_lstm(train, cfg: QATrainConfig | None = None, val=(),
                  progress: Progress | None = None, cancel: CancelToken | None = None
                  ) -> tuple[QuestionOnlyLSTM, dict[str, Any]]:
    """Train on questions (objects with ``question`` and ``answer``, e.g. generated
    :class:`~clr3d_core.datagen.questions.Question` s); keep the weights of the epoch with the
    best accuracy on ``val`` (the last epoch's when ``val`` is empty).

    Returns the model and its training figures.
    """
    import torch

    cfg = cfg or QATrainConfig()
    if not train:
        raise InputError("the question-only baseline needs training questions")
    t0 = time.perf_counter()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    words = [question_tokens(q.question) for q in train]
    vocab = Vocabulary.build(words, cfg.min_count)
    answers = sorted({q.answer for q in train})
    index = {a: i for i, a in enumerate(answers)}
    model = QuestionOnlyLSTM(cfg.model, vocab, answers)
    net = model.net
    ids = [vocab.ids(w) for w in words]
    labels = np.array([index[q.answer] for q in train])
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = math.ceil(len(train) / cfg.batch_size)
    total, step, history, stopped = cfg.epochs * steps_per_epoch, 0, [], ""
    best = BestWeights()
    for epoch in range(cfg.epochs):
        net.train()
        order = rng.permutation(len(train))
        losses = []
        for start in range(0, len(order), cfg.batch_size):
            check(cancel)
            batch = order[start:start + cfg.batch_size]
            lr = cfg.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * step / max(total, 1))))
            for g in opt.param_groups:
                g["lr"] = lr
            src, src_len = _pad([ids[i] for i in batch])
            loss = torch.nn.functional.cross_entropy(net(src, src_len),
                                                     torch.from_numpy(labels[batch]))
            losses.append(optimiser_step(net, opt, loss))
            step += 1
            report(progress, step, total, f"epoch {epoch + 1} loss {np.mean(losses):.3f}")
            if cfg.max_minutes and time.perf_counter() - t0 > 60 * cfg.max_minutes:
                stopped = "max_minutes"
                break
        entry: dict[str, Any] = {"epoch": epoch + 1, "loss": round(float(np.mean(losses)), 4)}
        if val:
            pred = model.predict_many([q.question for q in val])
            acc = 100.0 * float(np.mean([p == q.answer for p, q in zip(pred, val)]))
            entry["val_accuracy"] = round(acc, 2)
            best.offer(acc, net, epoch + 1)
        history.append(entry)
        log.info("epoch %d: %s", epoch + 1, entry)
        if stopped:
            break
    figures = {"train_questions": len(train), "answers": len(answers),
               "vocabulary": len(vocab), **best.finish(net, history, step, t0, stopped, cfg)}
    return model, figures


def train_and_score_qa(datasets: Sequence[str | Path], cfg: QATrainConfig | None = None,
                       progress: Progress | None = None, cancel: CancelToken | None = None
                       ) -> tuple[QuestionOnlyLSTM, dict[str, Any]]:
    """Train on the datasets' train split, select on val, and score the test split per family
    (:func:`~clr3d_core.reason.baselines.accuracy_by_family`) beside the Q-type baselines."""
    from .baselines import QTypeBaseline, accuracy_by_family
    from .seq2seq_train import dataset_questions

    train = dataset_questions(datasets, "train")
    val = dataset_questions(datasets, "val")
    test = dataset_questions(datasets, "test")
    model, figures = train_qa_lstm(train, cfg, val, progress, cancel)
    figures["datasets"] = [str(Path(d)) for d in datasets]
    figures["test_questions"] = len(test)
    if test:
        pred = model.predict_many([q.question for q in test])
        table = {"LSTM (question only)": accuracy_by_family(test, pred)}
        for mode in ("rand", "freq"):
            base = QTypeBaseline(mode).fit(train)
            table[f"Q-type ({mode}.)"] = accuracy_by_family(test, [base.predict(q)
                                                                   for q in test])
        figures["test_accuracy"] = {row: {k: round(v, 2) for k, v in acc.items()}
                                    for row, acc in table.items()}
    return model, figures
