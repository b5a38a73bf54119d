#!/usr/bin/env bash
# Build the one-folder PyInstaller bundle of `clr3d` and `clr3d-gui`, then smoke-test it.
#   packaging/build-bundle.sh [VENV]      (default VENV: .venv, set up by packaging/setup-env.sh)
# Output: dist/bundle/clr3d/ (run dist/bundle/clr3d/clr3d and dist/bundle/clr3d/clr3d-gui);
# PyInstaller's work files go to build/pyinstaller/. PyInstaller (the `bundle` extra of
# pyproject.toml) is installed into VENV if missing. The build runs under `nice -n 10`.
# Smoke test, in a clean environment outside the source tree: the bundled `clr3d --version`,
# `clr3d dataset` (two tiny generated scenes: open3d ray casting) + `clr3d info`, `clr3d train
# score` (torch, the text model and the shipped lseg weights, all loaded from the bundle),
# `clr3d-gui --help` and, under QT_QPA_PLATFORM=offscreen, the window opened on a scene; FULL=1
# adds the scripted fit + ask + screenshot (minutes), saved as dist/bundle/smoke-window.png.
# Prints the build time and the bundle's size. SKIP_BUILD=1 only re-runs the smoke test.
# The bundle holds the clr3d_core modules that exist when the build starts.
set -euo pipefail
VENV=${1:-.venv}
cd "$(dirname "$0")/.."
PY="$VENV/bin/python"
DIST=${DIST:-dist/bundle}  # DIST=DIR builds and tests elsewhere
BUNDLE="$DIST/clr3d"

if [ "${SKIP_BUILD:-0}" != 1 ]; then
    if ! "$PY" -c 'import PyInstaller' 2>/dev/null; then
        echo "bundle: installing PyInstaller into $VENV (the 'bundle' extra)" >&2
        "$PY" -m pip install -q 'pyinstaller>=6.10'
    fi
    # The icon must exist: the spec ships it.
    [ -f assets/icons/clr3d.png ] || "$PY" packaging/make_icon.py
    start=$(date +%s)
    # CLEAN=1 empties PyInstaller's caches first (a rebuild without it reuses build/pyinstaller).
    CLEAN_FLAG=(); [ "${CLEAN:-0}" = 1 ] && CLEAN_FLAG=(--clean)
    nice -n 10 "$PY" -m PyInstaller --noconfirm "${CLEAN_FLAG[@]}" --log-level WARN \
        --distpath "$DIST" --workpath build/pyinstaller packaging/pyinstaller/clr3d.spec
    echo "bundle: built $BUNDLE in $(( $(date +%s) - start )) s" >&2
fi

[ -x "$BUNDLE/clr3d" ] || { echo "bundle: $BUNDLE/clr3d is missing (build first)" >&2; exit 1; }
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
# A clean environment: the bundle must not lean on the build venv or the source tree.
run() { (cd "$TMP" && env -i HOME="$TMP" PATH=/usr/bin:/bin LANG=C.UTF-8 QT_QPA_PLATFORM=offscreen "$@"); }
ABS=$(cd "$BUNDLE" && pwd)

run "$ABS/clr3d" --version
# Two tiny generated scenes (open3d ray casting), one of them described by `clr3d info`.
run "$ABS/clr3d" dataset "$TMP/ds" --scenes 2 --level single-room --seed 1 --views 4 --size 64x64 \
    --no-questions >/dev/null
scene=$(ls -d "$TMP"/ds/scenes/* | head -n 1)
run "$ABS/clr3d" info "$scene"
# The shipped lseg weights, torch and the text model, all from inside the bundle.
run "$ABS/clr3d" train score "$TMP/ds" --json > "$TMP/score.json"
grep -q '"miou"' "$TMP/score.json" || { echo "bundle: clr3d train score gave no mIoU" >&2; exit 1; }
run "$ABS/clr3d-gui" --help >/dev/null
# The window opens on the scene and stays up (offscreen) until `timeout` stops it (status 124).
status=0
run timeout 20 "$ABS/clr3d-gui" --scene "$scene" 2>"$TMP/gui.log" || status=$?
[ "$status" = 124 ] || { cat "$TMP/gui.log" >&2; echo "bundle: clr3d-gui exited with $status" >&2; exit 1; }
if [ "${FULL:-0}" = 1 ]; then
    # The scripted mode fits and prepares the scene first (preset fast): minutes on 2 cores.
    run "$ABS/clr3d-gui" --scene "$scene" --ask "How many chairs are there?" \
        --screenshot "$TMP/window.png"
    [ -s "$TMP/window.png" ] || { echo "bundle: clr3d-gui wrote no screenshot" >&2; exit 1; }
    cp "$TMP/window.png" "$DIST/smoke-window.png"
fi
echo "bundle: smoke test passed ($(cut -c1-80 "$TMP/score.json")...)" >&2
echo "bundle: size $(du -sh "$BUNDLE" | cut -f1) ($BUNDLE)" >&2
