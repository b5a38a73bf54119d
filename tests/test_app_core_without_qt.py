"""What the GUI drives also runs where PySide6 is not installed: the core and its CLI never
need Qt. A meta-path finder that refuses PySide6 stands in for such a machine."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

BLOCK = (
    "import sys\n"
    "class Block:\n"
    "    def find_spec(self, name, path=None, target=None):\n"
    "        if name.split('.')[0] == 'PySide6':\n"
    "            raise ImportError('PySide6 blocked for this test')\n"
    "sys.meta_path.insert(0, Block())\n"
)


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", BLOCK + code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)


def test_blocker_really_blocks_pyside6():
    proc = _run("import PySide6\n")
    assert proc.returncode != 0
    assert "PySide6 blocked" in proc.stderr


def test_info_and_render_run_without_pyside6(tiny_scene, tmp_path):
    pytest.importorskip("open3d")
    from prepared_fixture import make_prepared

    scene = tiny_scene(n=3)
    prepared = tmp_path / "prepared"
    make_prepared(prepared)
    out = tmp_path / "view.png"
    code = (
        "import json, sys\n"
        "from clr3d_core.cli.main import main\n"
        f"assert main(['info', {str(scene)!r}, '--json']) == 0\n"
        f"assert main(['render', {str(prepared)!r}, '--features', 'semantic', '--mode',"
        f" 'instance', '--size', '64x48', '--out', {str(out)!r}]) == 0\n"
        "assert not any(k.startswith('PySide6') for k in sys.modules)\n"
    )
    proc = _run(code)
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout.splitlines()[0])
    assert info["frames"] == 3
    from PIL import Image

    with Image.open(out) as im:
        assert im.width >= 64
