"""Task panel of a procedure step: its parameters as quantity spin boxes, OK runs it.

The panel opens an undo transaction (the MoldProject is made in it if the document has
none). Apply writes the changed parameters and recomputes the step's objects (and what they
need) through `Gui.doCommand`, so it replays as a macro, and shows the step's results in the
3D view: the preview, the panel still open to change a parameter and Apply again. OK does
the same and commits: one undo step. The recompute shows a progress dialog with Cancel
(`moldtools.gui.progress`): cancelled, the transaction is aborted and the panel closes.
Cancel aborts the transaction: the document is as it was, previews and all. A step that
fails keeps the panel open with its one-line message (also in the Report view).
"""

from __future__ import annotations

import FreeCAD as App
import FreeCADGui as Gui
from PySide import QtGui

from moldtools.fc.session import step_objects
from moldtools.fc.step_params import ParamField, fields_of
from moldtools.gui.progress import abort_edit, open_edit, recompute
from moldtools.gui.step_commands import ProcedureStep, active_project, airway_objects

# Gui::QuantitySpinBox unit of a property type (the value is shown and typed with it)
UNITS = {"App::PropertyLength": "mm", "App::PropertyAngle": "deg", "App::PropertyVolume": "mm^3",
         "App::PropertyArea": "mm^2"}
PANEL_WIDTH = 250  # fits FreeCAD's default 264 px combo view with its margins
# steps whose results stand around the airway (the main plane, the box, the cutting mesh):
# shown while their own step is looked at, hidden when another's is, not to hide it
_CONTEXT = ("frame", "body", "cutting_mesh")


def ensure_project_command(doc) -> None:
    """Make the document's MoldProject (around its airway) through Gui.doCommand, if none."""
    if active_project(doc) is not None:
        return
    lumen, centerline = airway_objects(doc)
    Gui.doCommand("import moldtools.fc.project, moldtools.gui.view_providers")
    Gui.doCommand("_project = moldtools.fc.project.add_project(App.ActiveDocument, "
                  f"App.ActiveDocument.getObject({lumen.Name!r}), App.ActiveDocument.getObject({centerline.Name!r}))")
    Gui.doCommand("moldtools.gui.view_providers.attach_project(_project)")


def report_errors(project) -> list[str]:
    """The steps' error messages (already in the Report view), as 'label: message'."""
    if project is None:
        return []
    return [f"{o.Label}: {o.Status}" for o in step_objects(project).values() if o.Status]


def _spin(field: ParamField, value):
    """A widget for one parameter, named MoldTools_<property>."""
    if field.type in UNITS:
        w = Gui.UiLoader().createWidget("Gui::QuantitySpinBox")
        w.setProperty("unit", UNITS[field.type])
        w.setProperty("minimum", 0.0)
        w.setProperty("maximum", 1e6)
        w.setProperty("rawValue", float(value))
    elif field.type == "App::PropertyInteger":
        w = QtGui.QSpinBox()
        w.setRange(0, 10_000)
        w.setValue(int(value))
    elif field.type == "App::PropertyBool":
        w = QtGui.QCheckBox()
        w.setChecked(bool(value))
    elif field.type == "App::PropertyString":
        w = QtGui.QLineEdit(str(value))
    else:
        w = QtGui.QDoubleSpinBox()
        w.setDecimals(6)
        w.setRange(0.0, 1e6)
        w.setValue(float(value))
    w.setObjectName(f"MoldTools_{field.prop}")
    w.setMinimumWidth(60)
    return w


def _value(field: ParamField, w):
    if field.type in UNITS:
        return float(w.property("rawValue"))
    if isinstance(w, QtGui.QCheckBox):
        return w.isChecked()
    if isinstance(w, QtGui.QLineEdit):
        return w.text()
    return w.value()


def _current(obj, field: ParamField):
    v = getattr(obj, field.prop)
    return float(v.Value) if hasattr(v, "Value") else v


