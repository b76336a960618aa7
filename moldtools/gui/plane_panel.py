"""Task panel of a cutting plane in edit (double-click it, or its Edit menu entry): what the
plane is and which sub-part it splits, its Offset and Tilt typed as quantities, whether it
cuts; Apply moves it there as a drag does (`PlaneDragger.commit`: the split's preview, then
the parts, one undo step), and a drag in the view shows its values here. Close ends the edit
(the draggers go); nothing is pending then, as every Apply and drag was committed."""

from __future__ import annotations

import FreeCADGui as Gui
from PySide import QtGui

from moldtools.fc.cutting_plane import base_record
from moldtools.gui.step_panel import PANEL_WIDTH

# the tilt about the critical edge as the disc dragger turns it: a turn either way (a tilt
# past 90 deg turns the plane over; it is the user's to choose, as with the dragger)
_TILT_LIMIT_DEG = 360.0


def _quantity(name: str, unit: str, low: float, high: float, tooltip: str):
    w = Gui.UiLoader().createWidget("Gui::QuantitySpinBox")
    w.setObjectName(name)
    w.setProperty("unit", unit)
    w.setProperty("minimum", low)
    w.setProperty("maximum", high)
    w.setToolTip(tooltip)
    w.setMinimumWidth(60)
    return w


def splits_text(obj) -> str:
    """What the plane does to the parts, in a line: the sub-part it splits and into what, or
    why it splits none."""
    if not obj.Enabled:
        return "disabled: it cuts nothing"
    if obj.Splits:
        into = " and ".join(obj.Into) if obj.Into else "two"
        joins = base_record(obj).joins  # two parts that held each other, parted anew
        return f"splits {obj.Splits}{f' joined with {joins}' if joins else ''} into {into}"
    return f"splits no part{': ' + obj.Note if obj.Note else ''}"


class PlaneEditPanel:
    """The panel of one plane's edit; `editor` is its PlaneDragger."""

    def __init__(self, obj, editor) -> None:
        self.obj, self.editor = obj, editor
        editor.panel = self
        self.form = QtGui.QWidget()
        self.form.setWindowTitle(f"Cutting plane {obj.Label}")
        self.form.setObjectName("MoldTools_PlanePanel")
        layout = QtGui.QVBoxLayout(self.form)
        self.about = QtGui.QLabel("")
        self.about.setObjectName("MoldTools_PlaneSplits")
        self.about.setWordWrap(True)
        layout.addWidget(self.about)
        hint = QtGui.QLabel("Drag the arrow to move the plane along its normal, the disc to tilt it about "
                            "its critical edge, or type the values and Apply.")
        hint.setWordWrap(True)
        layout.addWidget(hint)
        form = QtGui.QFormLayout()
        form.setRowWrapPolicy(QtGui.QFormLayout.WrapLongRows)
        self.offset = _quantity("MoldTools_PlaneOffset", "mm", -1e4, 1e4, obj.getDocumentationOfProperty("Offset"))
        self.tilt = _quantity("MoldTools_PlaneTilt", "deg", -_TILT_LIMIT_DEG, _TILT_LIMIT_DEG,
                              obj.getDocumentationOfProperty("Tilt"))
        self.enabled = QtGui.QCheckBox("cuts")
        self.enabled.setObjectName("MoldTools_PlaneEnabled")
        self.enabled.setToolTip(obj.getDocumentationOfProperty("Enabled"))
        form.addRow("Offset", self.offset)
        form.addRow("Tilt", self.tilt)
        form.addRow("Enabled", self.enabled)
        layout.addLayout(form)
        self.form.setMaximumWidth(PANEL_WIDTH)
        self.refresh()

    def refresh(self) -> None:
        """The fields as the plane now stands (after a drag, an Apply, or a cancelled one)."""
        src = self.obj.Source or "plane"
        self.about.setText(f"{self.obj.Label} ({src}): {splits_text(self.obj)}")
        self.offset.setProperty("rawValue", float(self.obj.Offset.Value))
        self.tilt.setProperty("rawValue", float(self.obj.Tilt.Value))
        self.enabled.setChecked(bool(self.obj.Enabled))

    def typed(self) -> tuple[float, float, bool]:
        """(Offset, Tilt, Enabled) as typed; a field left as shown (FreeCAD rounds what it shows
        to its Decimals preference) is the plane's own value, to the bit."""
        import FreeCAD

        decimals = FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Units").GetInt("Decimals", 2)
        step = 0.5 * 10.0 ** -decimals + 1e-12

        def value(spin, current: float) -> float:
            v = float(spin.property("rawValue"))
            return current if abs(v - current) <= step else v

        return (value(self.offset, self.obj.Offset.Value), value(self.tilt, self.obj.Tilt.Value),
                self.enabled.isChecked())

    def getStandardButtons(self):
        return QtGui.QDialogButtonBox.Apply | QtGui.QDialogButtonBox.Close

    def clicked(self, button) -> None:
        if int(button) == int(QtGui.QDialogButtonBox.Apply):  # FreeCAD passes the button as a number
            self.apply()

    def apply(self) -> bool:
        """The typed values committed (nothing done if they are the plane's already)."""
        offset, tilt, enabled = self.typed()
        if (offset, tilt, enabled) == (self.obj.Offset.Value, self.obj.Tilt.Value, bool(self.obj.Enabled)):
            return True
        return self.editor.commit(offset, tilt, enabled)

    def reject(self) -> bool:
        """Close: the edit ends (the view provider's unsetEdit removes the draggers)."""
        Gui.Control.closeDialog()
        Gui.ActiveDocument.resetEdit()
        return True
