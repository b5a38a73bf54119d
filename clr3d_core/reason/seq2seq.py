"""The LSTM sequence-to-sequence parser (the paper's parser): question words -> program tokens.

:class:`Seq2SeqParser` tokenises a question (:mod:`.seq2seq_tokens`), runs the attention
encoder-decoder with a copy pointer (:mod:`.seq2seq_model`) under greedy, grammar-constrained
decoding, reads the tokens back into a :class:`~clr3d_core.reason.program.Program` and
validates it. Concept words are copied from the question, so words never seen in training
("couch", "bedside table") are parsed like known ones. A question whose decode is not a valid
program raises :class:`~clr3d_core.reason.phrases.ParseError` with examples of what can be
asked, as the grammar parser does.

The shipped weights are ``parser_lstm.pt`` + ``parser_lstm.json`` (found like the ``lseg``
weights: ``$CLR3D_PARSER_WEIGHTS``, ``assets/models/`` of a checkout, ``share/clr3d/models/``
of an installed wheel), made by ``clr3d train parser`` (:mod:`.seq2seq_train`). The parser
registry lists this parser as ``"lstm"``.
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..model_files import load_state, read_model_files, save_model_files
from .phrases import ParseError
from .program import Program, ProgramError
from .seq2seq_model import Seq2SeqConfig, build_seq2seq, greedy_decode
from .seq2seq_tokens import STRUCTURAL_TOKENS, Vocabulary, question_tokens, tokens_to_program

log = logging.getLogger(__name__)

FORMAT = "clr3d-seq2seq-parser"
VERSION = 1
WEIGHTS_NAME = "parser_lstm.pt"
WEIGHTS_ENV = "CLR3D_PARSER_WEIGHTS"
"""Environment variable naming other ``.pt`` weights for the ``lstm`` parser."""


def shipped_parser_path() -> Path:
    """Where the shipped parser weights are (see the module docstring)."""
    from ..features.lseg import shipped_weights_path

    return shipped_weights_path(WEIGHTS_NAME, WEIGHTS_ENV)


class Seq2SeqParser:
    """An LSTM encoder-decoder parser; ``parser(question) -> Program``.

    Parameters
    ----------
    cfg : the network's shape.
    source_vocab : the question words the encoder knows (others are ``<unk>``).
    net : the network (None: freshly initialised, for training).
    meta : what the weights file says about itself (training figures), kept for reports.
    """

    def __init__(self, cfg: Seq2SeqConfig, source_vocab: Vocabulary, net=None,
                 meta: dict[str, Any] | None = None) -> None:
        self.cfg = cfg
        self.source_vocab = source_vocab
        self.net = net if net is not None else build_seq2seq(cfg, len(source_vocab))
        self.net.eval()
        self.meta = dict(meta or {})

    def __call__(self, question: str) -> Program:
        return self.parse(question)

    def parse(self, question: str) -> Program:
        """The program of one question; :class:`ParseError` if it cannot be parsed."""
        result = self.parse_many([question])[0]
        if isinstance(result, ParseError):
            raise result
        return result

    def parse_many(self, questions: list[str], batch_size: int = 128
                   ) -> list[Program | ParseError]:
        """Parse many questions in batches; a failure is returned (not raised) per question."""
        out: list[Program | ParseError | None] = [None] * len(questions)
        words = []
        for i, q in enumerate(questions):
            toks = question_tokens(q) if isinstance(q, str) else []
            if not toks:
                out[i] = ParseError(str(q), "the question is empty")
            words.append(toks)
        todo = [i for i in range(len(questions)) if out[i] is None]
        todo.sort(key=lambda i: len(words[i]))
        self.net.eval()
        for start in range(0, len(todo), batch_size):
            idx = todo[start:start + batch_size]
            decoded = greedy_decode(self.net, [self.source_vocab.ids(words[i]) for i in idx],
                                    self.cfg.max_tokens)
            for i, (tokens, finished) in zip(idx, decoded):
                out[i] = self._program(questions[i], words[i], tokens, finished)
        return out  # type: ignore[return-value]

    @staticmethod
    def _program(question: str, words: list[str], outputs: list, finished: bool
                 ) -> Program | ParseError:
        if not finished:
            return ParseError(question, "the LSTM parser did not produce a complete program")
        tokens = [words[t] if isinstance(t, int) else t for t in outputs]
        try:
            program = tokens_to_program(tokens)
            program.validate()
        except ProgramError as exc:
            return ParseError(question, f"the LSTM parser's reading is not a valid program "
                                        f"({exc})")
        return program

    # --- files ---------------------------------------------------------------------------------
    def save(self, path: str | Path, figures: dict[str, Any] | None = None,
             overwrite: bool = False) -> tuple[Path, Path]:
        """Write the ``.pt`` state dict and the ``.json`` (config, vocabularies, and the
        training ``figures`` under ``"training"``)."""
        from dataclasses import asdict

        meta = {"format": FORMAT, "version": VERSION, "config": asdict(self.cfg),
                "source_vocabulary": list(self.source_vocab.words),
                "output_tokens": list(STRUCTURAL_TOKENS), "training": dict(figures or {})}
        self.meta = meta
        return save_model_files(self.net, path, meta, overwrite=overwrite)


def load_parser(path: str | Path | None = None) -> Seq2SeqParser:
    """Load parser weights (None: the shipped ones, :func:`shipped_parser_path`).

    Raises
    ------
    InputError : a file is missing or is not parser weights of this version, or the weights
        do not match the network its ``.json`` describes (the message names the file).
    """
    path = Path(path) if path is not None else shipped_parser_path()
    meta, state = read_model_files(path, FORMAT, VERSION)
    meta_path = path.with_suffix(".json")
    try:
        cfg = Seq2SeqConfig.from_dict(meta["config"])
        vocab = Vocabulary(tuple(meta["source_vocabulary"]))
        tokens = tuple(meta["output_tokens"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"parser config is incomplete or malformed ({exc})", meta_path) from None
    parser = Seq2SeqParser(cfg, vocab, meta=meta)
    load_state(parser.net, onto_current_tokens(state, tokens, meta_path), path)
    parser.net.eval()
    return parser


def onto_current_tokens(state: dict, tokens: tuple[str, ...], meta_path: Path) -> dict:
    """The state dict of weights trained with output tokens ``tokens``, laid onto
    :data:`STRUCTURAL_TOKENS` by name (the token-indexed rows of ``tgt_embed`` and ``vocab``).

    Tokens added since the weights were trained (a new operator such as EQUAL) get a zero
    embedding and a vocabulary bias of -1e4, so these weights never produce them. A token of
    the weights that the code no longer has is an :class:`InputError` naming ``meta_path``.
    """
    import torch

    from .seq2seq_model import TOKEN_ID

    if tokens == STRUCTURAL_TOKENS:
        return state
    gone = [t for t in tokens if t not in TOKEN_ID]
    if gone:
        raise InputError(f"these parser weights were trained for operators or relations this "
                         f"version does not have ({', '.join(gone)}); retrain with 'clr3d "
                         f"train parser'", meta_path)
    rows = torch.tensor([TOKEN_ID[t] for t in tokens])
    out = dict(state)
    for key, fill in (("tgt_embed.weight", 0.0), ("vocab.weight", 0.0), ("vocab.bias", -1e4)):
        if key not in state or state[key].shape[0] != len(tokens):
            raise InputError(f"parser weights: {key} does not have one row per output token",
                             meta_path)
        old = state[key]
        new = torch.full((len(STRUCTURAL_TOKENS), *old.shape[1:]), fill, dtype=old.dtype)
        new[rows] = old
        out[key] = new
    return out


@functools.lru_cache(maxsize=1)
def shipped_parser() -> Seq2SeqParser:
    """The shipped parser, loaded once per process (the registry's ``"lstm"``)."""
    path = shipped_parser_path()
    if not path.is_file():
        raise InputError("the LSTM parser's weights are not installed; train them with 'clr3d "
                         "train parser DATASET --out assets/models/parser_lstm.pt' or use the "
                         "grammar parser", path)
    return load_parser(path)
