"""Task panel of MoldTools_ImportAirway: the two files, their units, whether the centerline is
in LPS (x and y negated against an RAS lumen), a size factor (an adult CT made child-sized),
an optional root point.

OK first reads and checks the files in a worker thread, with a progress dialog and Cancel
(`moldtools.gui.progress`; cancelled, nothing is imported and the panel stays), then imports
inside one undo transaction through `Gui.doCommand` (so the Python console and macros record
the call of `moldtools.fc.airway.make_airway`, which takes the files as read); bad input
keeps the panel open and shows the InputError's message (which file, what is wrong, how to
fix it).
"""

from __future__ import annotations

import FreeCAD as App
import FreeCADGui as Gui
from PySide import QtGui

from moldtools.core.errors import GeometryError, InputError
from moldtools.fc.airway import preload
from moldtools.gui.progress import cancellable

LUMEN_FILTER = "Lumen meshes (*.stl *.obj *.ply *.stl.gz *.obj.gz *.ply.gz);;All files (*)"
PANEL_WIDTH = 250  # FreeCAD's default combo view is 264 px wide, margins included
CENTERLINE_FILTER = ("Centerlines (*.igs *.iges *.vtk *.vtp *.json *.csv);;All files (*)")
# Shown text -> units argument of load_case (None: millimetres, refusing cm/m-sized meshes).
UNIT_CHOICES = (("mm (check size)", None), ("mm", "mm"), ("cm", "cm"), ("m", "m"))


class ImportAirwayPanel:
    """The task panel; `form` is what FreeCAD shows."""

    def __init__(self) -> None:
        # one column (labels above their fields): fits FreeCAD's default 264 px combo view
        self.form = QtGui.QWidget()
        self.form.setWindowTitle("Import airway")
        layout = QtGui.QVBoxLayout(self.form)
        self.lumen_edit = self._file_row(layout, "Lumen mesh", "LumenFile", LUMEN_FILTER)
        self.centerline_edit = self._file_row(layout, "Centerline", "CenterlineFile", CENTERLINE_FILTER)
        self.units_combo = QtGui.QComboBox()
        self.units_combo.setObjectName("MoldTools_Units")
        for text, _ in UNIT_CHOICES:
            self.units_combo.addItem(text)
        self.units_combo.setToolTip("Unit of the lumen file; a CSV or VTK centerline (no unit of its own) follows it")
        self.scale_spin = QtGui.QDoubleSpinBox()
        self.scale_spin.setObjectName("MoldTools_Scale")
        # the range load_case accepts; 0.6 sizes an adult CT for a child of ~110 cm
        self.scale_spin.setRange(0.1, 10.0)
        self.scale_spin.setDecimals(3)
        self.scale_spin.setSingleStep(0.05)
        self.scale_spin.setValue(1.0)
        self.scale_spin.setToolTip("Size both files by this factor about their origin (0.6: an adult CT "
                                   "made child-sized; 1: as scanned). The root below is read off the files, "
                                   "before the scale")
        units = QtGui.QFormLayout()
        units.addRow("Units", self.units_combo)
        units.addRow("Scale", self.scale_spin)
        layout.addLayout(units)
        self.lps_check = QtGui.QCheckBox("Centerline in LPS (negate x, y)")
        self.lps_check.setObjectName("MoldTools_CenterlineLPS")
        self.lps_check.setToolTip("The centerline is in LPS and the lumen in RAS, or the reverse (a common mix-up "
                                  "with 3D Slicer): negate the centerline's x and y")
        layout.addWidget(self.lps_check)
        self.root_check = QtGui.QCheckBox("Root (trachea's upper end) by hand")
        self.root_check.setObjectName("MoldTools_RootByHand")
        layout.addWidget(self.root_check)
        self.root_spins = []
        root = QtGui.QFormLayout()
        for axis in "xyz":
            spin = QtGui.QDoubleSpinBox()
            spin.setRange(-1e5, 1e5)
            spin.setDecimals(3)
            spin.setSuffix(" mm")
            spin.setEnabled(False)
            spin.setToolTip(f"{axis} of the root point")
            spin.setObjectName(f"MoldTools_Root{axis.upper()}")
            self.root_check.toggled.connect(spin.setEnabled)
            self.root_spins.append(spin)
            root.addRow(axis.upper(), spin)
        layout.addLayout(root)
        self.form.setMaximumWidth(PANEL_WIDTH)

    def _file_row(self, layout, label: str, name: str, file_filter: str):
        """A label, then a line edit with a browse button; the edit is named MoldTools_<name>."""
        edit = QtGui.QLineEdit()
        edit.setObjectName(f"MoldTools_{name}")
        button = QtGui.QPushButton("...")
        button.setMaximumWidth(30)
        button.setToolTip(f"Choose the {label.lower()} file")

        def browse() -> None:
            path, _ = QtGui.QFileDialog.getOpenFileName(self.form, label, edit.text(), file_filter)
            if path:
                edit.setText(path)

        button.clicked.connect(browse)
        row = QtGui.QHBoxLayout()
        row.addWidget(edit)
        row.addWidget(button)
        layout.addWidget(QtGui.QLabel(label))
        layout.addLayout(row)
        return edit

    # --- values -------------------------------------------------------------------------
    def values(self) -> tuple[str, str, str | None, tuple[float, float, float] | None, bool, float]:
        """(lumen path, centerline path, units, root_mm, centerline_lps, scale) as entered."""
        units = UNIT_CHOICES[self.units_combo.currentIndex()][1]
        root = tuple(s.value() for s in self.root_spins) if self.root_check.isChecked() else None
        return (self.lumen_edit.text().strip(), self.centerline_edit.text().strip(), units, root,
                self.lps_check.isChecked(), self.scale_spin.value())

    # --- task panel protocol ------------------------------------------------------------
    def getStandardButtons(self):
        return QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel

    def accept(self) -> bool:
        lumen, centerline, units, root, lps, scale = self.values()
        try:
            if not lumen or not centerline:
                raise InputError("both files are needed", fix="choose the lumen mesh and the centerline file")
            Gui.getMainWindow().statusBar().showMessage("MoldTools: reading and checking the airway ...")
            # the files are read and checked in a worker thread (seconds for a big scan), with
            # a progress dialog and Cancel; the objects are then made from what it read
            with cancellable("Import airway") as run:
                try:
                    run("reading and checking the files", lambda: preload(lumen, centerline, units, root, lps, scale))
                except KeyboardInterrupt:
                    pass  # run.cancelled says so
            if run.cancelled:
                Gui.getMainWindow().statusBar().showMessage("MoldTools: import cancelled; nothing imported", 10000)
                return False  # the panel stays, its fields as typed
            import_airway(lumen, centerline, units, root, lps, scale)
        except (InputError, GeometryError) as exc:
            text = exc.message() if isinstance(exc, InputError) else str(exc)
            QtGui.QMessageBox.critical(self.form, "MoldTools: cannot import", text)
            return False
        Gui.Control.closeDialog()
        return True

    def reject(self) -> bool:
        Gui.Control.closeDialog()
        return True


