"""The ``openclip`` extractor: dense features of a CLIP ViT from a local checkpoint, in pure torch.

The PyPI ``open_clip_torch`` package imports torchvision, which does not import beside this
torch, and no registry ships CLIP weights, so this module runs a CLIP Vision Transformer forward
pass itself from a user-supplied state dict in the OpenAI / OpenCLIP key layout::

    visual.conv1.weight (W, 3, P, P)      visual.class_embedding (W,)
    visual.positional_embedding (G*G+1, W) visual.ln_pre.{weight,bias}
    visual.transformer.resblocks.N.{ln_1, attn.in_proj_weight, attn.in_proj_bias,
        attn.out_proj, ln_2, mlp.c_fc, mlp.c_proj}.{weight,bias}
    visual.ln_post.{weight,bias}           visual.proj (W, E)
    token_embedding.weight (V, Wt)         positional_embedding (C, Wt)
    transformer.resblocks.N.(as above)     ln_final.{weight,bias}   text_projection (Wt, E)

(an OpenCLIP training checkpoint ``{"state_dict": {"module.…": …}}`` is accepted too). Shapes are
read from the tensors; attention heads are width / 64 as in CLIP unless given.

Dense features: the image is resized to the model's input size, and the patch tokens of the last
block go through ``ln_post`` and the visual projection (the class token's path), then are
L2-normalised: an (G, G, E) map, G = input size / patch size. Text: CLIP's byte-level BPE
tokenizer (the merges file, e.g. ``bpe_simple_vocab_16e6.txt.gz``, must be given — it is not
in the state dict) and the causal text transformer; the embedding is the end-of-text token's
feature through the text projection, L2-normalised.

Checkpoints are read with ``torch.load(weights_only=True)``; TorchScript archives (OpenAI's
original ``.pt`` files) are refused with a hint to save their ``state_dict()`` first.
"""

from __future__ import annotations

import gzip
import html
import logging
import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import InputError
from .extractors import check_image

log = logging.getLogger(__name__)

CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)
SOT, EOT = "<|startoftext|>", "<|endoftext|>"
ACTIVATIONS = ("quick_gelu", "gelu")


@dataclass(frozen=True)
class ClipShapes:
    """Sizes of a CLIP ViT, as read from (or used to make) its state dict."""

    embed_dim: int
    image_size: int
    patch_size: int
    vision_width: int
    vision_layers: int
    vision_heads: int
    context_length: int
    vocab_size: int
    text_width: int
    text_layers: int
    text_heads: int

    @property
    def grid(self) -> int:
        return self.image_size // self.patch_size


def _layers(sd: dict, prefix: str) -> int:
    pat = re.compile(re.escape(prefix) + r"(\d+)\.")
    found = {int(m.group(1)) for k in sd for m in [pat.match(k)] if m}
    return max(found) + 1 if found else 0


