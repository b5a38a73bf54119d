"""The main window: open a scene, fit and prepare it, ask questions, see the answers in 3D.

Every piece of core work (loading, fitting and preparing, answering, grounding a concept,
exporting) runs in a worker thread (:mod:`app.workers`, functions of :mod:`app.tasks`); its
result, failure or cancellation comes back as a signal, and errors are shown in the window,
never raised. Rendering runs on the GUI thread (a few milliseconds a picture). Recent scenes,
the window geometry, the question history and the last options persist in QSettings.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

from PySide6.QtCore import QSettings, Qt
from PySide6.QtGui import QAction
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QFileDialog,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QMainWindow,
    QMenu,
    QMessageBox,
    QProgressBar,
    QPushButton,
    QSplitter,
    QTableWidget,
    QTableWidgetItem,
    QTabWidget,
    QToolButton,
    QVBoxLayout,
    QWidget,
)

from . import tasks, workers
from .frames import FrameView
from .outputs import OutputsMixin
from .panels import AnswerPanel, LayerPanel, QuestionBox
from .viewport import MODES, Viewport

log = logging.getLogger(__name__)

MAX_RECENT = 8
FEATURES = ("lseg", "semantic")
HIDDEN_AT_START = ("ceiling",)
"""Concepts hidden when a scene is shown, so that views from above see into the rooms."""


class MainWindow(OutputsMixin, QMainWindow):
    def __init__(self, settings: QSettings | None = None) -> None:
        super().__init__()
        self.setWindowTitle("CLR3D")
        self.settings = settings or QSettings("CLR3D", "clr3d")
        self.scene = None
        self.prepared: tasks.Prepared | None = None
        self.answer = None
        self.last_error: str | None = None
        self._jobs: list[workers.Job] = []
        self._fit_job: workers.Job | None = None
        self._ask_seq = 0
        self._scene_rows: tuple[tuple[str, str], ...] = ()

        self.viewport = Viewport()
        self.viewport.failed.connect(self.show_error)
        self.frames = FrameView()
        self.question = QuestionBox()
        self.question.set_history(self._setting_list("ask/history"))
        self.question.asked.connect(self.ask)
        self.examples = QToolButton()
        self.examples.setText("Examples")
        self.examples.setToolTip("questions of every family written with this scene's own "
                                 "labels: pick one to ask it")
        self.examples.setPopupMode(QToolButton.ToolButtonPopupMode.InstantPopup)
        self.examples.setMenu(QMenu(self.examples))
        self.examples.setEnabled(False)
        self.answer_panel = AnswerPanel()
        self.answer_panel.step_selected.connect(self.viewport.set_highlight)
        self.answer_panel.step_selected.connect(lambda _ids: self._sync_mode())
        self.layers = LayerPanel()
        self.layers.hidden_changed.connect(self.viewport.set_hidden)
        self.info = QTableWidget(0, 2)
        self.info.setHorizontalHeaderLabels(["property", "value"])
        self.info.horizontalHeader().setStretchLastSection(True)
        self.info.verticalHeader().setVisible(False)
        self.setCentralWidget(self._build_body())
        self._build_status()
        self.setAcceptDrops(True)
        self._build_menu()
        self._set_busy(False)
        geometry = self.settings.value("window/geometry")
        if geometry is not None:
            self.restoreGeometry(geometry)
        else:
            self.resize(1280, 760)

    # --- layout -------------------------------------------------------------------------------
    def _build_body(self) -> QWidget:
        self.mode = QComboBox()
        self.mode.addItems(MODES)
        mode = str(self.settings.value("view/mode", "colour"))
        self.mode.setCurrentText(mode if mode in MODES else "colour")
        self.viewport.mode = self.mode.currentText()
        self.mode.currentTextChanged.connect(self.viewport.set_mode)
        self.heat_concept = QLineEdit()
        self.heat_concept.setPlaceholderText("heatmap of a concept, e.g. sofa")
        self.heat_concept.returnPressed.connect(lambda: self.show_heat(self.heat_concept.text()))
        reset = QPushButton("Reset view")
        reset.clicked.connect(self.viewport.reset_view)
        self.follow = QCheckBox("look at answers")
        self.follow.setToolTip("after an answer, view the scene from the frame that sees most "
                               "of the answer's objects")
        self.follow.setChecked(str(self.settings.value("view/follow", "true")) == "true")
        self.follow.toggled.connect(lambda on: self.settings.setValue("view/follow",
                                                                      "true" if on else "false"))
        bar = QHBoxLayout()
        bar.addWidget(QLabel("mode"))
        bar.addWidget(self.mode)
        bar.addWidget(self.heat_concept, 1)
        bar.addWidget(self.follow)
        bar.addWidget(reset)
        view_page = QWidget()
        v = QVBoxLayout(view_page)
        v.addLayout(bar)
        v.addWidget(self.viewport, 1)

        self.frames.look.clicked.connect(self.view_current_frame)
        self.tabs = QTabWidget()
        self.tabs.addTab(view_page, "3D view")
        self.tabs.addTab(self.frames, "Frames")

        ask_box = QWidget()
        a = QVBoxLayout(ask_box)
        a.setContentsMargins(0, 0, 0, 0)
        head = QHBoxLayout()
        head.addWidget(QLabel("Question (Up/Down: history)"), 1)
        head.addWidget(self.examples)
        a.addLayout(head)
        a.addWidget(self.question)
        a.addWidget(self.answer_panel, 1)
        side_tabs = QTabWidget()
        side_tabs.addTab(self.layers, "Layers")
        side_tabs.addTab(self.info, "Scene")
        side = QSplitter(Qt.Orientation.Vertical)
        side.addWidget(ask_box)
        side.addWidget(side_tabs)
        body = QSplitter()
        body.addWidget(self.tabs)
        body.addWidget(side)
        body.setStretchFactor(0, 3)
        body.setStretchFactor(1, 2)
        self._splitters = {"window/body": body, "window/side": side}
        for key, splitter in self._splitters.items():
            state = self.settings.value(key)
            if state is not None:
                splitter.restoreState(state)
        return body

    def _build_status(self) -> None:
        self.features = QComboBox()
        self.features.addItems(FEATURES)
        features = str(self.settings.value("fit/features", "lseg"))
        self.features.setCurrentText(features if features in FEATURES else "lseg")
        self.features.setToolTip("pixel features the scene is prepared with (semantic reads the "
                                 "ground-truth masks)")
        self.fit_button = QPushButton("Fit")
        self.fit_button.setToolTip("fit the field if needed and prepare the scene for questions")
        self.fit_button.clicked.connect(lambda: self.fit())
        self.progress = QProgressBar()
        self.progress.setMaximumWidth(260)
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.clicked.connect(self.cancel_fit)
        status = self.statusBar()
        status.addPermanentWidget(self.features)
        status.addPermanentWidget(self.fit_button)
        status.addPermanentWidget(self.progress)
        status.addPermanentWidget(self.cancel_button)
        status.showMessage("Ready")

    def _build_menu(self) -> None:
        def action(menu, text, slot, shortcut=None) -> QAction:
            act = QAction(text, self)
            if shortcut:
                act.setShortcut(shortcut)
            act.triggered.connect(slot)
            menu.addAction(act)
            return act

        file_menu = self.menuBar().addMenu("&File")
        action(file_menu, "&Open Scene…", self._choose_scene, "Ctrl+O")
        self.recent_menu = file_menu.addMenu("Recent Scenes")
        file_menu.addSeparator()
        self.export_action = action(file_menu, "&Export Meshes…", self._choose_export, "Ctrl+E")
        action(file_menu, "Save &Screenshot…", self._choose_screenshot, "Ctrl+S")
        action(file_menu, "Save &View Picture…", self._choose_view_picture)
        file_menu.addSeparator()
        action(file_menu, "&Quit", self.close, "Ctrl+Q")
        scene_menu = self.menuBar().addMenu("&Scene")
        self.fit_action = action(scene_menu, "&Fit and Prepare", lambda: self.fit(), "Ctrl+F")
        self.refit_action = action(scene_menu, "Prepare &Again", lambda: self.fit(force=True))
        self.cancel_action = action(scene_menu, "&Cancel", self.cancel_fit, "Esc")
        self._refresh_recent()

    # --- settings -----------------------------------------------------------------------------
    def _setting_list(self, key: str) -> list[str]:
        value = self.settings.value(key, [])
        if isinstance(value, str):
            value = [value]
        return [str(v) for v in (value or [])]

    def recent_scenes(self) -> list[str]:
        return self._setting_list("recent/scenes")

    def _refresh_recent(self) -> None:
        self.recent_menu.clear()
        for path in self.recent_scenes():
            act = QAction(path, self)
            act.triggered.connect(lambda _=False, p=path: self.open_scene(p))
            self.recent_menu.addAction(act)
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

    # --- jobs ---------------------------------------------------------------------------------
    def _run(self, fn: Callable, on_done: Callable, on_failed: Callable | None = None,
             on_cancelled: Callable | None = None, progress: bool = False) -> workers.Job:
        """Run ``fn(progress, cancel)`` in a worker; the callbacks run on the GUI thread."""
        job = workers.Job(fn)

        def forget(*_args) -> None:
            if job in self._jobs:
                self._jobs.remove(job)

        job.signals.finished.connect(self._guarded(on_done))
        job.signals.failed.connect(self._guarded(on_failed or self.show_error))
        if on_cancelled is not None:
            job.signals.cancelled.connect(self._guarded(on_cancelled))
        if progress:
            job.signals.progress.connect(self._show_progress)
        for signal in (job.signals.finished, job.signals.failed, job.signals.cancelled):
            signal.connect(forget)
        self._jobs.append(job)
        return workers.start(job)

    def _guarded(self, callback: Callable) -> Callable:
        """``callback`` with any exception it raises shown as a message instead."""
        def call(*args) -> None:
            try:
                callback(*args)
            except Exception as exc:  # noqa: BLE001 - a message, not a crash
                log.debug("a job's callback failed", exc_info=True)
                self.show_error(f"{type(exc).__name__}: {exc}")
        return call

    def busy(self) -> bool:
        """Whether a fit / prepare job is running."""
        return self._fit_job is not None

    def _set_busy(self, busy: bool) -> None:
        self.fit_button.setEnabled(not busy and self.scene is not None)
        self.fit_action.setEnabled(not busy and self.scene is not None)
        self.refit_action.setEnabled(not busy and self.scene is not None)
        self.features.setEnabled(not busy)
        self.cancel_button.setVisible(busy)
        self.cancel_action.setEnabled(busy)
        self.progress.setVisible(busy)
        self.export_action.setEnabled(not busy and self.prepared is not None)

    def _show_progress(self, done: int, total: int, message: str) -> None:
        self.progress.setRange(0, max(total, 0))
        self.progress.setValue(min(done, total) if total > 0 else 0)
        self.progress.setFormat(f"%p%  {message}" if message else "%p%")

    # --- scenes -------------------------------------------------------------------------------
    def open_scene(self, path: str | Path, on_loaded=None, on_failed=None) -> workers.Job:
        """Load ``path`` (and its prepared result, if cached) in a worker thread.

        ``on_loaded(scene)`` / ``on_failed(message)`` are called after the window has updated.
        """
        path = Path(path).expanduser().absolute()
        features = self.features.currentText()
        self.cancel_fit()  # a fit of the scene shown so far is of no use any more
        self.statusBar().showMessage(f"Loading {path} …")

        def done(loaded: tasks.Loaded) -> None:
            self._scene_loaded(path, loaded)
            if on_loaded is not None:
                on_loaded(loaded.scene)

        def failed(message: str) -> None:
            self.show_error(message)
            if on_failed is not None:
                on_failed(message)

        return self._run(lambda progress, cancel: tasks.load(path, features, progress, cancel),
                         done, failed)

    def _scene_loaded(self, path: Path, loaded: tasks.Loaded) -> None:
        self.scene = loaded.scene
        self._scene_rows = loaded.summary
        self.frames.set_scene(loaded.scene)
        self.setWindowTitle(f"CLR3D — {path.name}")
        self._remember(path)
        self._set_prepared(loaded.prepared)
        note = ("prepared" if loaded.prepared is not None
                else "not prepared yet: press Fit to fit and prepare it")
        self.statusBar().showMessage(f"Loaded {path} ({len(loaded.scene.frames)} frames, "
                                     f"{loaded.scene.layout}); {note}")

    def _fill_info(self) -> None:
        rows = list(self._scene_rows)
        if self.prepared is not None:
            p = self.prepared.prepared
            rows += [("prepared with", f"{p.features} features, {p.method} instances"),
                     ("instances", str(len(p.instances))),
                     ("rooms", ", ".join(f"{r.id}: {r.type}" for r in p.rooms) or "none"),
                     ("mesh", f"{p.mesh.n_vertices} vertices, {p.mesh.n_faces} faces")]
            rows += [("note", n) for n in p.notes]
        self.info.setRowCount(len(rows))
        for i, (key, value) in enumerate(rows):
            self.info.setItem(i, 0, QTableWidgetItem(key))
            self.info.setItem(i, 1, QTableWidgetItem(value))
        self.info.resizeColumnToContents(0)

    def _set_prepared(self, prepared: tasks.Prepared | None) -> None:
        """Show a prepared scene (None: the loaded scene is not prepared)."""
        self.prepared = prepared
        self.answer = None
        self.answer_panel.show_message("")
        if prepared is None:
            self.viewport.set_renderer(None, None, "Not prepared yet: press Fit")
            self.layers.set_layers({})
        else:
            p = prepared.prepared
            self.viewport.set_renderer(prepared.renderer, p.mesh, prepared.renderer_error)
            self.layers.set_layers(tasks.layer_rows(prepared))
            for ident, name, _rgb in tasks.layer_rows(prepared)["concept"]:
                if name in HIDDEN_AT_START:
                    self.layers.set_visible("concept", ident, False)
            self.question.set_concepts(tasks.known_concepts(p))
            if prepared.renderer_error:
                self.statusBar().showMessage(prepared.renderer_error)
        self._fill_examples()
        self._fill_info()
        self._set_busy(self.busy())

    def _fill_examples(self) -> None:
        """The Examples menu: questions written with the prepared scene's labels (none and
        disabled while nothing is prepared)."""
        from clr3d_core.prepare.ask import examples_for

        menu = self.examples.menu()
        menu.clear()
        if self.prepared is not None:
            for q in examples_for(self.prepared.prepared):
                menu.addAction(q, lambda q=q: self.question.submit(q))
        self.examples.setEnabled(bool(menu.actions()))

    def set_prepared(self, prepared) -> None:
        """Show a ``PreparedScene`` built elsewhere (its renderer is built here)."""
        self._set_prepared(tasks.with_renderer(prepared))

    # --- fit ----------------------------------------------------------------------------------
    def fit(self, force: bool = False, on_done=None, on_failed=None) -> workers.Job | None:
        """Fit (if the scene has no field) and prepare the scene in a worker; Cancel stops it.

        The previous prepared state stays shown and usable until the new one is complete; a
        cancelled or failed fit leaves it as it was.
        """
        if self.scene is None:
            self.show_error("Open a scene folder first")
            return None
        if self._fit_job is not None:
            self.statusBar().showMessage("A fit is already running")
            return None
        scene, features = self.scene, self.features.currentText()
        preset = str(self.settings.value("fit/preset", "fast"))
        iterations, voxel_size = self._fit_overrides()
        self.settings.setValue("fit/features", features)

        def finish() -> None:
            self._fit_job = None
            self._set_busy(False)

        def done(prepared: tasks.Prepared) -> None:
            finish()
            if scene is not self.scene:  # another scene was opened meanwhile
                return
            self._set_prepared(prepared)
            self.statusBar().showMessage(f"Prepared {scene.root} ({features} features)")
            if on_done is not None:
                on_done(prepared)

        def failed(message: str) -> None:
            finish()
            self.show_error(message)
            if on_failed is not None:
                on_failed(message)

        def cancelled() -> None:
            finish()
            self.statusBar().showMessage("Fit cancelled; the previous state is kept")
            if on_failed is not None:
                on_failed("cancelled")

        self._show_progress(0, 0, "starting")
        self._fit_job = self._run(
            lambda progress, cancel: tasks.prepare(scene, features, preset, force, iterations,
                                                   voxel_size, progress, cancel),
            done, failed, cancelled, progress=True)
        self._set_busy(True)
        self.statusBar().showMessage(f"Fitting and preparing {scene.root} …")
        return self._fit_job

    def _fit_overrides(self) -> tuple[int | None, float | None]:
        """Optional ``fit/iterations`` and ``fit/voxel_size`` settings (None: the preset's)."""
        out = []
        for key, kind in (("fit/iterations", int), ("fit/voxel_size", float)):
            value = self.settings.value(key)
            try:
                out.append(None if value in (None, "") else kind(value))
            except (TypeError, ValueError):
                self._message(f"ignoring the setting {key}={value!r}: not a number")
                out.append(None)
        return out[0], out[1]

    def cancel_fit(self) -> None:
        if self._fit_job is not None:
            self._fit_job.cancel_token.cancel()
            self.statusBar().showMessage("Cancelling …")

    # --- questions ------------------------------------------------------------------------------
    def ask(self, question: str, on_done=None, on_failed=None) -> workers.Job | None:
        """Answer ``question`` in a worker; the answer, its trace and highlight then show."""
        question = question.strip()
        if self.prepared is None:
            message = "Prepare the scene first (Fit) to ask questions"
            self.answer_panel.show_message(message)
            self._message(message)
            if on_failed is not None:
                on_failed(message)
            return None
        if self.question.text().strip() != question:
            self.question.setText(question)
        if question not in self.question.history:
            self.question.set_history(self.question.history + [question])
        self.settings.setValue("ask/history", self.question.history)
        self._ask_seq += 1
        seq, prepared = self._ask_seq, self.prepared
        self.statusBar().showMessage(f"Asking: {question}")

        def done(answer) -> None:
            if seq != self._ask_seq or prepared is not self.prepared:
                return
            self.answer = answer
            members = tasks.room_members(prepared.prepared)
            self.answer_panel.show_answer(answer, members)
            self.viewport.set_highlight(answer.highlight)
            if self.follow.isChecked():
                self.look_at_instances(answer.highlight)
            self._sync_mode()
            text = f"{question} → {answer.answer}"
            if answer.error:
                text += f" ({answer.error})"
            self.statusBar().showMessage(text)
            if on_done is not None:
                on_done(answer)

        def failed(message: str) -> None:
            if seq == self._ask_seq:
                self.answer_panel.show_message(message)
                self._message(message)
            if on_failed is not None:
                on_failed(message)

        return self._run(lambda progress, cancel: tasks.ask(prepared, question),
                         done, failed)

    def show_heat(self, concept: str) -> workers.Job | None:
        """Ground ``concept`` (worker) and show its per-vertex heatmap."""
        concept = concept.strip()
        if not concept:
            return None
        if self.prepared is None:
            self._message("Prepare the scene first (Fit) to see a concept heatmap")
            return None
        scene, prepared = self.scene, self.prepared
        self.statusBar().showMessage(f"Grounding {concept!r} …")

        def done(heat) -> None:
            if prepared is self.prepared:
                self.viewport.set_heat(heat)
                self._sync_mode()
                self.statusBar().showMessage(f"heatmap of {concept!r}")

        return self._run(lambda progress, cancel: tasks.concept_heat(
            scene, prepared, concept, progress, cancel), done)

    def _sync_mode(self) -> None:
        self.mode.blockSignals(True)
        self.mode.setCurrentText(self.viewport.mode)
        self.mode.blockSignals(False)

    def look_at_instances(self, ids) -> int | None:
        """View the scene from the frame that sees most of the instances ``ids``; returns its
        index (None when there is nothing to look at)."""
        if not ids or self.scene is None or self.prepared is None or \
                self.prepared.renderer is None or not self.scene.has_poses:
            return None
        index = tasks.best_frame(self.prepared, self.scene, ids)
        if index is not None:
            self.viewport.view_frame(self.scene.frames[index])
        return index

    def view_current_frame(self) -> None:
        """Look through the camera of the frame shown in the frame selector."""
        if self.scene is None or not self.scene.frames:
            return
        if self.viewport.renderer is None:
            self._message("The 3D view needs a prepared scene (Fit)")
            return
        try:
            self.viewport.view_frame(self.scene.frames[self.frames.slider.value()])
        except Exception as exc:  # noqa: BLE001 - a message, not a crash
            self.show_error(f"cannot view this frame: {exc}")
            return
        self.tabs.setCurrentIndex(0)

    # --- messages -----------------------------------------------------------------------------
    def _message(self, message: str) -> None:
        """A problem the user can fix, shown in the status bar (no dialog)."""
        self.last_error = message
        self.statusBar().showMessage(message.splitlines()[0])

    def show_error(self, message: str) -> None:
        self.statusBar().showMessage(message.splitlines()[0] if message else message)
        box = QMessageBox(QMessageBox.Icon.Warning, "CLR3D", message, parent=self)
        box.setModal(False)
        box.show()
        self.last_error = message

    def closeEvent(self, event) -> None:  # noqa: N802 - Qt naming
        self.cancel_fit()
        self.settings.setValue("window/geometry", self.saveGeometry())
        for key, splitter in self._splitters.items():
            self.settings.setValue(key, splitter.saveState())
        self.settings.setValue("view/mode", self.viewport.mode)
        self.settings.setValue("fit/features", self.features.currentText())
        super().closeEvent(event)
