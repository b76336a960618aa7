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
    from PySide import QtGui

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
    out["shot_toolbar"] = f"{args['tmp']}/toolbar.png"
    toolbar.grab().save(out["shot_toolbar"])

    parts = part_objects(project)
    out["part_vps"] = sorted({type(p.ViewObject.Proxy).__name__ for p in parts})
    out["arrows"] = [p.ViewObject.Proxy._arrow.getNumChildren() > 0 for p in parts if p.HasPull]
    for o in doc.Objects:  # the parts alone
        if o.ViewObject is not None and o not in parts and o is not project:
            o.ViewObject.Visibility = False
    out["shot_parts"] = shot("parts")
    Gui.runCommand("MoldTools_Explode")
    Gui.updateGui()
    out["exploded"] = {p.PartName: list(p.ViewObject.Proxy.exploded()) for p in parts}
    out["pulls"] = {p.PartName: list(p.PullDirection) for p in parts}
    out["shot_exploded"] = shot("exploded")
    Gui.runCommand("MoldTools_Explode")
    out["unexploded"] = {p.PartName: list(p.ViewObject.Proxy.exploded()) for p in parts}
    out["parts_unchanged_by_explode"] = all(not ("Touched" in p.State) for p in parts)

    Gui.runCommand("MoldTools_Export")
    Gui.updateGui()
    folder = f"{args['tmp']}/export"
    mw.findChild(QtGui.QLineEdit, "MoldTools_ExportFolder").setText(folder)
    buttons()[0].click()
    Gui.updateGui()
    out["export_files"] = sorted(os.listdir(folder)) if os.path.isdir(folder) else []
    out["parts"] = {p.PartName: p.Volume.Value for p in parts}

    # a cutting plane dragged in the 3D view: a press on its dragger, moves, a release, sent
    # through the viewer's event manager (the dragger's own callbacks do the rest)
    import numpy as np

    from moldtools.gui.plane_dragger import drag, screen_point

    plane = next(p for p in objs["parts"].Planes if p.Source == "theta")
    for o in doc.Objects:
        if o.ViewObject is not None and o is not plane and o is not project:
            o.ViewObject.Visibility = False
    plane.ViewObject.Visibility = True
    view.viewIsometric()
    view.fitAll()
    Gui.updateGui()
    digests = {p.PartName: p.Digest for p in parts}
    normal_before = list(plane.Normal)
    nodes_before_edit = view.getSceneGraph().getNumChildren()
    Gui.ActiveDocument.setEdit(plane, 0)
    Gui.updateGui()
    editor = plane.ViewObject.Proxy.editor
    out["drag_editor"] = type(editor).__name__
    o, n = np.array(list(plane.Origin)), np.array(list(plane.Normal))
    # from the rotate disc (around the edge, beside the plane) half a dragger away
    start = screen_point(view, o - 0.5 * editor.scale * n)
    t = time.perf_counter()
    drag(view, start, (start[0] + 8, start[1] - 16))
    Gui.updateGui()
    out["drag_seconds"] = time.perf_counter() - t
    out["drag_values"] = [plane.Offset.Value, plane.Tilt.Value]
    out["drag_normals"] = [normal_before, list(plane.Normal)]
    out["drag_shot"] = shot("plane_dragged")
    lumen.ViewObject.Visibility = True  # the plane in its airway, the draggers still on
    out["edit_shot"] = shot("plane_edited")
    lumen.ViewObject.Visibility = False
    Gui.ActiveDocument.resetEdit()
    Gui.updateGui()
    out["drag_editor_after"] = plane.ViewObject.Proxy.editor is None
    parts = part_objects(project)
    out["drag_changed"] = sorted(p.PartName for p in parts if digests.get(p.PartName) != p.Digest)
    out["drag_undo"] = list(doc.UndoNames)[:1]
    out["drag_touched"] = [o.Name for o in doc.Objects if "Touched" in o.State or "Invalid" in o.State]

    # the preview the release showed before the recompute: the split part and its halves
    from moldtools.fc.cutting_plane import edited_record

    preview = editor.preview
    if preview is not None:
        rec = edited_record(plane)
        out["preview"] = {
            "part": preview.part, "members": preview.members, "whole": preview.whole.volume(),
            "halves": [h.volume() for h in preview.halves], "strays": preview.strays_given_back,
            "watertight": [h.is_watertight() for h in preview.halves],
            # signed distances of each half's vertices to the plane as dragged: (min, max)
            "sides": [[float(d.min()), float(d.max())] for d in (rec.signed_distance(h.vertices)
                                                                 for h in preview.halves)]}
    out["preview_timings"] = editor.timings
    out["scene_nodes"] = [nodes_before_edit, view.getSceneGraph().getNumChildren()]  # preview and draggers gone

    out.update(plane_commands(doc, project, mw, shot))

    Gui.updateGui()
    report = mw.findChild(QtGui.QTextEdit, "Report view")
    out["report_view"] = report.toPlainText() if report is not None else None
    return out


class Recomputed:
    """Names of the objects FreeCAD recomputed (DocumentObserver.slotRecomputedObject)."""

    def __init__(self) -> None:
        self.names: list[str] = []

    def slotRecomputedObject(self, obj) -> None:
        self.names.append(obj.Name)


