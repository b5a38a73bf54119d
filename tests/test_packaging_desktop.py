"""The desktop entry, the icon drawn in code, and the install step for the application menu."""

from __future__ import annotations

import configparser
import os
import shutil
import stat
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest

from packaging_modules import load_packaging_module

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")  # the SVG check renders with Qt, no display

ROOT = Path(__file__).resolve().parents[1]
DESKTOP = ROOT / "packaging" / "clr3d.desktop"
INSTALL = ROOT / "packaging" / "install-desktop-entry.sh"
ICONS = ROOT / "assets" / "icons"
# Main categories of the freedesktop menu specification.
MAIN_CATEGORIES = {"AudioVideo", "Audio", "Video", "Development", "Education", "Game", "Graphics",
                   "Network", "Office", "Science", "Settings", "System", "Utility"}


def _entry(path: Path) -> dict[str, str]:
    parser = configparser.ConfigParser(interpolation=None, strict=True)
    parser.optionxform = str  # keys are case-sensitive
    parser.read_string(path.read_text(encoding="utf-8"))
    assert parser.sections() == ["Desktop Entry"], parser.sections()
    return dict(parser["Desktop Entry"])


def _make_icon():
    return load_packaging_module("make_icon")


def test_desktop_entry_has_the_required_keys():
    entry = _entry(DESKTOP)
    assert entry["Type"] == "Application"
    assert entry["Name"] == "CLR3D"
    assert entry["Icon"] == "clr3d"
    assert entry["Terminal"] == "false"
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert entry["Exec"].split()[0] == "clr3d-gui" == entry["TryExec"]
    assert "clr3d-gui" in scripts
    categories = entry["Categories"]
    assert categories.endswith(";")
    assert MAIN_CATEGORIES & set(categories.rstrip(";").split(";")), categories


@pytest.mark.skipif(shutil.which("desktop-file-validate") is None,
                    reason="desktop-file-validate (Debian desktop-file-utils) is not installed")
def test_desktop_entry_passes_desktop_file_validate():
    proc = subprocess.run(["desktop-file-validate", str(DESKTOP)], capture_output=True, text=True)
    assert proc.returncode == 0 and not proc.stdout.strip(), proc.stdout + proc.stderr


def test_icon_files_are_what_make_icon_draws(tmp_path):
    from PIL import Image

    make_icon = _make_icon()
    written = make_icon.write_icons(tmp_path)
    assert {p.name for p in written} == {"clr3d.svg", "clr3d.png"}
    assert (tmp_path / "clr3d.svg").read_text() == (ICONS / "clr3d.svg").read_text()
    fresh = np.asarray(Image.open(tmp_path / "clr3d.png"), dtype=np.int16)
    shipped = np.asarray(Image.open(ICONS / "clr3d.png"), dtype=np.int16)
    assert shipped.shape == fresh.shape == (256, 256, 4)
    # a tolerance for other Pillow versions' resampling; the picture itself must not change
    assert np.abs(fresh - shipped).mean() < 1.0


def test_svg_icon_renders_like_the_png(qapp):
    """Cross-check of the two outputs: Qt's SVG renderer draws the shipped SVG like the PNG."""
    QtSvg = pytest.importorskip("PySide6.QtSvg")
    from PIL import Image
    from PySide6.QtCore import QByteArray
    from PySide6.QtGui import QImage, QPainter

    renderer = QtSvg.QSvgRenderer(QByteArray((ICONS / "clr3d.svg").read_bytes()))
    assert renderer.isValid()
    image = QImage(256, 256, QImage.Format.Format_RGBA8888)
    image.fill(0)
    painter = QPainter(image)
    painter.setRenderHint(QPainter.RenderHint.Antialiasing)
    renderer.render(painter)
    painter.end()
    svg = np.frombuffer(image.constBits(), np.uint8).reshape(256, 256, 4).astype(np.int16)
    png = np.asarray(Image.open(ICONS / "clr3d.png"), dtype=np.int16)
    diff = np.abs(svg - png).max(axis=-1)
    # edges and strokes antialias differently; the picture (colours, geometry) must be the same
    assert diff.mean() < 5 and (diff > 40).mean() < 0.06, (diff.mean(), (diff > 40).mean())


