"""One MiniLM text encoder shared by the feature tests of a pytest run (loading it takes seconds),
with its cache in memory only, and a fake encoder for tests that need no real text model."""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=1)
def shared_text_encoder():
    """The real MiniLM :class:`~clr3d_core.features.text.TextEncoder` (no on-disk cache)."""
    from clr3d_core.features.text import TextEncoder

    return TextEncoder(cache_path=False)


class HashTextEncoder:
    """A deterministic stand-in: a unit 384-d vector seeded by the text (counts its calls)."""

    dim = 384

    def __init__(self) -> None:
        self.calls = 0

    def encode(self, texts):
        self.calls += 1
        out = []
        for t in texts:
            seed = sum((i + 1) * ord(c) for i, c in enumerate(t.lower()))
            v = np.random.default_rng(seed).standard_normal(384)
            out.append(v / np.linalg.norm(v))
        return np.asarray(out, np.float32).reshape(-1, 384)
