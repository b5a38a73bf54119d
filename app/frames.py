"""The frame selector: one scene frame at a time, a slider to pick it, a button to look from it."""

from __future__ import annotations

from PySide6.QtCore import QBuffer, QByteArray, QIODevice, Qt
from PySide6.QtWidgets import QHBoxLayout, QLabel, QPushButton, QSlider, QVBoxLayout, QWidget

from .viewport import to_pixmap


def png_bytes(pixmap) -> bytes:
    """A QPixmap encoded as PNG."""
    data = QByteArray()
    buf = QBuffer(data)
    buf.open(QIODevice.OpenModeFlag.WriteOnly)
    pixmap.save(buf, "PNG")
    return bytes(data.data())


class FrameView(QWidget):
    """Shows one frame of the scene with a slider to pick it; ``look`` views it in 3D."""

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.image = QLabel("Open a scene folder (File > Open Scene, or drop a folder here)")
        self.image.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.image.setMinimumSize(320, 240)
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setEnabled(False)
        self.caption = QLabel("")
        self.look = QPushButton("View in 3D")
        self.look.setToolTip("show the 3D view from this frame's camera")
        self.look.setEnabled(False)
        layout = QVBoxLayout(self)
        layout.addWidget(self.image, 1)
        row = QHBoxLayout()
        row.addWidget(self.slider, 1)
        row.addWidget(self.caption)
        row.addWidget(self.look)
        layout.addLayout(row)
        self.scene = None
        self.slider.valueChanged.connect(self.show_frame)

    def set_scene(self, scene) -> None:
        """Browse the frames of ``scene`` (a SceneData)."""
        self.scene = scene
        self.slider.setEnabled(bool(scene.frames))
        self.look.setEnabled(bool(scene.frames) and scene.has_poses)
        self.slider.setRange(0, max(len(scene.frames) - 1, 0))
        self.slider.setValue(0)
        self.show_frame(0)

    def show_frame(self, index: int) -> None:
        from clr3d_core.scene.images import load_image

        if self.scene is None or not self.scene.frames:
            return
        frame = self.scene.frames[index]
        try:
            pixmap = to_pixmap(load_image(frame))
        except Exception as exc:  # noqa: BLE001 - a bad frame is a message, not a crash
            self.image.setText(str(exc))
            return
        self.image.setPixmap(pixmap.scaled(self.image.size(), Qt.AspectRatioMode.KeepAspectRatio,
                                           Qt.TransformationMode.SmoothTransformation))
        self.caption.setText(f"frame {index + 1}/{len(self.scene.frames)}  {frame.name}")
