#!/usr/bin/env bash
# Set up everything CLR3D needs on a fresh Linux machine, in a virtual environment.
#   packaging/setup-env.sh [VENV]      (default VENV: .venv)
# Order matters: torch is installed first as the CPU build (TORCH_SPEC, default torch==2.13.0) so
# that no dependency pulls a multi-GB CUDA build; then the package with its gui/text/test extras.
set -euo pipefail
VENV=${1:-.venv}
TORCH_SPEC=${TORCH_SPEC:-torch==2.13.0}
cd "$(dirname "$0")/.."

# open3d needs libusb at import time (Debian package libusb-1.0-0).
if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
    echo "setup: installing Debian package libusb-1.0-0 (needed by open3d)" >&2
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libusb-1.0-0
fi

if [ ! -x "$VENV/bin/python" ]; then
    echo "setup: creating virtual environment $VENV" >&2
    python3 -m venv "$VENV"
fi
PY="$VENV/bin/python"
"$PY" -m pip install -q --upgrade pip
if ! "$PY" -c 'import torch' 2>/dev/null; then
    echo "setup: installing $TORCH_SPEC (CPU build)" >&2
    "$PY" -m pip install -q "$TORCH_SPEC"
fi
echo "setup: installing clr3d with extras gui,text,test,ray" >&2
"$PY" -m pip install -q -e '.[gui,text,test,ray]'
"$PY" -c 'import open3d, pycolmap, torch; import clr3d_core' >/dev/null
touch "$VENV/.clr3d-installed"
echo "setup: done ($VENV)" >&2
