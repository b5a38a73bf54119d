"""PyInstaller entry script of the bundled ``clr3d-gui`` workstation (the ``clr3d-gui`` console script)."""

import sys

from app.main import main

if __name__ == "__main__":
    sys.exit(main())
