"""The train/val/test split by scene (7:1:2 by default), used for scenes and their questions."""

from __future__ import annotations

import numpy as np

from ..errors import InputError

SPLITS = ("train", "val", "test")
SPLIT_RATIOS = (0.7, 0.1, 0.2)


def split_scenes(scene_ids: list[str], seed: int,
                 ratios: tuple[float, float, float] = SPLIT_RATIOS) -> dict[str, list[str]]:
    """Deterministic split of ``scene_ids`` by a seeded shuffle, cut in ``ratios``.

    The counts are the largest-remainder rounding of ``ratios * n`` (10 scenes: 7 / 1 / 2); the
    result does not depend on the order of ``scene_ids``.
    """
    if len(ratios) != 3 or min(ratios) < 0 or sum(ratios) <= 0:
        raise InputError(f"split ratios must be three non-negative numbers, not {ratios}")
    ids = sorted(scene_ids)
    n = len(ids)
    exact = np.asarray(ratios, dtype=np.float64) / sum(ratios) * n
    counts = np.floor(exact).astype(int)
    for i in np.argsort(-(exact - counts), kind="stable")[: n - counts.sum()]:
        counts[i] += 1
    order = np.random.default_rng(seed).permutation(n)
    shuffled = [ids[i] for i in order]
    cut = np.concatenate([[0], np.cumsum(counts)])
    return {name: sorted(shuffled[cut[k]:cut[k + 1]]) for k, name in enumerate(SPLITS)}