def test_icon_shows_a_highlighted_voxel_on_a_rounded_square():
    import io

    from PIL import Image

    rgba = np.asarray(Image.open(io.BytesIO(_make_icon().icon_png(64))))
    assert rgba.shape == (64, 64, 4)
    assert rgba[0, 0, 3] == 0 and rgba[32, 8, 3] == 255  # transparent rounded corner, opaque edge
    r, g, b = (rgba[..., i].astype(int) for i in range(3))
    orange = (r > 180) & (g > 90) & (b < 120)
    blue = (b > 140) & (r < 160)
    assert orange.sum() > 20 and blue.sum() > 5 * orange.sum()
    # the lifted voxel is the block's front top corner, which projects near the icon's centre
    rows, cols = np.nonzero(orange)
    assert abs(rows.mean() - 32) < 6 and abs(cols.mean() - 32) < 3


def test_make_icon_refuses_to_replace_other_icons_without_force(tmp_path):
    make_icon = _make_icon()
    (tmp_path / "clr3d.svg").write_text("<svg/>")
    with pytest.raises(FileExistsError, match="--force"):
        make_icon.write_icons(tmp_path)
    assert (tmp_path / "clr3d.svg").read_text() == "<svg/>"
    assert make_icon.main(["--out", str(tmp_path)]) == 2
    assert {p.name for p in make_icon.write_icons(tmp_path, force=True)} == {"clr3d.svg",
                                                                            "clr3d.png"}
    assert make_icon.write_icons(tmp_path) == []  # up to date: nothing rewritten


def _fake_program(folder: Path) -> Path:
    folder.mkdir(parents=True)
    prog = folder / "clr3d-gui"
    prog.write_text("#!/bin/sh\nexit 0\n")
    prog.chmod(prog.stat().st_mode | stat.S_IXUSR)
    return prog


def _run_install(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(INSTALL), *args], capture_output=True, text=True,
                          env={"PATH": os.environ.get("PATH", "/usr/bin:/bin"), **env},
                          timeout=60)


def test_install_desktop_entry_honours_xdg_data_home(tmp_path):
    prog = _fake_program(tmp_path / "my apps")
    data = tmp_path / "data"
    proc = _run_install("--exec", str(prog), env={"HOME": str(tmp_path / "home"),
                                                   "XDG_DATA_HOME": str(data)})
    assert proc.returncode == 0, proc.stderr
    entry = _entry(data / "applications" / "clr3d.desktop")
    assert entry["Exec"] == f'"{prog}"'  # a path with a space is quoted
    assert entry["TryExec"] == str(prog)
    assert entry["Icon"] == "clr3d" and entry["Name"] == "CLR3D"
    png = data / "icons" / "hicolor" / "256x256" / "apps" / "clr3d.png"
    svg = data / "icons" / "hicolor" / "scalable" / "apps" / "clr3d.svg"
    assert png.read_bytes() == (ICONS / "clr3d.png").read_bytes()
    assert svg.read_bytes() == (ICONS / "clr3d.svg").read_bytes()
    assert not (tmp_path / "home").exists()
    assert not list(data.rglob("*.tmp-*"))

    proc = _run_install("--uninstall", env={"HOME": str(tmp_path / "home"),
                                            "XDG_DATA_HOME": str(data)})
    assert proc.returncode == 0, proc.stderr
    assert not (data / "applications" / "clr3d.desktop").exists()
    assert not png.exists() and not svg.exists()


def test_install_desktop_entry_defaults_to_local_share(tmp_path):
    prog = _fake_program(tmp_path / "bin")
    proc = _run_install("--exec", str(prog), env={"HOME": str(tmp_path)})
    assert proc.returncode == 0, proc.stderr
    entry = _entry(tmp_path / ".local" / "share" / "applications" / "clr3d.desktop")
    assert entry["Exec"] == str(prog)


def test_install_desktop_entry_refuses_a_missing_program(tmp_path):
    proc = _run_install("--exec", str(tmp_path / "nowhere" / "clr3d-gui"),
                        env={"HOME": str(tmp_path)})
    assert proc.returncode == 2
    assert "no clr3d-gui program found" in proc.stderr and "--exec" in proc.stderr
    assert not (tmp_path / ".local").exists()
