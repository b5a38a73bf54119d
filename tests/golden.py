"""Golden-picture comparison for rendering tests.

``CLR3D_UPDATE_GOLDEN=1 .venv/bin/python -m pytest -q tests/...`` rewrites the golden pictures
from the current code (check them by eye before committing).
"""

import os
from pathlib import Path

import numpy as np


def assert_matches_golden(image: np.ndarray, golden_path: Path, mean_tolerance: float = 2.0,
                          pixel_tolerance: int = 40, changed_fraction: float = 0.01) -> None:
    """``image`` (H, W, 3) uint8 equals the golden PNG up to a mean absolute difference of
    ``mean_tolerance`` and at most ``changed_fraction`` of pixels off by more than
    ``pixel_tolerance`` in some channel."""
    from PIL import Image

    if os.environ.get("CLR3D_UPDATE_GOLDEN") == "1":
        from clr3d_core import storage

        storage.write_png(golden_path, image)
    assert golden_path.is_file(), f"{golden_path} is missing: run with CLR3D_UPDATE_GOLDEN=1"
    golden = np.asarray(Image.open(golden_path).convert("RGB"))
    assert golden.shape == image.shape
    diff = np.abs(golden.astype(int) - image.astype(int))
    assert diff.mean() < mean_tolerance
    assert (diff.max(-1) > pixel_tolerance).mean() < changed_fraction
