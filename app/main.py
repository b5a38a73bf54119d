"""Entry point of ``clr3d-gui``.

Arguments are parsed before Qt is imported, so ``clr3d-gui --help`` needs no display. The scripted
mode ``clr3d-gui --scene SCENE --screenshot PNG`` opens the window on a scene, saves a screenshot
of the whole window once the scene is shown, and quits (exit 2 if the scene cannot be opened).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="clr3d-gui",
        description="CLR3D workstation: open a scene folder and explore it.",
    )
    parser.add_argument("--scene", type=Path, help="scene folder to open at start")
    parser.add_argument("--screenshot", type=Path, metavar="PNG",
                        help="scripted mode: save a screenshot of the window to PNG and quit "
                             "(needs --scene)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.screenshot is not None and args.scene is None:
        build_parser().error("--screenshot needs --scene")

    from PySide6.QtWidgets import QApplication

    from .window import MainWindow

    app = QApplication.instance() or QApplication(sys.argv[:1])
    window = MainWindow()
    window.show()
    status = {"code": 0}
    if args.scene is not None:
        on_loaded = on_failed = None
        if args.screenshot is not None:
            def on_loaded(_scene: object) -> None:
                from clr3d_core import storage

                app.processEvents()
                storage.write_bytes(args.screenshot, _png_bytes(window.grab()))
                app.quit()

            def on_failed(message: str) -> None:
                print(f"clr3d-gui: error: {message}", file=sys.stderr)
                status["code"] = 2
                app.quit()

        window.open_scene(args.scene, on_loaded=on_loaded, on_failed=on_failed)
    app.exec()
    return status["code"]


def _png_bytes(pixmap) -> bytes:
    from PySide6.QtCore import QBuffer, QByteArray, QIODevice

    data = QByteArray()
    buf = QBuffer(data)
    buf.open(QIODevice.OpenModeFlag.WriteOnly)
    pixmap.save(buf, "PNG")
    return bytes(data.data())


if __name__ == "__main__":
    sys.exit(main())
