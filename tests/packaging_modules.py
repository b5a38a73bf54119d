"""Import the scripts of packaging/ (not a package: they are run as files) for the tests."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]


def load_packaging_module(name: str) -> ModuleType:
    """``packaging/<name>.py`` as the module ``clr3d_packaging_<name>`` (registered in
    sys.modules, as dataclasses need)."""
    module_name = f"clr3d_packaging_{name}"
    if module_name in sys.modules:
        return sys.modules[module_name]
    spec = importlib.util.spec_from_file_location(module_name, ROOT / "packaging" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[module_name]
        raise
    return module
