"""FreeCAD GUI under Xvfb: the whole procedure through the workbench's commands and task
panels, as a user clicks it: import, then each step's panel cancelled (nothing changes) and
accepted (the step runs), a bad parameter (one message, the panel stays), Run all steps,
Explode, Export; a screenshot per step."""

from __future__ import annotations

import os
import time

import harness


def main(args: dict) -> dict:
    import FreeCAD as App
    import FreeCADGui as Gui
    from PySide import QtCore, QtGui

    out: dict = {"freecad_version": App.Version()[:3], "steps": []}
    mw = Gui.getMainWindow()
    App.Console.PrintMessage("MoldTools GUI test: report view capture\n")
    Gui.activateWorkbench("MoldToolsWorkbench")
    Gui.updateGui()
    from moldtools.fc.session import step_objects
    from moldtools.gui.commands import command_names
    from moldtools.gui.step_commands import active_project, procedure

    names = command_names()
    out["command_names"] = names
    toolbar = next(tb for tb in mw.findChildren(QtGui.QToolBar) if tb.windowTitle() == "MoldTools")
    out["toolbar"] = [a.text() for a in toolbar.actions()]
    out["toolbar_icons"] = [not a.icon().isNull() for a in toolbar.actions()]
    out["tooltips"] = {n: Gui.Command.get(n).getInfo()["toolTip"] for n in names}
    out["active_empty"] = {n: Gui.Command.get(n).isActive() for n in names}

    def buttons():
        box = next(b for b in mw.findChildren(QtGui.QDialogButtonBox)
                   if b.isVisible() and b.button(QtGui.QDialogButtonBox.Ok) is not None)
        return box.button(QtGui.QDialogButtonBox.Ok), box.button(QtGui.QDialogButtonBox.Cancel)

    def state(doc) -> list:
        return sorted((o.Name, o.ResultStamp if "ResultStamp" in o.PropertiesList else "") for o in doc.Objects)

    view = None

    def shot(name: str) -> str:
        return harness.screenshot(view, args["tmp"], name, (800, 600))

    Gui.runCommand("MoldTools_ImportAirway")
    Gui.updateGui()
    out["import_panel_width"] = Gui.Control.activeDialog() and max(
        w.minimumSizeHint().width() for w in mw.findChildren(QtGui.QWidget) if w.windowTitle() == "Import airway")
    mw.findChild(QtGui.QLineEdit, "MoldTools_LumenFile").setText(args["lumen"])
    mw.findChild(QtGui.QLineEdit, "MoldTools_CenterlineFile").setText(args["centerline"])
    buttons()[0].click()
    Gui.updateGui()
    doc = App.ActiveDocument
    view = Gui.activeDocument().activeView()
    out["import_objects"] = len(doc.Objects)
    out["active_after_import"] = {n: Gui.Command.get(n).isActive() for n in names}
    lumen = doc.Objects[0]
    lumen.ViewObject.Transparency = 80  # see through it in the screenshots
    # the inputs stay where they are: no Transform dragger on the centerline or the lumen, their
    # placements read-only in the property view
    centerline = next(o for o in doc.Objects if getattr(o, "ObjectType", "") == "MoldTools::Centerline")
    out["inputs_locked"] = {o.Label: {"edit": bool(Gui.ActiveDocument.setEdit(o, 1)) or bool(Gui.ActiveDocument.getInEdit()),
                                      "placement": list(o.getEditorMode("Placement"))} for o in (lumen, centerline)}
    Gui.ActiveDocument.resetEdit()

    for step in procedure():
        entry = {"command": step.command, "active_before": Gui.Command.get(step.command).isActive()}
        before = state(doc)
        Gui.runCommand(step.command)
        Gui.updateGui()
        entry["opened"] = bool(Gui.Control.activeDialog())
        panel = mw.findChild(QtGui.QWidget, f"MoldTools_{step.name}Panel")
        entry["panel_width"] = panel.minimumSizeHint().width() if panel is not None else None
        entry["spin_boxes"] = [w.objectName() for w in panel.findChildren(QtGui.QWidget)
                               if w.objectName().startswith("MoldTools_") and w.objectName() != "MoldTools_Error"]
        entry["units"] = [str(w.property("unit")) for w in panel.findChildren(QtGui.QWidget)
                          if w.metaObject().className() == "Gui::QuantitySpinBox"]
        buttons()[1].click()  # Cancel
        Gui.updateGui()
        entry["closed_on_cancel"] = not Gui.Control.activeDialog()
        entry["unchanged_on_cancel"] = state(doc) == before
        Gui.runCommand(step.command)
        Gui.updateGui()
        t = time.perf_counter()
        buttons()[0].click()  # OK
        Gui.updateGui()
        entry["seconds"] = time.perf_counter() - t
        entry["closed_on_ok"] = not Gui.Control.activeDialog()
        project = active_project(doc)
        objs = step_objects(project)
        entry["results"] = {s: bool(objs[s].ResultStamp) and not objs[s].Status for s in step.steps}
        entry["later_results"] = [s for s, o in objs.items() if o.ResultStamp and s not in step.steps]
        entry["shown"] = {s: objs[s].ViewObject.Visibility for s in step.steps}
        entry["undo"] = list(doc.UndoNames)[:1]
        entry["shot"] = shot(f"step_{step.name}")
        out["steps"].append(entry)

    project = active_project(doc)
    objs = step_objects(project)
    # a bad parameter: the squeezed wall thicker than the wall
    Gui.runCommand("MoldTools_TBTPart")
    Gui.updateGui()
    panel = mw.findChild(QtGui.QWidget, "MoldTools_TBTPartPanel")
    panel.findChild(QtGui.QWidget, "MoldTools_SqueezedWall").setProperty("rawValue", 3.0)
    buttons()[0].click()
    Gui.updateGui()
    out["bad_open"] = bool(Gui.Control.activeDialog())
    out["bad_error"] = panel.findChild(QtGui.QLabel, "MoldTools_Error").text()
    buttons()[1].click()
    Gui.updateGui()
    doc.recompute()  # the cancelled edit is gone: nothing to do, no error left
    out["after_bad"] = {"squeezed": objs["tbt"].SqueezedWall.Value, "status": [o.Status for o in objs.values()],
                        "touched": [o.Name for o in doc.Objects if "Touched" in o.State or "Invalid" in o.State]}

    # Apply: the step run and shown with the panel open; Cancel then undoes it
    tbt = objs["tbt"]
    before = state(doc)
    stamp = tbt.ResultStamp
    Gui.runCommand("MoldTools_TBTPart")
    Gui.updateGui()
    panel = mw.findChild(QtGui.QWidget, "MoldTools_TBTPartPanel")
    panel.findChild(QtGui.QWidget, "MoldTools_DiskThickness").setProperty("rawValue", tbt.DiskThickness.Value + 1.0)
    box = next(b for b in mw.findChildren(QtGui.QDialogButtonBox)
               if b.isVisible() and b.button(QtGui.QDialogButtonBox.Apply) is not None)
    box.button(QtGui.QDialogButtonBox.Apply).click()
    Gui.updateGui()
    out["apply"] = {"open": bool(Gui.Control.activeDialog()), "restamped": tbt.ResultStamp != stamp,
                    "status": tbt.Status, "shown": tbt.ViewObject.Visibility,
                    "disk": tbt.DiskThickness.Value}
    buttons()[1].click()  # Cancel
    Gui.updateGui()
    doc.recompute()
    out["apply_cancelled"] = {"closed": not Gui.Control.activeDialog(), "same": state(doc) == before,
                              "stamp_back": tbt.ResultStamp == stamp, "disk": tbt.DiskThickness.Value,
                              "touched": [o.Name for o in doc.Objects if "Touched" in o.State or "Invalid" in o.State]}

    t = time.perf_counter()
    Gui.runCommand("MoldTools_RunAll")
    Gui.updateGui()
    out["run_all_seconds"] = time.perf_counter() - t
    out["run_all"] = {s: bool(o.ResultStamp) and not o.Status for s, o in objs.items()}
    out["run_all_touched"] = [o.Name for o in doc.Objects if "Touched" in o.State or "Invalid" in o.State]

    from moldtools.fc.mold_part import part_objects

    # the critical edges (red, labelled) on the lumen and the centerline; the toolbar
    shown = {lumen.Name, project.Centerline.Name, objs["criticality"].Name}
    for o in doc.Objects:
        if o.ViewObject is not None and o is not project:
            o.ViewObject.Visibility = o.Name in shown
    out["shot_critical"] = shot("critical_edges")
    crit = objs["criticality"]
    labels = crit.ViewObject.Proxy._labels
    out["critical"] = {"colour": list(crit.ViewObject.LineColor)[:3], "edges": len(crit.Shape.Edges),
                       "count": crit.CriticalEdges, "thetas": list(crit.EdgeThetas), "mins": list(crit.EdgeThetaMins),
                       "labels": [_text(labels.getChild(i).getChild(1)) for i in range(1, labels.getNumChildren())]}
    out["shot_toolbar"] = f"{args['tmp']}/toolbar.png"
    # on a row of its own, so every button shows (beside other toolbars it ends in a chevron)
    mw.addToolBarBreak(QtCore.Qt.TopToolBarArea)
    mw.addToolBar(QtCore.Qt.TopToolBarArea, toolbar)
    toolbar.show()
    Gui.updateGui()
    toolbar.grab().save(out["shot_toolbar"])
    out["toolbar_shown"] = sum(1 for a in toolbar.actions() if toolbar.widgetForAction(a) is not None
                               and toolbar.widgetForAction(a).isVisible())

    parts = part_objects(project)
    out["part_vps"] = sorted({type(p.ViewObject.Proxy).__name__ for p in parts})
    out["arrows"] = [p.ViewObject.Proxy._arrow.getNumChildren() > 0 for p in parts if p.HasPull]
    for o in doc.Objects:  # the parts alone (the critical-edge shot hid them)
        if o.ViewObject is not None and o is not project:
            o.ViewObject.Visibility = o in parts
    out["shot_parts"] = shot("parts")
    Gui.runCommand("MoldTools_Explode")
    Gui.updateGui()
    out["exploded"] = {p.PartName: list(p.ViewObject.Proxy.exploded()) for p in parts}
    out["pulls"] = {p.PartName: list(p.PullDirection) for p in parts}
    out["removal_order"] = {p.PartName: p.RemovalOrder for p in parts}
    out["shot_exploded"] = shot("exploded")
    Gui.runCommand("MoldTools_Explode")
    out["unexploded"] = {p.PartName: list(p.ViewObject.Proxy.exploded()) for p in parts}
    out["parts_unchanged_by_explode"] = all(not ("Touched" in p.State) for p in parts)

    Gui.runCommand("MoldTools_Export")
    Gui.updateGui()
    folder = f"{args['tmp']}/export"
    mw.findChild(QtGui.QLineEdit, "MoldTools_ExportFolder").setText(folder)
    listed = mw.findChild(QtGui.QListWidget, "MoldTools_ExportParts")
    out["export_listed"] = [listed.item(i).text() for i in range(listed.count())]
    listed.item(0).setCheckState(QtCore.Qt.Unchecked)  # the first part left out
    out["export_left_out"] = listed.item(0).text()
    combo = mw.findChild(QtGui.QComboBox, "MoldTools_ExportStep")
    combo.setCurrentIndex(1)  # tessellated STEP
    out["export_panel_width"] = combo.parent().minimumSizeHint().width()
    buttons()[0].click()
    Gui.updateGui()
    out["export_files"] = sorted(os.listdir(folder)) if os.path.isdir(folder) else []
    out["parts"] = {p.PartName: p.Volume.Value for p in parts}

    # a cutting plane dragged in the 3D view, added, deleted (cancelled once)
    from gui_planes import drag_plane, plane_commands

    out.update(drag_plane(doc, project, view, shot, lumen))
    out.update(plane_commands(doc, project, mw, shot))

    Gui.updateGui()
    report = mw.findChild(QtGui.QTextEdit, "Report view")
    out["report_view"] = report.toPlainText() if report is not None else None
    return out


def _text(node) -> str:
    """The first string of a coin SoText2 (pivy gives SbString or str, by version)."""
    value = node.string.getValues()[0]
    return value.getString() if hasattr(value, "getString") else str(value)


harness.run(main, gui=True)
