"""PyInstaller entry script of the bundled ``clr3d`` command (the ``clr3d`` console script)."""

import sys

from clr3d_core.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
