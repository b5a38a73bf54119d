"""The 3D viewport: pictures from ``clr3d_core.render.MeshRenderer`` shown in a QLabel.

The viewport keeps *what* to show (mode, highlighted instances, heat, hidden layers) and *from
where* (an orbit around a centre, or a scene frame's camera) and asks the renderer for a picture
whenever one of them changes. Mouse: left drag orbits, right or middle drag pans, the wheel
zooms. While the mouse drags, pictures are rendered at a third of the size (scaled up); a full
size picture follows once the input settles. Renders are coalesced by a zero-delay timer, so a
burst of changes gives one render.

The renderer's camera conventions (OpenCV camera-to-world, z-up world) are those of
:mod:`clr3d_core.render`; the viewport only changes orbit parameters and never touches geometry.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import numpy as np
from PySide6.QtCore import QPoint, Qt, QTimer, Signal
from PySide6.QtGui import QImage, QPixmap
from PySide6.QtWidgets import QLabel, QSizePolicy, QWidget

log = logging.getLogger(__name__)

MODES = ("colour", "concept", "instance", "room", "highlight", "heatmap", "depth")
QUICK_FACTOR = 3
"""While dragging, pictures are rendered this many times smaller than the viewport."""
SETTLE_MS = 180
"""A full-size picture is rendered this long after the last drag or wheel event."""
MAX_WIDTH = 640
"""Full-size pictures are at most this wide (the viewport scales them up beyond it): a
640x465 highlight picture of a 73k-face room took 0.3-0.4 s on the 2 shared (busy) cores, 880x640
0.56 s."""


def to_pixmap(image: np.ndarray) -> QPixmap:
    """(H, W, 3) uint8 RGB -> QPixmap (copied, so the array may be freed)."""
    image = np.ascontiguousarray(image, dtype=np.uint8)
    h, w, _ = image.shape
    qimage = QImage(image.data, w, h, 3 * w, QImage.Format.Format_RGB888)
    return QPixmap.fromImage(qimage.copy())


@dataclass(frozen=True)
class Orbit:
    """Where the orbit camera is: ``center`` (3,) world metres, distance, angles in degrees.

    The camera sits at ``center + radius * (cos el cos az, cos el sin az, sin el)`` (z up) and
    looks at ``center`` (the convention of ``Camera.orbit``).
    """

    center: tuple[float, float, float]
    radius: float
    azimuth: float = -60.0
    elevation: float = 35.0
    fov_deg: float = 60.0

    @staticmethod
    def around(vertices: np.ndarray) -> "Orbit":
        """An orbit that frames the axis-aligned bounds of (V, 3) world-frame ``vertices``."""
        if len(vertices) == 0:
            return Orbit((0.0, 0.0, 0.0), 3.0)
        lo, hi = vertices.min(0), vertices.max(0)
        return Orbit(tuple(float(c) for c in (lo + hi) / 2.0),
                     max(float(np.linalg.norm(hi - lo)), 0.5) * 0.9, -60.0, 45.0)

    def orbited(self, d_azimuth: float, d_elevation: float) -> "Orbit":
        el = min(max(self.elevation + d_elevation, -89.0), 89.0)
        return dataclasses.replace(self, azimuth=(self.azimuth + d_azimuth) % 360.0, elevation=el)

    def zoomed(self, factor: float) -> "Orbit":
        return dataclasses.replace(self, radius=min(max(self.radius * factor, 0.05), 500.0))

    def panned(self, right: np.ndarray, down: np.ndarray, dx: float, dy: float,
               height_px: int) -> "Orbit":
        """Move the centre so the scene follows a drag of (dx, dy) pixels on a picture of
        ``height_px`` rows; ``right``/``down`` are the camera's world-frame x/y axes."""
        metres_per_px = 2.0 * self.radius * math.tan(math.radians(self.fov_deg) / 2.0) / max(
            height_px, 1)
        shift = metres_per_px * (dx * np.asarray(right) + dy * np.asarray(down))
        return dataclasses.replace(self, center=tuple(float(c) for c in
                                                      np.asarray(self.center) - shift))

    @staticmethod
    def through(c2w: np.ndarray, distance: float, fov_deg: float = 60.0) -> "Orbit":
        """The orbit whose camera sits at ``c2w``'s centre looking along its optical axis,
        pivoting ``distance`` metres ahead (to start orbiting from a frame's view)."""
        eye, forward = c2w[:3, 3], c2w[:3, 2] / np.linalg.norm(c2w[:3, 2])
        center = eye + distance * forward
        back = -forward
        el = math.degrees(math.asin(max(-1.0, min(1.0, float(back[2])))))
        az = math.degrees(math.atan2(float(back[1]), float(back[0])))
        return Orbit(tuple(float(c) for c in center), float(distance), az, el, fov_deg)


