"""Entry point of ``clr3d-gui``.

Arguments are parsed before Qt is imported, so ``clr3d-gui --help`` needs no display.

Scripted mode (for docs and tests)::

    clr3d-gui --scene SCENE [--features lseg|semantic] [--ask QUESTION] --screenshot PNG

opens the window on the scene, fits and prepares it (preset "fast") when it has no current
prepared result, asks the question, waits for the 3D view to be rendered, saves a screenshot of
the whole window and quits. Exit codes: 0 done, 2 the scene cannot be opened or the question
cannot be read, 1 fitting, preparing or saving failed. The answer is printed on stdout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="clr3d-gui",
        description="CLR3D workstation: open a scene folder, ask questions, see the answers "
                    "highlighted in 3D, export segmented meshes.",
    )
    parser.add_argument("--scene", type=Path, help="scene folder to open at start")
    parser.add_argument("--features", choices=("lseg", "semantic"), default=None,
                        help="pixel features to prepare the scene with (default: the last used, "
                             "else lseg)")
    parser.add_argument("--ask", metavar="QUESTION", default=None,
                        help="ask this question once the scene is prepared (needs --scene)")
    parser.add_argument("--screenshot", type=Path, metavar="PNG",
                        help="scripted mode: prepare the scene if needed, ask --ask, save a "
                             "screenshot of the window to PNG and quit (needs --scene)")
    return parser


class Script:
    """The scripted run: open -> (fit) -> (ask) -> screenshot -> quit, one step per callback."""

    def __init__(self, app, window, args: argparse.Namespace) -> None:
        self.app, self.window, self.args = app, window, args
        self.code = 0
        self._last_progress: tuple[int, str] = (-1, "")

    def fail(self, code: int, message: str) -> None:
        print(f"clr3d-gui: error: {message}", file=sys.stderr)
        self.code = code
        self.app.quit()

    def start(self) -> None:
        self.window.open_scene(self.args.scene, on_loaded=self.loaded,
                               on_failed=lambda m: self.fail(2, m))

    def loaded(self, _scene) -> None:
        if self.window.prepared is None and (self.args.screenshot or self.args.ask):
            print(f"clr3d-gui: fitting and preparing {self.args.scene} (preset fast) …",
                  file=sys.stderr)
            job = self.window.fit(on_done=lambda _p: self.prepared(),
                                  on_failed=lambda m: self.fail(
                                      1, f"preparing the scene failed: {m}"))
            if job is not None:
                job.signals.progress.connect(self.progress)
        else:
            self.prepared()

    def progress(self, done: int, total: int, message: str) -> None:
        """Report the fit on stderr at every tenth of the way and whenever its stage changes."""
        tenth = int(10 * done / total) if total > 0 else 0
        stage = message.split()[0] if message.strip() else ""
        if (tenth, stage) != self._last_progress:
            self._last_progress = (tenth, stage)
            print(f"  {message or 'working'}: {done}/{total}", file=sys.stderr)

    def prepared(self) -> None:
        if self.args.ask:
            self.window.ask(self.args.ask, on_done=self.answered,
                            on_failed=lambda m: self.fail(2, m))
        else:
            self.finish()

    def answered(self, answer) -> None:
        line = f"{answer.question} -> {answer.answer}"
        print(line + (f" ({answer.error})" if answer.error else ""))
        self.finish()

    def finish(self) -> None:
        if self.args.screenshot is None:
            return
        viewport = self.window.viewport
        if viewport.renderer is not None:
            viewport.render_now()
        self.app.processEvents()
        try:
            self.window.save_screenshot(self.args.screenshot)
        except OSError as exc:
            self.fail(1, f"{self.args.screenshot}: cannot save the screenshot: {exc}")
            return
        self.app.quit()


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.scene is None and (args.screenshot is not None or args.ask is not None):
        parser.error("--screenshot and --ask need --scene")

    from PySide6.QtWidgets import QApplication

    from .window import MainWindow

    app = QApplication.instance() or QApplication(sys.argv[:1])
    window = MainWindow()
    if args.features is not None:
        window.features.setCurrentText(args.features)
    window.show()
    script = Script(app, window, args)
    if args.scene is not None:
        script.start()
    app.exec()
    return script.code


if __name__ == "__main__":
    sys.exit(main())
