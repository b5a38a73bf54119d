"""The scene folders of a dataset, in a stable order.

A dataset is what ``clr3d dataset`` writes (``DATASET/scenes/<scene_id>/`` and
``DATASET/splits.json``, see :mod:`clr3d_core.datagen.dataset`), or any folder whose
sub-folders are scene folders (for example a download of 3DMV-VQA scenes). Scenes are sorted by
folder name so that every run and every executor sees the same list.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError

SCENES_DIR = "scenes"
SPLITS_JSON = "splits.json"


def dataset_scenes(dataset: str | Path, split: str | None = None) -> list[Path]:
    """The scene folders of ``dataset``, absolute, sorted by name.

    Parameters
    ----------
    dataset : a dataset folder with ``scenes/``, or a folder of scene folders.
    split : keep only the scenes of this split of ``DATASET/splits.json`` (train, val, test).

    Raises
    ------
    InputError
        Naming the folder when it does not exist or holds no scene folder, or ``splits.json``
        when the split is asked for and missing or unreadable.
    """
    root = Path(dataset).absolute()
    if not root.is_dir():
        raise InputError("is not a dataset folder (expected DATASET/scenes/<scene_id>/ or "
                         "a folder of scene folders)", root)
    base = root / SCENES_DIR if (root / SCENES_DIR).is_dir() else root
    scenes = sorted(p for p in base.iterdir()
                    if p.is_dir() and not p.name.startswith(".") and not p.is_symlink())
    if split is not None:
        keep = set(_split_ids(root, split))
        scenes = [p for p in scenes if p.name in keep]
    if not scenes:
        what = f"no scene of split {split!r}" if split else "no scene folders"
        raise InputError(f"holds {what}", base)
    return scenes


def _split_ids(root: Path, split: str) -> list[str]:
    path = root / SPLITS_JSON
    try:
        splits = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"--split {split} needs the dataset's splits.json", path) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"not readable JSON ({exc})", path) from None
    if not isinstance(splits, dict) or split not in splits or not isinstance(splits[split], list):
        names = ", ".join(splits) if isinstance(splits, dict) else "none"
        raise InputError(f"has no split {split!r} (splits: {names})", path)
    return [str(s) for s in splits[split]]
