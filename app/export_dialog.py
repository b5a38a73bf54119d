"""The export dialog: which grouping, which format, which folder (the exporter does the rest)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QDialog,
    QDialogButtonBox,
    QFileDialog,
    QFormLayout,
    QHBoxLayout,
    QLineEdit,
    QPushButton,
    QWidget,
)

GROUPINGS = ("instance", "concept", "room")
FORMATS = ("ply", "glb", "obj")


@dataclass(frozen=True)
class ExportChoice:
    """What the user asked for: ``by`` one of GROUPINGS, ``fmt`` one of FORMATS."""

    folder: Path
    by: str
    fmt: str
    force: bool


class ExportDialog(QDialog):
    """Asks for the export options; ``choice()`` reads them once accepted."""

    def __init__(self, folder: str, by: str = "instance", fmt: str = "ply",
                 parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setWindowTitle("Export segmented meshes")
        self.by = QComboBox()
        self.by.addItems(GROUPINGS)
        self.by.setCurrentText(by if by in GROUPINGS else GROUPINGS[0])
        self.fmt = QComboBox()
        self.fmt.addItems(FORMATS)
        self.fmt.setCurrentText(fmt if fmt in FORMATS else FORMATS[0])
        self.folder = QLineEdit(folder)
        browse = QPushButton("Browse…")
        browse.clicked.connect(self._browse)
        row = QHBoxLayout()
        row.addWidget(self.folder, 1)
        row.addWidget(browse)
        self.force = QCheckBox("replace existing files")
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok
                                   | QDialogButtonBox.StandardButton.Cancel)
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        form = QFormLayout(self)
        form.addRow("one mesh per", self.by)
        form.addRow("format", self.fmt)
        form.addRow("folder", row)
        form.addRow("", self.force)
        form.addRow(buttons)

    def _browse(self) -> None:
        path = QFileDialog.getExistingDirectory(self, "Export into", self.folder.text())
        if path:
            self.folder.setText(path)

    def choice(self) -> ExportChoice:
        return ExportChoice(Path(self.folder.text()).expanduser(), self.by.currentText(),
                            self.fmt.currentText(), self.force.isChecked())
