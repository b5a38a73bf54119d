"""Pixel feature extractors, chosen by name.

Every extractor follows :class:`PixelFeatureExtractor`: ``dim`` (feature width D),
``extract(image, frame=None, scene=None) -> (h, w, D) float32`` per-pixel features (unit vectors,
or 0 where an extractor has nothing to say) and ``text_embeddings(words) -> (n, D)`` float32 unit
vectors in the same space, so that ``features @ text.T`` scores every pixel against every word.
A map coarser than the image (h < H) covers the image uniformly: feature (i, j) belongs to the
cell centred on image pixel ((j + 0.5) W / w - 0.5, (i + 0.5) H / h - 0.5), which is how
:func:`clr3d_core.features.fusion.fuse_features` rescales the intrinsics.

Registered extractors (``get_extractor(name, **options)``):

``lseg`` (the default)
    The project's own LSeg-style pixel encoder trained on generated scenes; pixels in the MiniLM
    text space. Options: ``weights`` (.pt path; default the shipped
    ``assets/models/lseg_pixel_encoder.pt``), ``stride`` (default 2), ``text_encoder``.
``semantic``
    Text embedding of each pixel's ground-truth label (the paper's "w/ Semantic" diagnostic);
    reads the scene's instance masks, so only when asked for. Options: ``stride`` (default 2),
    ``labels``, ``text_encoder``.
``openclip``
    Dense CLIP features (patch tokens through the visual projection) from a user-supplied local
    OpenAI/OpenCLIP ViT checkpoint; text from the same CLIP. Options: ``checkpoint`` (required),
    ``bpe`` (the BPE merges file of the checkpoint's tokenizer; required for text),
    ``activation`` ("quick_gelu" for OpenAI weights, "gelu" for most OpenCLIP ones).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..errors import InputError

DEFAULT_EXTRACTOR = "lseg"


class PixelFeatureExtractor(Protocol):
    """What a pixel feature extractor offers (see the module docstring)."""

    name: str
    dim: int
    needs_ground_truth: bool

    def extract(self, image: np.ndarray, frame=None, scene=None) -> np.ndarray:
        """image (H, W, 3) uint8 -> (h, w, D) float32 features."""

    def text_embeddings(self, words: Sequence[str]) -> np.ndarray:
        """n words -> (n, D) float32 unit embeddings in the pixels' space."""


@dataclass(frozen=True)
class ExtractorEntry:
    """One registered extractor: ``factory(**options)`` builds it; ``doc`` says what it is."""

    name: str
    factory: Callable[..., PixelFeatureExtractor]
    doc: str
    needs_ground_truth: bool = False


_REGISTRY: dict[str, ExtractorEntry] = {}


def register(name: str, doc: str, needs_ground_truth: bool = False):
    """Decorator registering ``factory(**options) -> PixelFeatureExtractor`` under ``name``."""

    def wrap(factory):
        if name in _REGISTRY:
            raise ValueError(f"a pixel feature extractor {name!r} is already registered")
        _REGISTRY[name] = ExtractorEntry(name, factory, doc, needs_ground_truth)
        return factory

    return wrap


def _lazy(module: str, cls: str) -> Callable[..., Any]:
    def build(**options):
        return getattr(importlib.import_module(f"{__package__}.{module}"), cls)(**options)

    return build


register("lseg", "the project's LSeg-style pixel encoder trained on generated scenes (MiniLM "
                 "text space); the default")(_lazy("lseg", "LsegExtractor"))
register("semantic", "text embedding of each pixel's ground-truth label from the instance "
                     "masks (the paper's 'w/ Semantic' diagnostic; reads ground truth)",
         needs_ground_truth=True)(_lazy("semantic", "SemanticExtractor"))
register("openclip", "dense CLIP ViT features from a local OpenAI/OpenCLIP checkpoint; text "
                     "from the same CLIP (optional)")(_lazy("openclip", "OpenClipExtractor"))


def extractor_names() -> list[str]:
    """Registered names, in registration order."""
    return list(_REGISTRY)


def extractor_docs() -> dict[str, str]:
    """name -> one-line description of every registered extractor."""
    return {n: e.doc for n, e in _REGISTRY.items()}


def get_extractor(name: str = DEFAULT_EXTRACTOR, **options: Any) -> PixelFeatureExtractor:
    """Build the extractor registered as ``name`` with its ``options``.

    Raises InputError naming the known extractors when ``name`` is unknown, or the problem when
    an option is wrong.
    """
    entry = _REGISTRY.get(name)
    if entry is None:
        raise InputError(f"unknown pixel feature extractor {name!r}; known: "
                         f"{', '.join(_REGISTRY)}")
    try:
        return entry.factory(**options)
    except TypeError as exc:
        if "keyword argument" not in str(exc):
            raise
        raise InputError(f"bad options for the {name!r} extractor: {exc}") from exc


def extractor_key(name: str) -> dict:
    """What identifies the features extractor ``name`` gives, for cache keys: for ``lseg`` the
    digest of the shipped weights' content (:func:`~clr3d_core.storage.file_digest`: a fresh
    clone or a copy of the tree keeps its caches, new weights rebuild them) and the training
    focal length their ``.json`` records (the input scale, :mod:`.lseg`); nothing for the
    extractors without weights."""
    if name != "lseg":
        return {}
    from ..storage import file_digest
    from .lseg import recorded_focal, shipped_weights_path

    path = shipped_weights_path()
    if not path.is_file():
        return {"weights": None}
    return {"weights": file_digest(path), "focal_px": recorded_focal(path)}


# ---------------------------------------------------------------------------------------------
# shared argument checks


def check_image(image: np.ndarray) -> np.ndarray:
    """Validate a colour image: (H, W, 3) uint8 (InputError otherwise); returns it contiguous."""
    a = np.asarray(image)
    if a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8:
        raise InputError(f"an image must be (H, W, 3) uint8, got {a.dtype} {a.shape}")
    if a.shape[0] < 1 or a.shape[1] < 1:
        raise InputError(f"an image must not be empty, got shape {a.shape}")
    return np.ascontiguousarray(a)


def check_stride(stride: int) -> int:
    """A positive integer output stride (InputError otherwise)."""
    if isinstance(stride, bool) or int(stride) != stride or stride < 1:
        raise InputError(f"stride must be a positive integer, got {stride!r}")
    return int(stride)


def output_size(height: int, width: int, stride: int) -> tuple[int, int]:
    """(h, w) of a feature map at ``stride``: (ceil(H / stride), ceil(W / stride))."""
    return -(-int(height) // stride), -(-int(width) // stride)