def plane_commands(doc, project, mw, shot) -> dict:
    """MoldTools_AddPlane at a picked centerline point, MoldTools_DeletePlane once cancelled
    during its recompute (the document as it was) and once done: part counts, which parts
    changed, which steps recomputed, the undo steps."""
    import FreeCAD as App
    import FreeCADGui as Gui
    import numpy as np
    import Part
    from PySide import QtCore, QtGui

    from moldtools.fc.mold_part import part_objects
    from moldtools.fc.session import step_objects

    out: dict = {}
    objs = step_objects(project)
    holder = objs["parts"]
    watch = Recomputed()
    App.addDocumentObserver(watch)

    def parts() -> dict:
        return {p.PartName: p.Digest for p in part_objects(project)}

    def steps_recomputed() -> list:
        names = {o.Name: k for k, o in step_objects(project).items()}
        return sorted({names[n] for n in watch.names if n in names})

    centerline = project.Centerline
    # a point on a second-generation branch, half way along it, picked on its edge
    tree = centerline.Proxy.tree(centerline)
    branch = next(b for b in tree.branches if b.generation == 2)
    point = branch.points[len(branch.points) // 2]
    index = min(range(len(centerline.Shape.Edges)),
                key=lambda i: centerline.Shape.Edges[i].distToShape(Part.Vertex(App.Vector(*point)))[0])
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(doc.Name, centerline.Name, f"Edge{index + 1}", *map(float, point))
    out["add_active"] = Gui.Command.get("MoldTools_AddPlane").isActive()
    out["delete_active_on_centerline"] = Gui.Command.get("MoldTools_DeletePlane").isActive()
    before = parts()
    planes_before = [p.Name for p in holder.Planes]
    watch.names.clear()
    t = time.perf_counter()
    Gui.runCommand("MoldTools_AddPlane")
    Gui.updateGui()
    out["add_seconds"] = time.perf_counter() - t
    added = [p for p in holder.Planes if p.Name not in planes_before]
    after = parts()
    out["add"] = {"planes": [len(planes_before), len(holder.Planes)], "parts": [len(before), len(after)],
                  "new_plane": [{"source": p.Source, "splits": p.Splits, "into": list(p.Into), "note": p.Note,
                                 "normal": list(p.Normal), "origin": list(p.Origin)} for p in added],
                  "changed": sorted(n for n in after if before.get(n) != after[n]),
                  "gone": sorted(set(before) - set(after)), "recomputed": steps_recomputed(),
                  "undo": list(doc.UndoNames)[:1], "status": [o.Status for o in objs.values() if o.Status],
                  "picked": list(map(float, point))}
    # the plane normal against the centerline's direction there
    d = np.diff(branch.points, axis=0)
    out["add"]["branch_direction"] = (d.sum(axis=0) / np.linalg.norm(d.sum(axis=0))).tolist()
    out["shot_added"] = shot("plane_added")

    # Delete, cancelled while it recomputes: the plane stays, nothing changed
    plane = added[0]
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(plane)
    out["delete_active"] = Gui.Command.get("MoldTools_DeletePlane").isActive()
    seen: dict = {"polls": 0}

    def cancel() -> None:  # Cancel clicked once the progress dialog shows
        seen["polls"] += 1
        dialog = mw.findChild(QtGui.QProgressDialog, "MoldTools_Progress")
        if dialog is not None and dialog.isVisible():
            seen["dialog"], seen["label"] = True, dialog.labelText()
            dialog.cancel()
            poll.stop()

    undo_before = list(doc.UndoNames)
    stamps = {k: o.ResultStamp for k, o in objs.items()}
    name = plane.Name
    poll = QtCore.QTimer()
    poll.timeout.connect(cancel)
    poll.start(100)
    Gui.runCommand("MoldTools_DeletePlane")
    poll.stop()
    Gui.updateGui()
    out["cancel"] = {**seen, "planes": len(holder.Planes), "plane_back": doc.getObject(name) is not None,
                     "parts_same": parts() == after, "stamps_same": {k: o.ResultStamp for k, o in objs.items()} == stamps,
                     "status": [o.Status for o in objs.values() if o.Status],
                     "undo_same": list(doc.UndoNames) == undo_before,
                     "touched": [o.Name for o in doc.Objects if "Touched" in o.State or "Invalid" in o.State],
                     "deleted_planes": list(holder.DeletedPlanes)}

    plane = doc.getObject(name)
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(plane)
    watch.names.clear()
    t = time.perf_counter()
    Gui.runCommand("MoldTools_DeletePlane")
    Gui.updateGui()
    out["delete_seconds"] = time.perf_counter() - t
    final = parts()
    out["delete"] = {"planes": len(holder.Planes), "parts": len(final), "plane_gone": doc.getObject(name) is None,
                     "same_as_before_add": final == before, "recomputed": steps_recomputed(),
                     "undo": list(doc.UndoNames)[:1], "status": [o.Status for o in objs.values() if o.Status],
                     "touched": [o.Name for o in doc.Objects if "Touched" in o.State or "Invalid" in o.State]}
    App.removeDocumentObserver(watch)
    return out


harness.run(main, gui=True)
