"""The LSTM encoder-decoder of the seq2seq parser, its constrained greedy decoding, and the
weights-file format shared with the question-only baseline.

Network (:class:`Seq2SeqConfig`, built by :func:`build_seq2seq`), after the paper's parser (an
LSTM encoder-decoder with attention) with a pointer for concept words:

* encoder: word embeddings (E) -> one bidirectional LSTM layer, H/2 per direction, plus a
  linear map of the embedding itself (so attention sees the word beside its context); states
  ``enc (B, S, H)``; the decoder starts from a linear map of the mean encoder state;
* decoder: an LSTM (H) over the embeddings of the previous output; a copied word is fed back as
  a linear map of the encoder state(s) it was copied from (its position carries its meaning);
* attention (Luong "general"): ``softmax_i(enc_i . W_a h_t)``; ``o_t = tanh(W_o [h_t; ctx_t])``;
* output: one softmax over ``V + S`` classes — the V structural tokens
  (:data:`~clr3d_core.reason.seq2seq_tokens.STRUCTURAL_TOKENS`) and a copy of each of the S
  source positions (score ``enc_i . W_c o_t``). Concept words are only ever copied, so a word
  the encoder never saw (an ``<unk>``) is parsed like a known one.

Decoding (:func:`greedy_decode`) is greedy under the program-token grammar: at each step only
tokens that can continue a well-formed program are allowed (an operator where a node starts, its
``[`` when it takes arguments, copies inside a concept argument, words of the right kind in a
closed argument, a ``)`` once the operator has a valid number of inputs). Types are checked
afterwards by :meth:`Program.validate`.

Weights files: a ``.pt`` state dict and a ``.json`` beside it with ``format``, ``version``, the
config and the vocabularies (:mod:`clr3d_core.model_files`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, fields
from typing import Any

from ..errors import InputError
from ..options import option
from .operators import OPERATORS
from .seq2seq_tokens import ARG_WORDS, BOS, EOS, STRUCTURAL_TOKENS

log = logging.getLogger(__name__)

TOKEN_ID = {t: i for i, t in enumerate(STRUCTURAL_TOKENS)}


@dataclass(frozen=True)
class Seq2SeqConfig:
    """Shape of the parser network (saved beside its weights)."""

    embed: int = option(64, "Word embedding width E (question words and program tokens).")
    hidden: int = option(128, "Decoder LSTM width H; the encoder has H/2 per direction.")
    dropout: float = option(0.1, "Dropout on embeddings and attention outputs while training.")
    max_tokens: int = option(160, "Most program tokens one decode may produce.")

    def __post_init__(self) -> None:
        if self.embed < 1 or self.hidden < 2 or self.hidden % 2:
            raise InputError(f"Seq2SeqConfig: embed must be >= 1 and hidden even and >= 2, got "
                             f"{self.embed}, {self.hidden}")
        if not 0 <= self.dropout < 1 or self.max_tokens < 4:
            raise InputError("Seq2SeqConfig: dropout must be in [0, 1), max_tokens >= 4")

    @classmethod
    def from_dict(cls, d: dict) -> "Seq2SeqConfig":
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


def build_seq2seq(cfg: Seq2SeqConfig, n_source_words: int):
    """The parser network (a ``torch.nn.Module``, see the module docstring)."""
    import torch
    from torch import nn

    n_out = len(STRUCTURAL_TOKENS)
    E, H = cfg.embed, cfg.hidden

    class Seq2Seq(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.src_embed = nn.Embedding(n_source_words, E, padding_idx=0)
            self.encoder = nn.LSTM(E, H // 2, batch_first=True, bidirectional=True)
            self.skip = nn.Linear(E, H, bias=False)
            self.bridge = nn.Linear(H, 2 * H)
            self.tgt_embed = nn.Embedding(n_out, E, padding_idx=0)
            self.copy_in = nn.Linear(H, E)
            self.decoder = nn.LSTM(E, H, batch_first=True)
            self.attn = nn.Linear(H, H, bias=False)
            self.out = nn.Linear(2 * H, H)
            self.vocab = nn.Linear(H, n_out)
            self.copy = nn.Linear(H, H, bias=False)
            self.drop = nn.Dropout(cfg.dropout)

        def encode(self, src, src_len):
            """src (B, S) int64, src_len (B,) -> enc (B, S, H), mask (B, S), state."""
            mask = src != 0
            x = self.drop(self.src_embed(src))
            packed = nn.utils.rnn.pack_padded_sequence(x, src_len.cpu(), batch_first=True,
                                                       enforce_sorted=False)
            enc, _ = self.encoder(packed)
            enc, _ = nn.utils.rnn.pad_packed_sequence(enc, batch_first=True,
                                                      total_length=src.shape[1])
            enc = enc + self.skip(x)  # the word itself, beside its context
            mean = (enc * mask[..., None]).sum(1) / src_len[:, None].clamp(min=1)
            h0, c0 = torch.tanh(self.bridge(mean)).chunk(2, dim=-1)
            return enc, mask, (h0[None].contiguous(), c0[None].contiguous())

        def inputs(self, tok, copy_w, enc):
            """Decoder inputs (B, T, E): token embeddings, or copied states for tok < 0."""
            emb = self.tgt_embed(tok.clamp(min=0))
            copied = self.copy_in(torch.bmm(copy_w, enc))
            return self.drop(torch.where((tok < 0)[..., None], copied, emb))

        def one_step(self, x, state):
            """One decoder LSTM step, x (B, 1, E), written out: a whole ``nn.LSTM`` call per
            token costs ~10x more on a CPU, and decoding is token by token."""
            d = self.decoder
            h0, c0 = state[0][0], state[1][0]
            gates = (torch.nn.functional.linear(x[:, 0], d.weight_ih_l0, d.bias_ih_l0)
                     + torch.nn.functional.linear(h0, d.weight_hh_l0, d.bias_hh_l0))
            i, f, g, o = gates.chunk(4, -1)
            c = torch.sigmoid(f) * c0 + torch.sigmoid(i) * torch.tanh(g)
            h = torch.sigmoid(o) * torch.tanh(c)
            return h[:, None], (h[None], c[None])

        def step(self, x, state, enc, mask):
            """x (B, T, E) -> logits (B, T, V + S), new state."""
            if x.shape[1] == 1 and not self.training:
                h, state = self.one_step(x, state)
            else:
                h, state = self.decoder(x, state)
            score = torch.bmm(self.attn(h), enc.transpose(1, 2))
            score = score.masked_fill(~mask[:, None, :], float("-inf"))
            ctx = torch.bmm(torch.softmax(score, -1), enc)
            o = self.drop(torch.tanh(self.out(torch.cat([h, ctx], -1))))
            copy = torch.bmm(self.copy(o), enc.transpose(1, 2))
            copy = copy.masked_fill(~mask[:, None, :], float("-inf"))
            return torch.cat([self.vocab(o), copy], -1), state

        def forward(self, src, src_len, tok, copy_w):
            """Teacher forcing: previous outputs ``tok`` (B, T) (-1: a copy, whose source
            weights are ``copy_w`` (B, T, S)) -> logits (B, T, V + S)."""
            enc, mask, state = self.encode(src, src_len)
            logits, _ = self.step(self.inputs(tok, copy_w, enc), state, enc, mask)
            return logits

    return Seq2Seq()


# --- constrained greedy decoding ---------------------------------------------------------------

_OP_IDS = [TOKEN_ID[o] for o in OPERATORS]


class _Grammar:
    """Which tokens may come next in a program token sequence (see the module docstring)."""

    def __init__(self) -> None:
        # frame: [op, phase, arg index, words in arg, args, n inputs]
        self.stack: list[list[Any]] = []
        self.done = False
        self.started = False

    def allowed(self) -> tuple[list[int], bool]:
        """(structural token ids, whether a copy is allowed)."""
        if self.done:
            return [TOKEN_ID[EOS]], False
        if not self.stack:
            return _OP_IDS, False
        op, phase, k, n_words, args, n_in = self.stack[-1]
        kinds = OPERATORS[op].arg_kinds
        if phase == "op":
            return [TOKEN_ID["[" if kinds else "("]], False
        if phase == "args":
            end = [TOKEN_ID["," if k < len(kinds) - 1 else "]"]]
            if kinds[k] == "concept":
                return (end if n_words else []), True
            if n_words == 0:
                return [TOKEN_ID[w] for w in ARG_WORDS[kinds[k]]], False
            return end, False
        if phase == "after_args":
            return [TOKEN_ID["("]], False
        counts = self._input_counts(op, args)
        ids = list(_OP_IDS) if n_in < max(counts, default=0) else []
        if n_in in counts:
            ids.append(TOKEN_ID[")"])
        return ids, False

    @staticmethod
    def _input_counts(op: str, args: list[str]) -> set[int]:
        try:
            return {len(t) for t in OPERATORS[op].signature(tuple(args))}
        except (KeyError, IndexError, InputError):
            return set()

    def feed(self, token: str, is_copy: bool) -> None:
        if not self.stack:
            self.stack.append([token, "op", 0, 0, [], 0])
            return
        f = self.stack[-1]
        if is_copy:
            f[3] += 1
            f[4] = f[4][:f[2]] + ["concept"]
        elif f[1] == "op":
            f[1] = "args" if token == "[" else "children"
        elif f[1] == "args":
            if token == ",":
                f[2], f[3] = f[2] + 1, 0
            elif token == "]":
                f[1] = "after_args"
            else:
                f[3] += 1
                f[4] = f[4][:f[2]] + [token]
        elif f[1] == "after_args":
            f[1] = "children"
        elif token == ")":
            self.stack.pop()
            if self.stack:
                self.stack[-1][5] += 1
            else:
                self.done = True
        else:
            self.stack.append([token, "op", 0, 0, [], 0])


def greedy_decode(net, sources: list[list[int]], max_tokens: int
                  ) -> list[tuple[list[str | int], bool]]:
    """Greedy, grammar-constrained decoding of a batch of encoded questions.

    Parameters
    ----------
    net : a :func:`build_seq2seq` network (eval mode).
    sources : per question, its source word ids (length S_b >= 1).
    max_tokens : decoding stops (unfinished) after this many tokens.

    Returns
    -------
    Per question, the outputs — a structural token (str) or a copied source position (int) —
    and whether the sequence finished (reached ``<eos>``).
    """
    import torch

    B = len(sources)
    S = max(len(s) for s in sources)
    src = torch.zeros(B, S, dtype=torch.long)
    for b, s in enumerate(sources):
        src[b, :len(s)] = torch.tensor(s)
    src_len = torch.tensor([len(s) for s in sources])
    V = len(STRUCTURAL_TOKENS)
    grammars = [_Grammar() for _ in range(B)]
    outputs: list[list[str | int]] = [[] for _ in range(B)]
    finished = [False] * B  # stopped: at <eos>, or stuck (then grammars[b].done is False)
    with torch.inference_mode():
        enc, mask, state = net.encode(src, src_len)
        tok = torch.full((B, 1), TOKEN_ID[BOS], dtype=torch.long)
        copy_w = torch.zeros(B, 1, S)
        for _ in range(max_tokens + 1):
            logits, state = net.step(net.inputs(tok, copy_w, enc), state, enc, mask)
            logits = logits[:, 0]
            allow = torch.zeros(B, V + S, dtype=torch.bool)
            for b, g in enumerate(grammars):
                ids, can_copy = g.allowed()
                if not ids and not can_copy:  # no well-formed continuation: give up
                    finished[b] = True
                    ids = [TOKEN_ID[EOS]]
                allow[b, ids] = True
                if can_copy:
                    allow[b, V:V + len(sources[b])] = True
            choice = logits.masked_fill(~allow, float("-inf")).argmax(-1).tolist()
            tok = torch.zeros(B, 1, dtype=torch.long)
            copy_w = torch.zeros(B, 1, S)
            for b, c in enumerate(choice):
                if finished[b]:
                    continue
                if c >= V:
                    outputs[b].append(c - V)
                    grammars[b].feed("", True)
                    tok[b, 0] = -1
                    copy_w[b, 0, c - V] = 1.0
                elif c == TOKEN_ID[EOS]:
                    finished[b] = True
                else:
                    outputs[b].append(STRUCTURAL_TOKENS[c])
                    grammars[b].feed(STRUCTURAL_TOKENS[c], False)
                    tok[b, 0] = c
            if all(finished):
                break
    return [(out, g.done and f) for out, g, f in zip(outputs, grammars, finished)]


# --- weights files -----------------------------------------------------------------------------

class BestWeights:
    """A copy of the weights of the best-scoring epoch so far, put back by :meth:`restore`."""

    def __init__(self) -> None:
        self.score = float("-inf")
        self.state: dict | None = None
        self.epoch = 0

    def offer(self, score: float, net, epoch: int) -> None:
        """Keep ``net``'s weights if ``score`` beats every earlier one (``epoch`` from 1)."""
        import copy

        if score > self.score:
            self.score, self.state, self.epoch = score, copy.deepcopy(net.state_dict()), epoch

    def restore(self, net) -> None:
        """Load the kept weights into ``net`` (nothing when none was offered)."""
        if self.state is not None:
            net.load_state_dict(self.state)

    def best_epoch(self, epochs_run: int) -> int:
        """The kept epoch, or the last one when none was offered."""
        return self.epoch or epochs_run

    def finish(self, net, history: list, steps: int, started: float, stopped: str,
               cfg) -> dict[str, Any]:
        """Put the kept weights back into ``net``, switch it to eval mode, and return the figures
        every trainer reports: ``steps``, ``epochs_run``, ``history``, ``best_epoch``,
        ``train_seconds`` (since ``started``, a ``time.perf_counter()`` value), ``parameters``,
        ``stopped`` ("epochs" when ``stopped`` is empty) and ``train_config`` (the dataclass
        ``cfg`` as a dict)."""
        self.restore(net)
        net.eval()
        return {"steps": steps, "epochs_run": len(history), "history": history,
                "best_epoch": self.best_epoch(len(history)),
                "train_seconds": round(time.perf_counter() - started, 1),
                "parameters": int(sum(p.numel() for p in net.parameters())),
                "stopped": stopped or "epochs", "train_config": asdict(cfg)}


def optimiser_step(net, opt, loss, max_grad_norm: float = 1.0) -> float:
    """One optimiser step on ``loss`` (gradients clipped to ``max_grad_norm``); its value."""
    import torch

    opt.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(net.parameters(), max_grad_norm)
    opt.step()
    return float(loss.item())


