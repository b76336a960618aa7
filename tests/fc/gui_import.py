"""FreeCAD GUI under Xvfb: activate the workbench, import through the real task panel
(fields set, OK clicked; bad input first), screenshots, save/close/reopen."""

from __future__ import annotations

import json
import time

import harness


def main(args: dict) -> dict:
    import FreeCAD as App
    import FreeCADGui as Gui
    from PySide import QtCore, QtGui

    import manifold3d
    import numpy
    import scipy.spatial

    out: dict = {"freecad_version": App.Version()[:3], "numpy_file": numpy.__file__,
                 "scipy_file": scipy.spatial.__file__, "manifold3d_file": manifold3d.__file__}
    mw = Gui.getMainWindow()
    App.Console.PrintMessage("MoldTools GUI test: report view capture\n")  # proves the capture works
    Gui.activateWorkbench("MoldToolsWorkbench")
    Gui.updateGui()
    out["workbench"] = type(Gui.activeWorkbench()).__name__
    out["commands"] = sorted(c for c in Gui.listCommands() if c.startswith("MoldTools_"))
    toolbar = next((tb for tb in mw.findChildren(QtGui.QToolBar) if tb.windowTitle() == "MoldTools"), None)
    out["toolbar"] = None if toolbar is None else {
        "visible": toolbar.isVisible(),
        "actions": [a.text() for a in toolbar.actions()],
        "icons": [not a.icon().isNull() for a in toolbar.actions()],
    }
    # FreeCAD rebuilds its menus: read the entries while the QMenu is alive
    out["menu"] = next(([m.text() for m in a.menu().actions()] for a in mw.menuBar().actions()
                        if a.text().replace("&", "") == "MoldTools"), None)

    Gui.runCommand("MoldTools_ImportAirway")
    Gui.updateGui()
    out["dialog_open"] = bool(Gui.Control.activeDialog())
    out["command_active_with_dialog"] = Gui.Command.get("MoldTools_ImportAirway").isActive()
    lumen_edit = mw.findChild(QtGui.QLineEdit, "MoldTools_LumenFile")
    centerline_edit = mw.findChild(QtGui.QLineEdit, "MoldTools_CenterlineFile")
    ok_button = next(b.button(QtGui.QDialogButtonBox.Ok) for b in mw.findChildren(QtGui.QDialogButtonBox)
                     if b.isVisible() and b.button(QtGui.QDialogButtonBox.Ok) is not None)

    def click_ok_answering_message_box() -> list[str]:
        """Click OK; a modal message box that opens is read and closed by a timer."""
        seen: list[str] = []
        tries = [0]

        def close_box() -> None:
            box = QtGui.QApplication.activeModalWidget()
            if isinstance(box, QtGui.QMessageBox):
                seen.append(box.text())
                box.done(0)
            elif tries[0] < 100:
                tries[0] += 1
                QtCore.QTimer.singleShot(100, close_box)

        QtCore.QTimer.singleShot(100, close_box)
        ok_button.click()
        Gui.updateGui()
        return seen

    # bad input: the open, centimetre-sized patch -> message box, panel stays, nothing added
    lumen_edit.setText(args["bad_lumen"])
    centerline_edit.setText(args["centerline"])
    out["bad_messages"] = click_ok_answering_message_box()
    out["dialog_open_after_bad"] = bool(Gui.Control.activeDialog())
    out["documents_after_bad"] = sorted(App.listDocuments())

    # Cancel in the progress dialog while the files are read: nothing imported, the panel stays
    lumen_edit.setText(args["lumen"])
    cancelled: dict = {}

    def cancel_progress() -> None:
        shown = [d for d in mw.findChildren(QtGui.QProgressDialog)
                 if d.objectName() == "MoldTools_Progress" and d.isVisible()]
        if shown:
            cancelled["label"] = shown[0].labelText()
            shown[0].cancel()
        elif len(cancelled.setdefault("polls", [])) < 500:
            cancelled["polls"].append(1)
            QtCore.QTimer.singleShot(10, cancel_progress)

    QtCore.QTimer.singleShot(10, cancel_progress)
    t = time.perf_counter()
    ok_button.click()
    Gui.updateGui()
    out["import_cancel"] = {"label": cancelled.get("label"), "seconds": time.perf_counter() - t,
                            "documents": sorted(App.listDocuments()), "dialog_open": bool(Gui.Control.activeDialog()),
                            "status": mw.statusBar().currentMessage()}

    mw.findChild(QtGui.QComboBox, "MoldTools_Units").setCurrentIndex(1)  # explicit "mm"
    mw.findChild(QtGui.QCheckBox, "MoldTools_RootByHand").setChecked(True)
    for axis, value in zip("XYZ", args["root_mm"]):
        mw.findChild(QtGui.QDoubleSpinBox, f"MoldTools_Root{axis}").setValue(value)
    mw.findChild(QtGui.QDoubleSpinBox, "MoldTools_Scale").setValue(args["scale"])
    t = time.perf_counter()
    out["good_messages"] = click_ok_answering_message_box()
    out["import_seconds"] = time.perf_counter() - t
    out["dialog_open_after_good"] = bool(Gui.Control.activeDialog())
    doc = App.ActiveDocument
    out["undo_names"] = list(doc.UndoNames)
    out["objects_after_import"] = len(doc.Objects)
    doc.undo()  # one step removes the whole import
    out["objects_after_undo"] = len(doc.Objects)
    doc.redo()
    Gui.updateGui()
    lumen = next(o for o in doc.Objects if getattr(o, "ObjectType", "") == "MoldTools::Lumen")
    centerline = next(o for o in doc.Objects if getattr(o, "ObjectType", "") == "MoldTools::Centerline")

    def view_state(lumen, centerline) -> dict:
        cv = centerline.ViewObject
        return {"lumen_vp": type(lumen.ViewObject.Proxy).__name__,
                "centerline_vp": type(cv.Proxy).__name__,
                # 8-bit, as FreeCAD stores colours in the file
                "line_colours": [tuple(round(c * 255) for c in col[:3]) for col in cv.LineColorArray],
                "edges": len(centerline.Shape.Edges),
                "generations": sorted({b["generation"] for b in json.loads(centerline.TreeJson)["branches"]}),
                "branch_count": centerline.BranchCount, "tree_json": centerline.TreeJson,
                "root": list(centerline.Root + lumen.InputOrigin), "units": lumen.Units,
                "facets": lumen.Mesh.CountFacets, "scale": lumen.Scale, "volume": lumen.Volume.Value}

    out["view"] = view_state(lumen, centerline)
    names = lumen.Name, centerline.Name
    view = Gui.activeDocument().activeView()

    def shot(name: str) -> str:
        return harness.screenshot(view, args["tmp"], name, (1000, 800))

    out["shot_all"] = shot("airway")
    lumen.ViewObject.Visibility = False
    out["shot_centerline"] = shot("centerline")
    lumen.ViewObject.Visibility = True

    path = f"{args['tmp']}/airway_gui.FCStd"
    doc.saveAs(path)
    App.closeDocument(doc.Name)
    Gui.updateGui()
    doc = App.openDocument(path)
    Gui.updateGui()
    out["view_reopened"] = view_state(*(doc.getObject(n) for n in names))

    Gui.updateGui()
    report = mw.findChild(QtGui.QTextEdit, "Report view")
    out["report_view"] = report.toPlainText() if report is not None else None
    return out


harness.run(main, gui=True)
