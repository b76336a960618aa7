"""Task panel of MoldTools_Export: the folder, the parts and core to write (all ticked), STEP
or not (tessellated AP242, or faceted B-rep AP214 as `--step-brep`), the picture; OK writes
the design there through `moldtools.fc.project.export_project` (`write_design`, as the CLI),
by Gui.doCommand."""

from __future__ import annotations

import FreeCAD as App
import FreeCADGui as Gui
from PySide import QtCore, QtGui

from moldtools.core.errors import GeometryError, InputError
from moldtools.fc.mold_part import part_objects
from moldtools.gui.step_panel import PANEL_WIDTH

# the STEP choices: shown, and export_project's `step`
STEP_KINDS = (("no STEP", None), ("STEP, tessellated (AP242)", "tessellated"), ("STEP, faceted B-rep (AP214)", "brep"))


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
        layout.addWidget(QtGui.QLabel("Parts and core to write"))
        self.parts = QtGui.QListWidget()
        self.parts.setObjectName("MoldTools_ExportParts")
        self.parts.setToolTip("Untick what not to write; the report still lists every part")
        for name in [p.PartName for p in part_objects(project)] + ["core"]:
            item = QtGui.QListWidgetItem(name, self.parts)
            item.setFlags(item.flags() | QtCore.Qt.ItemIsUserCheckable)
            item.setCheckState(QtCore.Qt.Checked)
        self.parts.setMaximumHeight(140)
        layout.addWidget(self.parts)
        layout.addWidget(QtGui.QLabel("STEP"))
        self.step = QtGui.QComboBox()
        self.step.setObjectName("MoldTools_ExportStep")
        for text, _ in STEP_KINDS:
            self.step.addItem(text)
        self.step.setToolTip("STEP per part, of the core and of the assembly besides the STL and 3MF: tessellated "
                             "(AP242, under a second a part) or faceted B-rep (AP214, planar faces merged; "
                             "tens of seconds a part)")
        layout.addWidget(self.step)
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
        items = [self.parts.item(i) for i in range(self.parts.count())]
        chosen = [i.text() for i in items if i.checkState() == QtCore.Qt.Checked]
        if not chosen:
            self.error.setText("tick at least one part or the core")
            return False
        only = None if len(chosen) == len(items) else chosen
        step = STEP_KINDS[self.step.currentIndex()][1]
        try:
            Gui.doCommand("import moldtools.fc.project")
            Gui.doCommand(f"moldtools.fc.project.export_project(App.ActiveDocument.getObject({self.project.Name!r}), "
                          f"{folder!r}, picture={self.picture.isChecked()!r}, step={step!r}, only={only!r})")
        except (InputError, GeometryError, OSError) as exc:
            text = (exc.message() if isinstance(exc, InputError) else
                    f"cannot write {folder}: {exc.strerror or exc}; choose a folder you may write to"
                    if isinstance(exc, OSError) else str(exc))
            self.error.setText(text)
            App.Console.PrintError(f"MoldTools export: {text}\n")
            return False
        Gui.getMainWindow().statusBar().showMessage(f"MoldTools: design written to {folder}", 5000)
        Gui.Control.closeDialog()
        return True

    def reject(self) -> bool:
        Gui.Control.closeDialog()
        return True
