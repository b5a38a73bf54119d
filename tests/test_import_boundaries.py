"""The core never imports Qt or the app, and `import clr3d_core` stays light."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)


def test_core_sources_do_not_import_qt_or_app():
    offenders = []
    for path in (ROOT / "clr3d_core").rglob("*.py"):
        for line in path.read_text().splitlines():
            stripped = line.strip()
            if stripped.startswith(("import ", "from ")):
                module = stripped.split()[1]
                if module.split(".")[0] in {"PySide6", "PyQt5", "PyQt6", "app"}:
                    offenders.append(f"{path.relative_to(ROOT)}: {stripped}")
    assert offenders == []


def test_core_and_cli_import_with_pyside6_blocked():
    # A meta-path finder that refuses PySide6 stands in for a machine without Qt installed.
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] == 'PySide6':\n"
        "            raise ImportError('PySide6 blocked for this test')\n"
        "sys.meta_path.insert(0, Block())\n"
        "import clr3d_core, clr3d_core.cli.main as m\n"
        "m.build_parser(m.load_commands())\n"
        "assert not any(k.startswith('PySide6') for k in sys.modules)\n"
        "print('ok')\n"
    )
    proc = _run(code)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


def test_import_core_does_not_load_heavy_modules():
    proc = _run(
        "import sys, clr3d_core, clr3d_core.scene, clr3d_core.cli.main as m\n"
        "m.build_parser(m.load_commands())\n"
        "heavy = [k for k in ('torch', 'open3d', 'pycolmap', 'sentence_transformers') if k in sys.modules]\n"
        "print(','.join(heavy))\n"
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ""
