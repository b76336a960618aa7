"""Task panel of MoldTools_Export: the folder; OK writes the design there through
`moldtools.fc.project.export_project` (`write_design`, as the CLI), by Gui.doCommand."""

from __future__ import annotations

import FreeCAD as App
import FreeCADGui as Gui
from PySide import QtGui

from moldtools.core.errors import GeometryError, InputError
from moldtools.gui.step_panel import PANEL_WIDTH


class ExportPanel:
    def __init__(self, project) -> None:
        self.project = project
        self.form = QtGui.QWidget()
        self.form.setWindowTitle("Export")
        layout = QtGui.QVBoxLayout(self.form)
        layout.addWidget(QtGui.QLabel("Folder (replaced as a whole)"))
        row = QtGui.QHBoxLayout()
        self.folder = QtGui.QLineEdit()
        self.folder.setObjectName("MoldTools_ExportFolder")
        browse = QtGui.QPushButton("...")
        browse.setMaximumWidth(30)
        browse.clicked.connect(self._browse)
        row.addWidget(self.folder)
        row.addWidget(browse)
        layout.addLayout(row)
        self.picture = QtGui.QCheckBox("Exploded-view picture")
        self.picture.setChecked(True)
        layout.addWidget(self.picture)
        self.error = QtGui.QLabel("")
        self.error.setObjectName("MoldTools_Error")
        self.error.setWordWrap(True)
        layout.addWidget(self.error)
        self.form.setMaximumWidth(PANEL_WIDTH)

    def _browse(self) -> None:
        path = QtGui.QFileDialog.getExistingDirectory(self.form, "Export folder", self.folder.text())
        if path:
            self.folder.setText(path)

    def getStandardButtons(self):
        return QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel

    def accept(self) -> bool:
        folder = self.folder.text().strip()
        if not folder:
            self.error.setText("choose the folder to write to")
            return False
        try:
            Gui.doCommand("import moldtools.fc.project")
            Gui.doCommand(f"moldtools.fc.project.export_project(App.ActiveDocument.getObject({self.project.Name!r}), "
                          f"{folder!r}, picture={self.picture.isChecked()!r})")
        except (InputError, GeometryError) as exc:
            text = exc.message() if isinstance(exc, InputError) else str(exc)
            self.error.setText(text)
            App.Console.PrintError(f"MoldTools export: {text}\n")
            return False
        Gui.getMainWindow().statusBar().showMessage(f"MoldTools: design written to {folder}", 5000)
        Gui.Control.closeDialog()
        return True

    def reject(self) -> bool:
        Gui.Control.closeDialog()
        return True