def import_airway(lumen: str, centerline: str, units: str | None,
                  root_mm: tuple[float, float, float] | None, centerline_lps: bool = False,
                  scale: float = 1.0) -> None:
    """Create the Lumen and Centerline objects in the active document (a new one if none)
    in one transaction; on any error nothing is left behind and the error propagates."""
    created = App.ActiveDocument is None
    if created:
        Gui.doCommand('App.newDocument("Airway")')
    doc = App.ActiveDocument
    doc.openTransaction("Import airway")
    try:
        Gui.doCommand("import moldtools.fc.airway, moldtools.gui.view_providers")
        Gui.doCommand(
            "_lumen, _centerline = moldtools.fc.airway.make_airway(App.ActiveDocument, "
            f"{lumen!r}, {centerline!r}, units={units!r}, root_mm={root_mm!r}, centerline_lps={centerline_lps!r}, "
            f"scale={scale!r})"
        )
    except Exception:
        doc.abortTransaction()
        if created:
            App.closeDocument(doc.Name)
        raise
    Gui.doCommand("moldtools.gui.view_providers.ViewProviderLumen(_lumen.ViewObject)")
    Gui.doCommand("moldtools.gui.view_providers.ViewProviderCenterline(_centerline.ViewObject)")
    Gui.doCommand("_lumen.ViewObject.ShapeColor = (0.93, 0.62, 0.58)")
    Gui.doCommand("_lumen.ViewObject.Transparency = 60")
    Gui.doCommand("App.ActiveDocument.recompute()")
    doc.commitTransaction()
    Gui.doCommand("Gui.SendMsgToActiveView('ViewFit')")
