"""The files of the source tree that a build should see, and a clean copy of them.

    python packaging/source_files.py DEST      (copies the tree into the new folder DEST)

A wheel built in the working tree picks up whatever an earlier build left in ``build/lib`` (modules
since deleted, stale copies), so ``check-wheel.sh`` and the packaging tests build from a copy that
holds only git's tracked files and its untracked, not-ignored ones (new files not yet committed).
Without git (an unpacked source archive) every file is taken except virtual environments, build
outputs, caches and scene results (``.clr3d``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Folders never copied when git cannot say what is ignored.
SKIPPED_DIRS = {".git", ".venv", "venv", "build", "dist", "__pycache__", ".pytest_cache",
                ".clr3d", "demo-output", "out"}


def _git_files(root: Path) -> list[Path] | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            check=True, capture_output=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    return [Path(p) for p in out.decode("utf-8").split("\0") if p]


def _walked_files(root: Path) -> list[Path]:
    files = []
    for folder, dirs, names in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d not in SKIPPED_DIRS and not d.endswith(".egg-info"))
        for name in sorted(names):
            if not name.endswith((".pyc", ".pyo")):
                files.append((Path(folder) / name).relative_to(root))
    return files


def source_files(root: Path = ROOT) -> list[Path]:
    """Paths, relative to ``root``, of the files that belong to the source tree (existing files
    only: a tracked file deleted in the working tree is left out)."""
    root = Path(root)
    files = _git_files(root)
    if files is None:
        files = _walked_files(root)
    return sorted(p for p in files if (root / p).is_file() and not (root / p).is_symlink())


def copy_source_tree(dest: Path, root: Path = ROOT) -> int:
    """Copy :func:`source_files` of ``root`` into ``dest`` (which must not exist or be empty);
    return the number of files copied."""
    dest = Path(dest)
    if dest.exists() and any(dest.iterdir()):
        raise FileExistsError(f"{dest} is not empty")
    files = source_files(root)
    for rel in files:
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / rel, target)
    return len(files)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python packaging/source_files.py DEST", file=sys.stderr)
        return 2
    try:
        n = copy_source_tree(Path(args[0]))
    except FileExistsError as exc:
        print(f"source_files: error: {exc}", file=sys.stderr)
        return 2
    print(f"copied {n} files to {args[0]}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
