"""What the window writes: segmented mesh exports, screenshots, pictures of the 3D view.

:class:`OutputsMixin` is part of :class:`app.window.MainWindow` (it uses the window's scene,
prepared state, settings, viewport and job runner); exports run in a worker, pictures are
encoded on the GUI thread and written atomically through :mod:`clr3d_core.storage`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from PySide6.QtWidgets import QFileDialog

from . import tasks, workers


class OutputsMixin:
    """Export and picture actions of the main window."""

    def _choose_export(self) -> None:
        from .export_dialog import ExportDialog

        if self.prepared is None:
            self._message("Prepare the scene first (Fit) to export meshes")
            return
        default = str(self.scene.output_dir / "export") if self.scene is not None else ""
        dialog = ExportDialog(str(self.settings.value("export/folder", default)),
                              str(self.settings.value("export/by", "instance")),
                              str(self.settings.value("export/format", "ply")), self)
        if dialog.exec():
            self.export(dialog.choice())

    def export(self, choice, on_done=None) -> workers.Job | None:
        """Export segmented meshes as ``choice`` (an ExportChoice) says, in a worker."""
        if self.prepared is None:
            return None
        self.settings.setValue("export/folder", str(choice.folder))
        self.settings.setValue("export/by", choice.by)
        self.settings.setValue("export/format", choice.fmt)
        prepared = self.prepared.prepared

        def done(result: dict) -> None:
            parts = result.get("parts")
            count = len(parts) if isinstance(parts, (list, tuple)) else parts
            self.statusBar().showMessage(f"Exported {count} parts to {choice.folder}")
            if on_done is not None:
                on_done(result)

        self.statusBar().showMessage(f"Exporting to {choice.folder} …")
        return self._run(lambda progress, cancel: tasks.export(
            prepared, choice.folder, choice.by, choice.fmt, choice.force, progress, cancel), done)

    def screenshot_png(self) -> bytes:
        """A PNG of the whole window."""
        from .frames import png_bytes

        return png_bytes(self.grab())

    def save_screenshot(self, path: str | Path) -> None:
        from clr3d_core import storage

        storage.write_bytes(path, self.screenshot_png())

    def save_view_picture(self, path: str | Path) -> None:
        """The viewport's last picture with its legend (and the answer as title)."""
        from clr3d_core import storage
        from clr3d_core.render import picture_with_legend

        if self.viewport.rendering is None:
            raise ValueError("the 3D view shows nothing yet")
        title = "" if self.answer is None else f"{self.question.text()} → {self.answer.answer}"
        storage.write_png(path, picture_with_legend(self.viewport.rendering, title=title))

    def _choose_screenshot(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Save a screenshot", "clr3d.png",
                                              "PNG images (*.png)")
        if path:
            self._save_safely(self.save_screenshot, path)

    def _choose_view_picture(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Save the 3D view", "view.png",
                                              "PNG images (*.png)")
        if path:
            self._save_safely(self.save_view_picture, path)

    def _save_safely(self, save: Callable, path: str) -> None:
        try:
            save(path)
        except Exception as exc:  # noqa: BLE001 - a message, not a crash
            self.show_error(f"{path}: cannot save: {exc}")
        else:
            self.statusBar().showMessage(f"Saved {path}")