class Viewport(QLabel):
    """Shows renderings of a prepared scene's mesh and turns mouse input into camera moves."""

    rendered = Signal()
    """Emitted after each full-size picture."""
    failed = Signal(str)
    """Emitted with a message when the renderer raised."""

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.setMinimumSize(320, 240)
        self.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Ignored)
        self.setStyleSheet("background: #202020; color: #d0d0d0;")
        self.setText("No prepared scene: open a scene folder, then Fit")
        self.renderer = None
        self.mesh = None
        self.mode = "colour"
        self.highlight: tuple[int, ...] = ()
        self.heat: np.ndarray | None = None
        self.hidden: frozenset[tuple[str, int]] = frozenset()
        self.orbit = Orbit((0.0, 0.0, 0.0), 3.0)
        self.frame_camera = None
        self.fixed_size: tuple[int, int] | None = None
        self.rendering = None
        self.renders = 0
        self._quick = False
        self._drag_button = None
        self._drag_from = QPoint()
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.timeout.connect(self._render_pending)
        self._settle = QTimer(self)
        self._settle.setSingleShot(True)
        self._settle.setInterval(SETTLE_MS)
        self._settle.timeout.connect(lambda: self.request_render(quick=False))

    # --- what to show ---------------------------------------------------------------------
    def set_renderer(self, renderer, mesh, message: str | None = None) -> None:
        """Show ``mesh`` (a LabelledMesh) through ``renderer``; None clears the viewport."""
        self.renderer, self.mesh = renderer, mesh
        self.highlight, self.heat, self.hidden, self.frame_camera = (), None, frozenset(), None
        self.rendering = None
        if mesh is not None:
            self.orbit = Orbit.around(np.asarray(mesh.vertices))
        if renderer is None:
            self.clear()
            self.setText(message or "No prepared scene: open a scene folder, then Fit")
            return
        self.request_render()

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown render mode {mode!r}; choose one of {', '.join(MODES)}")
        self.mode = mode
        self.request_render()

    def set_highlight(self, ids) -> None:
        """Light the instances ``ids`` (and switch to highlight mode)."""
        self.highlight = tuple(int(i) for i in ids)
        self.mode = "highlight"
        self.request_render()

    def set_heat(self, heat: np.ndarray | None) -> None:
        """Show (V,) per-vertex ``heat`` in [0, 1] (and switch to heatmap mode)."""
        self.heat = None if heat is None else np.asarray(heat, np.float64)
        if heat is not None:
            self.mode = "heatmap"
        self.request_render()

    def set_hidden(self, hidden) -> None:
        """Hide the ``(layer, id)`` pairs in ``hidden`` (layer: concept / instance / room)."""
        self.hidden = frozenset((str(layer), int(i)) for layer, i in hidden)
        self.request_render()

    def view_frame(self, frame) -> None:
        """Look through a scene frame's camera (until the next drag)."""
        from clr3d_core.render import Camera

        self.frame_camera = Camera.from_frame(frame)
        self.request_render()

    def reset_view(self) -> None:
        self.frame_camera = None
        if self.mesh is not None:
            self.orbit = Orbit.around(np.asarray(self.mesh.vertices))
        self.request_render()

    # --- rendering --------------------------------------------------------------------------
    def render_size(self, quick: bool = False) -> tuple[int, int]:
        """(width, height) of the next picture."""
        if self.fixed_size is not None:
            w, h = self.fixed_size
        else:
            w, h = max(self.width(), 64), max(self.height(), 48)
            if w > MAX_WIDTH:
                w, h = MAX_WIDTH, max(int(round(h * MAX_WIDTH / w)), 48)
        if self.frame_camera is not None:  # keep the frame's aspect ratio, fit inside
            aspect = self.frame_camera.width / self.frame_camera.height
            w, h = (w, max(int(round(w / aspect)), 1)) if w / h < aspect else \
                (max(int(round(h * aspect)), 1), h)
        if quick:
            w, h = max(w // QUICK_FACTOR, 16), max(h // QUICK_FACTOR, 12)
        return int(w), int(h)

    def camera(self, width: int, height: int):
        """The ``clr3d_core.render.Camera`` of the current view at ``width`` x ``height``."""
        from clr3d_core.render import Camera

        if self.frame_camera is not None:
            return self.frame_camera.resized(width, height)
        o = self.orbit
        return Camera.orbit(np.asarray(o.center, np.float64), o.radius, o.azimuth, o.elevation,
                            width, height, fov_deg=o.fov_deg)

    def request_render(self, quick: bool = False) -> None:
        """Render soon (coalesced); ``quick`` renders small, for dragging."""
        if self.renderer is None:
            return
        self._quick = quick and (self._quick or not self._timer.isActive())
        self._timer.start(0)

    def render_now(self, quick: bool = False) -> None:
        """Render at once (the pending render, if any, is dropped)."""
        self._timer.stop()
        self._quick = quick
        self._render_pending()

    def _render_pending(self) -> None:
        if self.renderer is None:
            return
        quick = self._quick
        width, height = self.render_size(quick)
        mode = self.mode
        if mode == "heatmap" and self.heat is None:
            mode = "colour"
        try:
            rendering = self.renderer.render(self.camera(width, height), mode=mode,
                                             highlight=self.highlight, heat=self.heat,
                                             hidden=set(self.hidden))
        except Exception as exc:  # noqa: BLE001 - a failed render is a message, not a crash
            log.debug("render failed", exc_info=True)
            self.failed.emit(f"rendering failed: {exc}")
            return
        self.rendering = rendering
        self.renders += 1
        pixmap = to_pixmap(rendering.image)
        target = self.size()
        if quick or self.fixed_size is None:
            pixmap = pixmap.scaled(target, Qt.AspectRatioMode.KeepAspectRatio,
                                   Qt.TransformationMode.FastTransformation if quick
                                   else Qt.TransformationMode.SmoothTransformation)
        self.setPixmap(pixmap)
        if not quick:
            self.rendered.emit()

    def image(self) -> np.ndarray | None:
        """(H, W, 3) uint8 of the last picture, or None."""
        return None if self.rendering is None else np.asarray(self.rendering.image)

    # --- mouse --------------------------------------------------------------------------------
    def _leave_frame_camera(self) -> None:
        """Turn a frame camera into an orbit that starts where it is."""
        if self.frame_camera is None:
            return
        distance = self.orbit.radius
        r = self.rendering
        if r is not None:
            depth = np.asarray(r.depth)
            hit = depth[depth > 0]
            if hit.size:
                distance = float(np.median(hit))
        self.orbit = Orbit.through(np.asarray(self.frame_camera.c2w, np.float64), distance)
        self.frame_camera = None

    def mousePressEvent(self, event) -> None:  # noqa: N802 - Qt naming
        self._drag_button = event.button()
        self._drag_from = event.position().toPoint()
        event.accept()

    def mouseMoveEvent(self, event) -> None:  # noqa: N802 - Qt naming
        if self._drag_button is None or self.renderer is None:
            return
        pos = event.position().toPoint()
        dx, dy = pos.x() - self._drag_from.x(), pos.y() - self._drag_from.y()
        self._drag_from = pos
        self.drag(self._drag_button, dx, dy)
        event.accept()

    def mouseReleaseEvent(self, event) -> None:  # noqa: N802 - Qt naming
        self._drag_button = None
        self._settle.start()
        event.accept()

    def wheelEvent(self, event) -> None:  # noqa: N802 - Qt naming
        steps = event.angleDelta().y() / 120.0
        if steps and self.renderer is not None:
            self.zoom(steps)
        event.accept()

    def drag(self, button, dx: float, dy: float) -> None:
        """Apply a drag of (dx, dy) widget pixels with ``button`` (left orbits, else pans)."""
        self._leave_frame_camera()
        if button == Qt.MouseButton.LeftButton:
            self.orbit = self.orbit.orbited(-0.4 * dx, 0.3 * dy)
        else:
            cam = self.camera(*self.render_size())
            c2w = np.asarray(cam.c2w, np.float64)
            self.orbit = self.orbit.panned(c2w[:3, 0], c2w[:3, 1], dx, dy, max(self.height(), 1))
        self.request_render(quick=True)
        self._settle.start()

    def zoom(self, steps: float) -> None:
        """Zoom in by ``steps`` wheel notches (negative: out)."""
        self._leave_frame_camera()
        self.orbit = self.orbit.zoomed(0.85 ** steps)
        self.request_render(quick=True)
        self._settle.start()

    def resizeEvent(self, event) -> None:  # noqa: N802 - Qt naming
        super().resizeEvent(event)
        if self.renderer is not None and self.fixed_size is None:
            self._settle.start()
