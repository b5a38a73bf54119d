"""The MiniLM text encoder wrapper: shapes, normalisation, meaning, caches, lazy import."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.features.text import TextEncoder, normalise_text

from features_text_model import shared_text_encoder


def test_batch_shapes_and_unit_norm():
    enc = shared_text_encoder()
    emb = enc.encode(["sofa", "couch", "refrigerator", "window"])
    assert emb.shape == (4, 384) and emb.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)
    assert enc.encode("sofa").shape == (1, 384)
    assert enc.encode([]).shape == (0, 384)


def test_synonyms_are_closer_than_other_labels():
    emb = shared_text_encoder().encode(["couch", "sofa", "refrigerator", "fridge", "bed"])
    sim = emb @ emb.T
    assert sim[0, 1] > sim[0, 2] and sim[0, 1] > sim[0, 4]
    assert sim[2, 3] > sim[2, 0] and sim[2, 3] > sim[2, 4]


def test_case_and_spacing_share_one_cache_entry():
    enc = shared_text_encoder()
    a = enc.encode(["Coffee  Table"])
    n = enc.cached
    b = enc.encode(["coffee table"])
    assert enc.cached == n
    np.testing.assert_array_equal(a, b)
    assert normalise_text("  Trash\tCan ") == "trash can"
    with pytest.raises(InputError):
        enc.encode(["   "])


def test_disk_cache_round_trip_without_the_model(tmp_path):
    path = tmp_path / "cache" / "text.npz"
    enc = TextEncoder(cache_path=path)
    enc._model = shared_text_encoder()._model_or_load()  # reuse the loaded model
    first = enc.encode(["lamp", "mirror"])
    assert path.is_file()
    with np.load(path, allow_pickle=False) as z:
        assert sorted(z["texts"].tolist()) == ["lamp", "mirror"]
        assert z["embeddings"].shape == (2, 384)

    again = TextEncoder(cache_path=path)

    def no_model():
        raise AssertionError("the cache should have answered")

    again._model_or_load = no_model
    np.testing.assert_array_equal(again.encode(["mirror", "lamp"]), first[::-1])


def test_corrupt_cache_is_ignored(tmp_path):
    path = tmp_path / "text.npz"
    path.write_bytes(b"not an npz")
    enc = TextEncoder(cache_path=path)
    assert enc.cached == 0


def test_importing_the_package_loads_no_torch():
    code = ("import sys, clr3d_core, clr3d_core.features.text, clr3d_core.features.extractors; "
            "bad = [m for m in ('torch', 'sentence_transformers') if m in sys.modules]; "
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