def shapes_of(sd: dict, vision_heads: int | None = None,
              text_heads: int | None = None) -> ClipShapes:
    """Read :class:`ClipShapes` from a state dict (InputError naming a missing key)."""
    need = ("visual.conv1.weight", "visual.positional_embedding", "visual.proj",
            "token_embedding.weight", "positional_embedding", "ln_final.weight",
            "text_projection")
    for k in need:
        if k not in sd:
            raise InputError(f"not a CLIP ViT state dict: no {k!r}")
    vw, _, patch, _ = sd["visual.conv1.weight"].shape
    grid = int(round(np.sqrt(sd["visual.positional_embedding"].shape[0] - 1)))
    tw = sd["ln_final.weight"].shape[0]
    return ClipShapes(
        embed_dim=int(sd["visual.proj"].shape[1]), image_size=int(grid * patch),
        patch_size=int(patch), vision_width=int(vw),
        vision_layers=_layers(sd, "visual.transformer.resblocks."),
        vision_heads=int(vision_heads or max(vw // 64, 1)),
        context_length=int(sd["positional_embedding"].shape[0]),
        vocab_size=int(sd["token_embedding.weight"].shape[0]), text_width=int(tw),
        text_layers=_layers(sd, "transformer.resblocks."),
        text_heads=int(text_heads or max(tw // 64, 1)))


def init_clip_state_dict(shapes: ClipShapes, seed: int = 0) -> dict:
    """A randomly initialised CLIP ViT state dict of ``shapes`` (for tests and examples)."""
    import torch

    g = torch.Generator().manual_seed(seed)

    def rnd(*shape, scale=0.02):
        return torch.randn(*shape, generator=g) * scale

    def blocks(prefix: str, w: int, n: int) -> dict:
        out = {}
        for i in range(n):
            p = f"{prefix}{i}."
            out.update({p + "ln_1.weight": torch.ones(w), p + "ln_1.bias": torch.zeros(w),
                        p + "attn.in_proj_weight": rnd(3 * w, w),
                        p + "attn.in_proj_bias": torch.zeros(3 * w),
                        p + "attn.out_proj.weight": rnd(w, w),
                        p + "attn.out_proj.bias": torch.zeros(w),
                        p + "ln_2.weight": torch.ones(w), p + "ln_2.bias": torch.zeros(w),
                        p + "mlp.c_fc.weight": rnd(4 * w, w),
                        p + "mlp.c_fc.bias": torch.zeros(4 * w),
                        p + "mlp.c_proj.weight": rnd(w, 4 * w),
                        p + "mlp.c_proj.bias": torch.zeros(w)})
        return out

    s, vw, tw = shapes, shapes.vision_width, shapes.text_width
    sd = {"visual.conv1.weight": rnd(vw, 3, s.patch_size, s.patch_size),
          "visual.class_embedding": rnd(vw),
          "visual.positional_embedding": rnd(s.grid ** 2 + 1, vw),
          "visual.ln_pre.weight": torch.ones(vw), "visual.ln_pre.bias": torch.zeros(vw),
          "visual.ln_post.weight": torch.ones(vw), "visual.ln_post.bias": torch.zeros(vw),
          "visual.proj": rnd(vw, s.embed_dim, scale=vw ** -0.5),
          "token_embedding.weight": rnd(s.vocab_size, tw),
          "positional_embedding": rnd(s.context_length, tw, scale=0.01),
          "ln_final.weight": torch.ones(tw), "ln_final.bias": torch.zeros(tw),
          "text_projection": rnd(tw, s.embed_dim, scale=tw ** -0.5),
          "logit_scale": torch.tensor(float(np.log(1 / 0.07)))}
    sd.update(blocks("visual.transformer.resblocks.", vw, s.vision_layers))
    sd.update(blocks("transformer.resblocks.", tw, s.text_layers))
    return sd


def load_clip_state_dict(path: str | Path) -> dict:
    """Read a CLIP checkpoint (``torch.load(weights_only=True)``) as a flat float32 state dict."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise InputError("CLIP checkpoint not found", path)
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - report any unreadable file to the user
        hint = (" (a TorchScript archive? load it once with torch.jit.load and save its "
                "state_dict())") if "TorchScript" in str(exc) or "archive" in str(exc) else ""
        raise InputError(f"unreadable CLIP checkpoint ({type(exc).__name__}){hint}", path) \
            from exc
    if isinstance(obj, dict) and "state_dict" in obj and isinstance(obj["state_dict"], dict):
        obj = obj["state_dict"]
    if not isinstance(obj, dict):
        raise InputError("a CLIP checkpoint must hold a state dict", path)
    sd = {}
    for k, v in obj.items():
        if isinstance(v, torch.Tensor):
            sd[k[len("module."):] if k.startswith("module.") else k] = v.float()
    return sd


# ---------------------------------------------------------------------------------------------
# tokenizer


@lru_cache(maxsize=1)
def bytes_to_unicode() -> dict[int, str]:
    """CLIP/GPT-2's reversible map from the 256 byte values to printable unicode characters."""
    keep = list(range(ord("!"), ord("~") + 1)) + list(range(ord("¡"), ord("¬") + 1)) + \
        list(range(ord("®"), ord("ÿ") + 1))
    chars = keep[:]
    n = 0
    for b in range(256):
        if b not in keep:
            keep.append(b)
            chars.append(256 + n)
            n += 1
    return dict(zip(keep, (chr(c) for c in chars)))


class ClipTokenizer:
    """CLIP's byte-level BPE tokenizer from a merges file (one ``a b`` merge per line, an
    optional ``#version`` first line; ``.gz`` accepted).

    max_merges : use only the first this many merges (CLIP: 49152 - 256 - 2).
    """

    def __init__(self, bpe_path: str | Path, max_merges: int | None = None) -> None:
        path = Path(bpe_path)
        if not path.is_file():
            raise InputError("BPE merges file not found", path)
        opener = gzip.open if path.suffix == ".gz" else open
        try:
            with opener(path, "rt", encoding="utf-8") as f:
                lines = f.read().split("\n")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"unreadable BPE merges file ({exc})", path) from exc
        merges = [tuple(ln.split()) for ln in lines if ln.strip() and not ln.startswith("#")]
        if any(len(m) != 2 for m in merges):
            raise InputError("every line of a BPE merges file must hold two symbols", path)
        merges = merges[:max_merges] if max_merges is not None else merges
        base = list(bytes_to_unicode().values())
        vocab = base + [b + "</w>" for b in base] + ["".join(m) for m in merges] + [SOT, EOT]
        self.encoder = {t: i for i, t in enumerate(vocab)}
        self.ranks = {m: i for i, m in enumerate(merges)}
        self.sot, self.eot = self.encoder[SOT], self.encoder[EOT]
        self.byte_map = bytes_to_unicode()
        try:
            import regex

            self._pat = regex.compile(r"<\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|"
                                      r"'d|[\p{L}]+|[\p{N}]|[^\s\p{L}\p{N}]+", regex.IGNORECASE)
        except ImportError:  # the stdlib approximation of the same classes
            self._pat = re.compile(r"<\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|"
                                   r"'d|[^\W\d_]+|\d|[^\s\w]+|_+", re.IGNORECASE)
        self._cache: dict[str, list[str]] = {}

    @property
    def vocab_size(self) -> int:
        return len(self.encoder)

    def _bpe(self, token: str) -> list[str]:
        if token in self._cache:
            return self._cache[token]
        word = list(token[:-1]) + [token[-1] + "</w>"]
        while len(word) > 1:
            pairs = [(self.ranks.get((a, b), np.inf), i) for i, (a, b) in
                     enumerate(zip(word, word[1:]))]
            rank, at = min(pairs)
            if rank == np.inf:
                break
            first, second = word[at], word[at + 1]
            merged, i = [], 0
            while i < len(word):
                if i < len(word) - 1 and word[i] == first and word[i + 1] == second:
                    merged.append(first + second)
                    i += 2
                else:
                    merged.append(word[i])
                    i += 1
            word = merged
        self._cache[token] = word
        return word

    def encode(self, text: str) -> list[int]:
        text = " ".join(html.unescape(html.unescape(text)).split()).lower()
        ids = []
        for tok in self._pat.findall(text):
            chars = "".join(self.byte_map[b] for b in tok.encode("utf-8"))
            ids.extend(self.encoder[p] for p in self._bpe(chars))
        return ids

    def tokenize(self, texts: Sequence[str], context_length: int) -> np.ndarray:
        """(n, context_length) int64 ids: SOT, the text's tokens (truncated), EOT, zeros."""
        out = np.zeros((len(texts), context_length), np.int64)
        for i, t in enumerate(texts):
            ids = [self.sot] + self.encode(t)[:context_length - 2] + [self.eot]
            out[i, :len(ids)] = ids
        return out


# ---------------------------------------------------------------------------------------------
# forward passes


def _block(x, sd: dict, p: str, heads: int, act, causal: bool):
    """One pre-LN residual attention block of CLIP. x: (B, L, W)."""
    from torch.nn import functional as F

    b, n, w = x.shape
    h = F.layer_norm(x, (w,), sd[p + "ln_1.weight"], sd[p + "ln_1.bias"])
    qkv = F.linear(h, sd[p + "attn.in_proj_weight"], sd[p + "attn.in_proj_bias"])
    q, k, v = (t.reshape(b, n, heads, w // heads).transpose(1, 2) for t in qkv.chunk(3, -1))
    a = F.scaled_dot_product_attention(q, k, v, is_causal=causal)
    x = x + F.linear(a.transpose(1, 2).reshape(b, n, w), sd[p + "attn.out_proj.weight"],
                     sd[p + "attn.out_proj.bias"])
    h = F.layer_norm(x, (w,), sd[p + "ln_2.weight"], sd[p + "ln_2.bias"])
    h = act(F.linear(h, sd[p + "mlp.c_fc.weight"], sd[p + "mlp.c_fc.bias"]))
    return x + F.linear(h, sd[p + "mlp.c_proj.weight"], sd[p + "mlp.c_proj.bias"])


def _activation(name: str):
    import torch
    from torch.nn import functional as F

    if name == "quick_gelu":
        return lambda x: x * torch.sigmoid(1.702 * x)
    if name == "gelu":
        return F.gelu
    raise InputError(f"activation must be one of {ACTIVATIONS}, got {name!r}")


class OpenClipExtractor:
    """Dense CLIP ViT features and CLIP text embeddings (see the module docstring).

    Parameters
    ----------
    checkpoint : path of the state dict (``.pt`` / ``.pth`` / ``.bin`` saved by ``torch.save``).
    bpe : the tokenizer's merges file; needed by :meth:`text_embeddings`.
    activation : "quick_gelu" (OpenAI CLIP) or "gelu" (most OpenCLIP-trained models).
    vision_heads, text_heads : attention heads when they are not width / 64.
    """

    name = "openclip"
    needs_ground_truth = False

    def __init__(self, checkpoint: str | Path, bpe: str | Path | None = None,
                 activation: str = "quick_gelu", vision_heads: int | None = None,
                 text_heads: int | None = None) -> None:
        self.path = Path(checkpoint)
        self.sd = load_clip_state_dict(self.path)
        try:
            self.shapes = shapes_of(self.sd, vision_heads, text_heads)
        except InputError as exc:
            raise InputError(str(exc), self.path) from None
        s = self.shapes
        if s.vision_width % s.vision_heads or s.text_width % s.text_heads:
            raise InputError(f"widths {s.vision_width}/{s.text_width} do not split into "
                             f"{s.vision_heads}/{s.text_heads} heads", self.path)
        self.act = _activation(activation)
        self.dim = s.embed_dim
        self.bpe = Path(bpe) if bpe is not None else None
        self._tokenizer: ClipTokenizer | None = None

    def extract(self, image: np.ndarray, frame=None, scene=None) -> np.ndarray:
        """image (H, W, 3) uint8 -> (G, G, E) float32 unit patch features (G = grid)."""
        import torch
        from torch.nn import functional as F

        image = check_image(image)
        s, sd = self.shapes, self.sd
        x = torch.from_numpy(image.copy()).permute(2, 0, 1)[None].float() / 255.0
        x = F.interpolate(x, size=(s.image_size, s.image_size), mode="bilinear",
                          align_corners=False, antialias=True)
        x = (x - torch.tensor(CLIP_MEAN).view(1, 3, 1, 1)) / torch.tensor(CLIP_STD).view(1, 3, 1, 1)
        with torch.no_grad():
            t = F.conv2d(x, sd["visual.conv1.weight"], stride=s.patch_size)
            t = t.flatten(2).transpose(1, 2)
            cls = sd["visual.class_embedding"].view(1, 1, -1)
            t = torch.cat([cls, t], 1) + sd["visual.positional_embedding"][None]
            w = s.vision_width
            t = F.layer_norm(t, (w,), sd["visual.ln_pre.weight"], sd["visual.ln_pre.bias"])
            for i in range(s.vision_layers):
                t = _block(t, sd, f"visual.transformer.resblocks.{i}.", s.vision_heads, self.act,
                           False)
            p = F.layer_norm(t[:, 1:], (w,), sd["visual.ln_post.weight"],
                             sd["visual.ln_post.bias"]) @ sd["visual.proj"]
            p = F.normalize(p, dim=-1)
        return p[0].reshape(s.grid, s.grid, s.embed_dim).numpy().astype(np.float32)

    @property
    def tokenizer(self) -> ClipTokenizer:
        if self._tokenizer is None:
            if self.bpe is None:
                raise InputError("CLIP text embeddings need the tokenizer's BPE merges file "
                                 "(option bpe=...)", self.path)
            n_merges = self.shapes.vocab_size - 512 - 2
            tok = ClipTokenizer(self.bpe, max_merges=n_merges)
            if tok.vocab_size != self.shapes.vocab_size:
                raise InputError(f"the merges file gives {tok.vocab_size} tokens, the "
                                 f"checkpoint has {self.shapes.vocab_size}", self.bpe)
            self._tokenizer = tok
        return self._tokenizer

    def text_embeddings(self, words: Sequence[str]) -> np.ndarray:
        """(n, E) float32 unit CLIP text embeddings of ``words``."""
        import torch
        from torch.nn import functional as F

        s, sd = self.shapes, self.sd
        tokens = torch.from_numpy(self.tokenizer.tokenize(list(words), s.context_length))
        with torch.no_grad():
            x = sd["token_embedding.weight"][tokens] + sd["positional_embedding"][None]
            for i in range(s.text_layers):
                x = _block(x, sd, f"transformer.resblocks.{i}.", s.text_heads, self.act, True)
            x = F.layer_norm(x, (s.text_width,), sd["ln_final.weight"], sd["ln_final.bias"])
            eot = x[torch.arange(len(tokens)), tokens.argmax(-1)] @ sd["text_projection"]
        return F.normalize(eot, dim=-1).numpy().astype(np.float32)