class StepPanel:
    """The task panel of one procedure step; `form` is what FreeCAD shows."""

    def __init__(self, step: ProcedureStep) -> None:
        self.step = step
        self.doc = App.ActiveDocument
        self.cancelled = False  # a recompute of this panel was cancelled (the panel closed)
        open_edit(self.doc, step.text)
        ensure_project_command(self.doc)
        self.project = active_project(self.doc)
        self.objects = step_objects(self.project)
        self.form = QtGui.QWidget()
        self.form.setWindowTitle(step.text)
        self.form.setObjectName(f"MoldTools_{step.name}Panel")
        layout = QtGui.QVBoxLayout(self.form)
        about = QtGui.QLabel(step.tooltip)
        about.setWordWrap(True)
        layout.addWidget(about)
        form = QtGui.QFormLayout()
        form.setRowWrapPolicy(QtGui.QFormLayout.WrapLongRows)
        layout.addLayout(form)
        self.widgets: list[tuple[ParamField, object, object, object]] = []  # field, obj, spin, automatic box
        for name in step.steps:
            obj = self.objects.get(name)
            for field in fields_of(name) if obj is not None else ():
                spin = _spin(field, _current(obj, field))
                spin.setToolTip(obj.getDocumentationOfProperty(field.prop))
                auto = None
                if field.optional:
                    auto = QtGui.QCheckBox("automatic")
                    auto.setObjectName(f"MoldTools_{field.auto_prop}")
                    auto.setChecked(getattr(obj, field.auto_prop))
                    spin.setEnabled(not auto.isChecked())
                    auto.toggled.connect(lambda on, s=spin: s.setEnabled(not on))
                    row = QtGui.QHBoxLayout()
                    row.addWidget(spin)
                    row.addWidget(auto)
                    form.addRow(field.prop, row)
                else:
                    form.addRow(field.prop, spin)
                self.widgets.append((field, obj, spin, auto))
        self.error = QtGui.QLabel("")
        self.error.setObjectName("MoldTools_Error")
        self.error.setWordWrap(True)
        self.error.setStyleSheet("color: #b00020")
        layout.addWidget(self.error)
        self.form.setMaximumWidth(PANEL_WIDTH)

    def getStandardButtons(self):
        return QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Apply | QtGui.QDialogButtonBox.Cancel

    def clicked(self, button) -> None:
        if int(button) == int(QtGui.QDialogButtonBox.Apply):  # FreeCAD passes the button as a number
            self.apply()

    def _write_parameters(self) -> None:
        for field, obj, spin, auto in self.widgets:
            if auto is not None and auto.isChecked() != getattr(obj, field.auto_prop):
                Gui.doCommand(f"App.ActiveDocument.getObject({obj.Name!r}).{field.auto_prop} = {auto.isChecked()!r}")
            if auto is not None and auto.isChecked():
                continue
            value = _value(field, spin)
            if value != _current(obj, field):
                text = f"'{value} {UNITS[field.type]}'" if field.type in UNITS else repr(value)
                Gui.doCommand(f"App.ActiveDocument.getObject({obj.Name!r}).{field.prop} = {text}")

    def apply(self) -> bool:
        """Preview: the parameters written and the step run, its results shown in the view,
        the panel left open (all in its transaction: Cancel undoes it). False if it failed
        (its message in the panel) or was cancelled (the panel closes, nothing changed)."""
        self._write_parameters()
        targets = [self.objects[s] for s in self.step.steps if s in self.objects]
        Gui.getMainWindow().statusBar().showMessage(f"MoldTools: running {self.step.text} ...")
        names = ", ".join(f"App.ActiveDocument.getObject({o.Name!r})" for o in targets)
        if not recompute(self.doc, self.step.text, f"App.ActiveDocument.recompute([{names}])"):
            self.cancelled = True
            Gui.Control.closeDialog()  # cancelled: the transaction is aborted, edits and all
            return False
        errors = report_errors(self.project)
        if errors:
            self.error.setText(errors[0])  # the panel stays open: correct the parameter, OK again
            Gui.getMainWindow().statusBar().showMessage(f"MoldTools: {errors[0]}")
            return False
        self.error.setText("")
        for name, obj in self.objects.items():  # the step's results are what to look at now
            if obj.ViewObject is not None and (obj in targets or name in _CONTEXT):
                obj.ViewObject.Visibility = obj in targets
        Gui.getMainWindow().statusBar().showMessage(f"MoldTools: {self.step.text} done", 5000)
        return True

    def accept(self) -> bool:
        """Apply, then one undo step; the panel stays open on an error."""
        if not self.apply():
            return self.cancelled
        self.doc.commitTransaction()
        Gui.Control.closeDialog()
        return True

    def reject(self) -> bool:
        abort_edit(self.doc)  # what OK or Apply ran, and what the parameters touched, undone
        Gui.Control.closeDialog()
        return True
