#!/usr/bin/env bash
# Build the clr3d wheel and prove that it works in a fresh, clean virtual environment.
#   packaging/check-wheel.sh [VENV]     (VENV builds the wheel; default .venv from setup-env.sh)
# Steps: copy the source tree (packaging/source_files.py: no stale build/ files), build the wheel
# with `pip wheel --no-deps`, create a new venv without system site packages, install torch first
# (CPU build, TORCH_SPEC, default torch==2.13.0, as setup-env.sh does), then the wheel with its gui
# and text extras, and from a folder outside the source tree run:
#   clr3d --version, clr3d-gui --help, a tiny `clr3d generate` + `clr3d info` (open3d ray casting),
#   the shipped lseg weights loaded from <venv>/share/clr3d/models, the desktop entry and icons
#   present under <venv>/share, and the main window built offscreen (QT_QPA_PLATFORM=offscreen).
#   FULL=1 adds the scripted `clr3d-gui --scene --ask --screenshot` (it fits the scene: minutes).
# Work files go to a temporary folder, removed at the end unless KEEP=1. WHEEL_OUT=DIR also keeps
# a copy of the wheel there. Takes a few minutes with a warm pip cache (about 2.5 GB installed).
set -euo pipefail
BUILD_VENV=${1:-.venv}
TORCH_SPEC=${TORCH_SPEC:-torch==2.13.0}
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD_PY="$BUILD_VENV/bin/python"
[ -x "$BUILD_PY" ] || BUILD_PY=python3

WORK=$(mktemp -d -t clr3d-wheel-XXXXXX)
if [ "${KEEP:-0}" = 1 ]; then
    echo "check-wheel: keeping $WORK" >&2
else
    trap 'rm -rf "$WORK"' EXIT
fi
step() { echo "check-wheel: $*" >&2; }

step "copying the source tree"
"$BUILD_PY" packaging/source_files.py "$WORK/src"
step "building the wheel"
start=$(date +%s)
"$BUILD_PY" -m pip wheel -q --no-deps -w "$WORK/dist" "$WORK/src"
WHEEL=$(ls "$WORK"/dist/clr3d-*.whl)
step "built $(basename "$WHEEL") ($(du -h "$WHEEL" | cut -f1)) in $(( $(date +%s) - start )) s"
if [ -n "${WHEEL_OUT:-}" ]; then mkdir -p "$WHEEL_OUT" && cp "$WHEEL" "$WHEEL_OUT/"; fi

step "creating a clean virtual environment"
python3 -m venv "$WORK/venv"
PY="$WORK/venv/bin/python"
"$PY" -m pip install -q --upgrade pip
step "installing $TORCH_SPEC (CPU build) first"
start=$(date +%s)
"$PY" -m pip install -q "$TORCH_SPEC"
step "installing the wheel with extras gui,text"
"$PY" -m pip install -q "${WHEEL}[gui,text]"
step "installed in $(( $(date +%s) - start )) s ($(du -sh "$WORK/venv" | cut -f1))"

# Run from a folder outside the source tree, with nothing of the build environment on the path.
mkdir -p "$WORK/run"
cd "$WORK/run"
export PATH="$WORK/venv/bin:/usr/bin:/bin" QT_QPA_PLATFORM=offscreen HOME="$WORK/run" LANG=C.UTF-8
unset PYTHONPATH VIRTUAL_ENV
step "clr3d --version: $(clr3d --version)"
clr3d-gui --help >/dev/null
step "clr3d-gui --help: ok"
clr3d generate scene --level single-room --seed 0 --views 6 --size 64x48 --no-questions >/dev/null
clr3d info scene >/dev/null
step "clr3d generate + info: ok"
python -I - "$WORK/venv" <<'EOF'
import sys
from pathlib import Path

import clr3d_core
from clr3d_core.features.lseg import load_pixel_encoder, shipped_weights_path

venv = Path(sys.argv[1]).resolve()
package = Path(clr3d_core.__file__).resolve()
assert venv in package.parents, f"clr3d_core imported from {package}, not from the fresh venv"
weights = shipped_weights_path().resolve()
assert weights.is_file() and weights.parent == venv / "share" / "clr3d" / "models", weights
encoder = load_pixel_encoder()
print(f"check-wheel: lseg weights {weights} loaded ({encoder.n_parameters} parameters, "
      f"{len(encoder.vocabulary)} words)", file=sys.stderr)
for rel in ("share/applications/clr3d.desktop", "share/icons/hicolor/256x256/apps/clr3d.png",
            "share/icons/hicolor/scalable/apps/clr3d.svg"):
    assert (venv / rel).is_file(), f"{rel} is missing from the installed wheel"
EOF
# The window, built offscreen from the installed app (PySide6 from the fresh venv).
python -I - <<'EOF'
import sys

from PySide6.QtWidgets import QApplication

from app.window import MainWindow

app = QApplication(sys.argv[:1])
window = MainWindow()
window.show()
app.processEvents()
image = window.grab().toImage()
assert image.width() > 200 and image.height() > 200, (image.width(), image.height())
print(f"check-wheel: main window built offscreen ({image.width()}x{image.height()})",
      file=sys.stderr)
EOF
if [ "${FULL:-0}" = 1 ]; then
    # The scripted mode fits and prepares the scene first (preset fast): minutes on 2 cores.
    start=$(date +%s)
    clr3d-gui --scene scene --ask "How many chairs are there?" --screenshot window.png
    [ -s window.png ] || { step "clr3d-gui wrote no screenshot"; exit 1; }
    step "clr3d-gui scripted fit + ask + screenshot: ok ($(( $(date +%s) - start )) s)"
fi
step "passed"
