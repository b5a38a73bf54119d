"""The main window: open a scene folder, see what it holds, browse its frames.

Scene loading (which validates every image) runs in a worker thread; errors are shown in the
window, never raised. Recent scenes and the window geometry persist in QSettings.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PySide6.QtCore import QSettings, Qt
from PySide6.QtGui import QAction, QImage, QPixmap
from PySide6.QtWidgets import (
    QFileDialog,
    QHBoxLayout,
    QLabel,
    QMainWindow,
    QMessageBox,
    QSlider,
    QSplitter,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from clr3d_core.scene.structures import SceneData

from . import workers

MAX_RECENT = 8


def _to_pixmap(image: np.ndarray) -> QPixmap:
    """(H, W, 3) uint8 RGB -> QPixmap (copied, so the array may be freed)."""
    image = np.ascontiguousarray(image)
    h, w, _ = image.shape
    qimage = QImage(image.data, w, h, 3 * w, QImage.Format.Format_RGB888)
    return QPixmap.fromImage(qimage.copy())


class FrameView(QWidget):
    """Shows one frame of the scene with a slider to pick it."""

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.image = QLabel("Open a scene folder (File > Open Scene, or drop a folder here)")
        self.image.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.image.setMinimumSize(320, 240)
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setEnabled(False)
        self.caption = QLabel("")
        layout = QVBoxLayout(self)
        layout.addWidget(self.image, 1)
        row = QHBoxLayout()
        row.addWidget(self.slider, 1)
        row.addWidget(self.caption)
        layout.addLayout(row)
        self.scene: SceneData | None = None
        self.slider.valueChanged.connect(self.show_frame)

    def set_scene(self, scene: SceneData) -> None:
        self.scene = scene
        self.slider.setEnabled(bool(scene.frames))
        self.slider.setRange(0, max(len(scene.frames) - 1, 0))
        self.slider.setValue(0)
        self.show_frame(0)

    def show_frame(self, index: int) -> None:
        from clr3d_core.scene.images import load_image

        if self.scene is None or not self.scene.frames:
            return
        frame = self.scene.frames[index]
        try:
            pixmap = _to_pixmap(load_image(frame))
        except Exception as exc:  # noqa: BLE001 - a bad frame is a message, not a crash
            self.image.setText(str(exc))
            return
        self.image.setPixmap(pixmap.scaled(self.image.size(), Qt.AspectRatioMode.KeepAspectRatio,
                                           Qt.TransformationMode.SmoothTransformation))
        self.caption.setText(f"frame {index + 1}/{len(self.scene.frames)}  {frame.name}")


class MainWindow(QMainWindow):
    def __init__(self, settings: QSettings | None = None) -> None:
        super().__init__()
        self.setWindowTitle("CLR3D")
        self.settings = settings or QSettings("CLR3D", "clr3d")
        self.scene: SceneData | None = None
        self._jobs: list[workers.Job] = []
        self.last_error: str | None = None

        self.frames = FrameView()
        self.info = QTableWidget(0, 2)
        self.info.setHorizontalHeaderLabels(["property", "value"])
        self.info.horizontalHeader().setStretchLastSection(True)
        self.info.verticalHeader().setVisible(False)
        splitter = QSplitter()
        splitter.addWidget(self.frames)
        splitter.addWidget(self.info)
        splitter.setStretchFactor(0, 3)
        splitter.setStretchFactor(1, 2)
        self.setCentralWidget(splitter)
        self.setAcceptDrops(True)
        self._build_menu()
        self.statusBar().showMessage("Ready")
        geometry = self.settings.value("window/geometry")
        if geometry is not None:
            self.restoreGeometry(geometry)
        else:
            self.resize(1100, 650)

    # --- menu -------------------------------------------------------------------------------
    def _build_menu(self) -> None:
        file_menu = self.menuBar().addMenu("&File")
        open_action = QAction("&Open Scene…", self)
        open_action.setShortcut("Ctrl+O")
        open_action.triggered.connect(self._choose_scene)
        file_menu.addAction(open_action)
        self.recent_menu = file_menu.addMenu("Recent Scenes")
        file_menu.addSeparator()
        quit_action = QAction("&Quit", self)
        quit_action.setShortcut("Ctrl+Q")
        quit_action.triggered.connect(self.close)
        file_menu.addAction(quit_action)
        self._refresh_recent()

    def recent_scenes(self) -> list[str]:
        value = self.settings.value("recent/scenes", [])
        if isinstance(value, str):
            value = [value]
        return [str(v) for v in (value or [])]

    def _refresh_recent(self) -> None:
        self.recent_menu.clear()
        for path in self.recent_scenes():
            action = QAction(path, self)
            action.triggered.connect(lambda _=False, p=path: self.open_scene(p))
            self.recent_menu.addAction(action)
        self.recent_menu.setEnabled(bool(self.recent_scenes()))

    def _remember(self, path: Path) -> None:
        recent = [str(path)] + [p for p in self.recent_scenes() if p != str(path)]
        self.settings.setValue("recent/scenes", recent[:MAX_RECENT])
        self._refresh_recent()

    def _choose_scene(self) -> None:
        path = QFileDialog.getExistingDirectory(self, "Open a scene folder")
        if path:
            self.open_scene(path)

    # --- drag and drop ------------------------------------------------------------------------
    def dragEnterEvent(self, event) -> None:  # noqa: N802 - Qt naming
        if event.mimeData().hasUrls():
            event.acceptProposedAction()

    def dropEvent(self, event) -> None:  # noqa: N802 - Qt naming
        urls = event.mimeData().urls()
        if urls:
            self.open_scene(urls[0].toLocalFile())

    # --- scenes -------------------------------------------------------------------------------
    def open_scene(self, path: str | Path, on_loaded=None, on_failed=None) -> workers.Job:
        """Load ``path`` in a worker thread; the window updates when it is done.

        ``on_loaded(scene)`` / ``on_failed(message)`` are called after the window has updated.
        """
        from clr3d_core.scene import load_scene

        path = Path(path).expanduser().absolute()
        self.statusBar().showMessage(f"Loading {path} …")
        job = workers.Job(lambda progress, cancel: load_scene(path))
        job.signals.finished.connect(lambda scene: self._scene_loaded(path, scene))
        job.signals.failed.connect(self.show_error)
        for callback, signal in ((on_loaded, job.signals.finished), (on_failed, job.signals.failed)):
            if callback is not None:
                signal.connect(callback)
            signal.connect(lambda _: self._jobs.remove(job))
        self._jobs.append(job)
        return workers.start(job)

    def _scene_loaded(self, path: Path, scene: SceneData) -> None:
        from clr3d_core.scene.summary import scene_summary, summary_rows

        self.scene = scene
        rows = summary_rows(scene_summary(scene))
        self.info.setRowCount(len(rows))
        for i, (key, value) in enumerate(rows):
            self.info.setItem(i, 0, QTableWidgetItem(key))
            self.info.setItem(i, 1, QTableWidgetItem(value))
        self.info.resizeColumnToContents(0)
        self.frames.set_scene(scene)
        self.setWindowTitle(f"CLR3D — {path.name}")
        self.statusBar().showMessage(f"Loaded {path} ({len(scene.frames)} frames, {scene.layout})")
        self._remember(path)

    def show_error(self, message: str) -> None:
        self.statusBar().showMessage(message)
        box = QMessageBox(QMessageBox.Icon.Warning, "CLR3D", message, parent=self)
        box.setModal(False)
        box.show()
        self.last_error = message

    def closeEvent(self, event) -> None:  # noqa: N802 - Qt naming
        self.settings.setValue("window/geometry", self.saveGeometry())
        super().closeEvent(event)
