"""The side panels: the question box, the answer with its program trace, the layer list.

They only show what the core returned and emit what the user picked; the window wires them to
the viewport and to the worker jobs.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from PySide6.QtCore import QStringListModel, Qt, QTimer, Signal
from PySide6.QtGui import QColor, QFont, QIcon, QPixmap
from PySide6.QtWidgets import (
    QCompleter,
    QLabel,
    QLineEdit,
    QListWidget,
    QListWidgetItem,
    QTreeWidget,
    QTreeWidgetItem,
    QVBoxLayout,
    QWidget,
)

MAX_HISTORY = 50
LAYERS = (("concept", "Concepts"), ("instance", "Instances"), ("room", "Rooms"))
ID_ROLE = Qt.ItemDataRole.UserRole
_COMPLETER_KEYS = (Qt.Key.Key_Return, Qt.Key.Key_Enter, Qt.Key.Key_Tab, Qt.Key.Key_Backtab,
                   Qt.Key.Key_Escape)
LAYER_ROLE = Qt.ItemDataRole.UserRole + 1


class QuestionBox(QLineEdit):
    """A line edit with a history (Up / Down) and completion of the word being typed.

    ``asked(question)`` is emitted on Return with a non-empty question, which also enters the
    history (most recent last, no repeats).
    """

    asked = Signal(str)

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setPlaceholderText("Ask a question, e.g. How many chairs are there?")
        self.history: list[str] = []
        self._cursor = 0
        self._draft = ""
        self._completed = False
        self._words = QStringListModel(self)
        self.completer_ = QCompleter(self._words, self)
        self.completer_.setCaseSensitivity(Qt.CaseSensitivity.CaseInsensitive)
        self.completer_.setCompletionMode(QCompleter.CompletionMode.PopupCompletion)
        self.completer_.setWidget(self)
        self.completer_.activated.connect(self.insert_completion)
        self.textEdited.connect(self._complete)
        self.returnPressed.connect(self._submit)

    def set_concepts(self, words: Iterable[str]) -> None:
        """The words offered while typing (concept words, instance labels)."""
        self._words.setStringList(sorted({w for w in words if w}))

    def concepts(self) -> list[str]:
        return self._words.stringList()

    def set_history(self, history: Sequence[str]) -> None:
        self.history = [str(h) for h in history][-MAX_HISTORY:]
        self._cursor = len(self.history)

    def _prefix(self) -> str:
        text = self.text()[:self.cursorPosition()]
        return text.split(" ")[-1] if text else ""

    def _complete(self, _text: str) -> None:
        prefix = self._prefix()
        if len(prefix) < 2:
            self.completer_.popup().hide()
            return
        self.completer_.setCompletionPrefix(prefix)
        if self.completer_.completionCount() and not (
                self.completer_.completionCount() == 1
                and self.completer_.currentCompletion().lower() == prefix.lower()):
            self.completer_.complete()
        else:
            self.completer_.popup().hide()

    def insert_completion(self, word: str) -> None:
        """Replace the word being typed by ``word``."""
        self._completed = True  # the key that picked it is still being delivered
        QTimer.singleShot(0, self._completion_done)
        pos = self.cursorPosition()
        before = self.text()[:pos]
        start = len(before) - len(self._prefix())
        self.setText(self.text()[:start] + word + self.text()[pos:])
        self.setCursorPosition(start + len(word))

    def _completion_done(self) -> None:
        self._completed = False

    def submit(self, question: str) -> None:
        """Put ``question`` in the box and ask it, as Return does."""
        self.setText(question)
        self._submit()

    def _submit(self) -> None:
        question = self.text().strip()
        if not question:
            return
        if question in self.history:
            self.history.remove(question)
        self.history = (self.history + [question])[-MAX_HISTORY:]
        self._cursor = len(self.history)
        self.asked.emit(question)

    def keyPressEvent(self, event) -> None:  # noqa: N802 - Qt naming
        popup = self.completer_.popup()
        key = event.key()
        if key in _COMPLETER_KEYS and (popup.isVisible() or self._completed):
            # the completer takes these while its popup shows (Return picks a word): the key
            # must not also submit the question
            event.ignore()
            return
        if key == Qt.Key.Key_Up and not popup.isVisible():
            self.step_history(-1)
            return
        if key == Qt.Key.Key_Down and not popup.isVisible():
            self.step_history(+1)
            return
        super().keyPressEvent(event)

    def step_history(self, delta: int) -> None:
        """Show the previous (-1) or next (+1) question; past the newest, the draft returns."""
        if not self.history:
            return
        if self._cursor == len(self.history):
            self._draft = self.text()
        self._cursor = min(max(self._cursor + delta, 0), len(self.history))
        self.setText(self.history[self._cursor] if self._cursor < len(self.history)
                     else self._draft)


class AnswerPanel(QWidget):
    """The answer in large type, the program, and its trace (one row per executed step).

    ``step_selected(ids)`` carries the instance ids of the clicked step (its objects; for a
    number or yes/no step, the objects of the steps it was computed from).
    """

    step_selected = Signal(tuple)

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.answer = QLabel("")
        font = QFont()
        font.setPointSize(16)
        font.setBold(True)
        self.answer.setFont(font)
        self.answer.setWordWrap(True)
        self.answer.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.program = QLabel("")
        self.program.setWordWrap(True)
        self.program.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.trace = QListWidget()
        self.trace.itemClicked.connect(self._clicked)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.answer)
        layout.addWidget(self.program)
        layout.addWidget(self.trace, 1)
        self._steps: tuple = ()
        self._rooms: dict[int, tuple[int, ...]] = {}

    def show_answer(self, answer, room_members: dict[int, tuple[int, ...]] | None = None) -> None:
        """Show an ``Answer`` (answer, program, trace); ``room_members``: room id -> instance
        ids, used when a clicked step gives rooms."""
        self._steps = tuple(answer.trace)
        self._rooms = dict(room_members or {})
        self.answer.setText(str(answer.answer))
        why = "\n".join([getattr(answer, "error", "")] + [
            f"{w!r} is no concept CLR3D knows, nor another word for one"
            for w in getattr(answer, "unnamed", ())]).strip()
        self.program.setText(f"{answer.program}    ({answer.ms:.0f} ms)"
                             + (f"\n{why}" if why else ""))
        self.trace.clear()
        for step in self._steps:
            args = f"[{', '.join(step.args)}]" if step.args else ""
            inputs = f"({', '.join(str(i) for i in step.inputs)})"
            item = QListWidgetItem(f"{step.index}  {step.op}{args}{inputs}  →  {step.summary}")
            item.setData(ID_ROLE, step.index)
            self.trace.addItem(item)

    def show_message(self, text: str) -> None:
        """Show ``text`` (e.g. why a question could not be answered) instead of an answer."""
        self._steps = ()
        self.answer.setText("")
        self.program.setText(text)
        self.trace.clear()

    def step_ids(self, index: int) -> tuple[int, ...]:
        """The instance ids step ``index`` stands for (see the class docstring)."""
        ids: set[int] = set()

        def collect(i: int) -> None:
            step = self._steps[i]
            if step.type == "objects":
                ids.update(int(v) for v in step.value)
            elif step.type == "object":
                ids.add(int(step.value))
            elif step.type == "rooms":
                for r in step.value:
                    ids.update(self._rooms.get(int(r), ()))
            else:
                for j in step.inputs:
                    collect(j)

        collect(index)
        return tuple(sorted(ids))

    def _clicked(self, item: QListWidgetItem) -> None:
        self.step_selected.emit(self.step_ids(int(item.data(ID_ROLE))))


def swatch(rgb) -> QIcon:
    pixmap = QPixmap(14, 14)
    pixmap.fill(QColor(*(int(c) for c in rgb)))
    return QIcon(pixmap)


class LayerPanel(QTreeWidget):
    """Concepts, instances and rooms with colour swatches; unchecking hides one.

    ``hidden_changed(pairs)`` carries the frozenset of unchecked ``(layer, id)`` pairs.
    """

    hidden_changed = Signal(frozenset)

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setHeaderLabels(["layer", "id"])
        self.setColumnCount(2)
        self._groups: dict[str, QTreeWidgetItem] = {}
        self._filling = False
        self.itemChanged.connect(self._changed)

    def set_layers(self, layers: dict[str, Sequence[tuple[int, str, tuple[int, int, int]]]]
                   ) -> None:
        """Fill from ``layers``: layer -> ``(id, name, (r, g, b))`` rows, all checked."""
        self._filling = True
        self.clear()
        self._groups = {}
        for layer, title in LAYERS:
            rows = layers.get(layer, ())
            group = QTreeWidgetItem([f"{title} ({len(rows)})"])
            group.setFlags(group.flags() | Qt.ItemFlag.ItemIsUserCheckable
                           | Qt.ItemFlag.ItemIsAutoTristate)
            group.setCheckState(0, Qt.CheckState.Checked)
            self.addTopLevelItem(group)
            self._groups[layer] = group
            for ident, name, rgb in rows:
                item = QTreeWidgetItem([name, str(ident)])
                item.setFlags(item.flags() | Qt.ItemFlag.ItemIsUserCheckable)
                item.setCheckState(0, Qt.CheckState.Checked)
                item.setIcon(0, swatch(rgb))
                item.setData(0, ID_ROLE, int(ident))
                item.setData(0, LAYER_ROLE, layer)
                group.addChild(item)
            group.setExpanded(layer != "concept")
        self.resizeColumnToContents(0)
        self._filling = False

    def item(self, layer: str, ident: int) -> QTreeWidgetItem | None:
        group = self._groups.get(layer)
        for k in range(group.childCount() if group is not None else 0):
            child = group.child(k)
            if child.data(0, ID_ROLE) == ident:
                return child
        return None

    def set_visible(self, layer: str, ident: int, visible: bool) -> None:
        item = self.item(layer, ident)
        if item is None:
            raise KeyError(f"no {layer} {ident} in the layer panel")
        item.setCheckState(0, Qt.CheckState.Checked if visible else Qt.CheckState.Unchecked)

    def hidden(self) -> frozenset[tuple[str, int]]:
        out = set()
        for layer, group in self._groups.items():
            for k in range(group.childCount()):
                child = group.child(k)
                if child.checkState(0) != Qt.CheckState.Checked:
                    out.add((layer, int(child.data(0, ID_ROLE))))
        return frozenset(out)

    def _changed(self, _item: QTreeWidgetItem, _column: int) -> None:
        if not self._filling:
            self.hidden_changed.emit(self.hidden())
