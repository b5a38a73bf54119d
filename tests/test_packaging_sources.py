"""The clean source copy that wheels are built from (packaging/source_files.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from packaging_modules import load_packaging_module

ROOT = Path(__file__).resolve().parents[1]
source_files = load_packaging_module("source_files")


def test_source_files_of_the_checkout_leave_out_ignored_outputs():
    files = {p.as_posix() for p in source_files.source_files(ROOT)}
    assert {"pyproject.toml", "clr3d_core/__init__.py", "app/main.py",
            "assets/models/lseg_pixel_encoder.pt", "packaging/clr3d.desktop"} <= files
    for f in files:
        parts = set(Path(f).parts)
        assert not parts & {".venv", "build", "dist", "__pycache__", ".git"}, f
        assert not f.endswith(".pyc") and ".egg-info" not in f, f


def test_without_git_the_tree_is_walked_without_outputs_and_caches(tmp_path):
    keep = ["pyproject.toml", "clr3d_core/__init__.py", "assets/models/w.pt", "app/main.py"]
    drop = ["build/lib/clr3d_core/old.py", ".venv/bin/python", "clr3d.egg-info/PKG-INFO",
            "clr3d_core/__pycache__/x.cpython-311.pyc", "scene/.clr3d/field/field.npz",
            "dist/clr3d-0.1.0-py3-none-any.whl", "app/stale.pyc"]
    for rel in keep + drop:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(rel)
    walked = {p.as_posix() for p in source_files._walked_files(tmp_path)}
    assert walked == set(keep)


def test_copy_source_tree_copies_and_refuses_a_non_empty_destination(tmp_path):
    src = tmp_path / "src"
    (src / "pkg").mkdir(parents=True)
    (src / "pkg" / "a.py").write_text("x = 1\n")
    (src / "build").mkdir()
    (src / "build" / "stale.py").write_text("")
    dest = tmp_path / "dest"
    assert source_files.copy_source_tree(dest, root=src) == 1  # tmp_path is not in a git checkout
    assert (dest / "pkg" / "a.py").read_text() == "x = 1\n"
    assert not (dest / "build").exists()
    with pytest.raises(FileExistsError, match="not empty"):
        source_files.copy_source_tree(dest, root=src)
