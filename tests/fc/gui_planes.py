"""GUI under Xvfb: a cutting plane dragged in the 3D view (the preview of its split, then the
parts), MoldTools_AddPlane at a picked centerline point, MoldTools_DeletePlane cancelled
during its recompute and then done; called by gui_workbench after the whole procedure and
by gui_plane_timing on a project made by make_project (for the figures)."""

from __future__ import annotations

import time

from harness import Recomputed


def drag_plane(doc, project, view, shot, lumen) -> dict:
    """A theta plane dragged by its rotate disc (press, moves, release through the viewer's
    event manager: the dragger's own callbacks do the rest): the preview its release showed,
    the parts changed, the undo step; screenshots of the plane being edited."""
    import FreeCADGui as Gui

    from moldtools.fc.mold_part import part_objects
    from moldtools.fc.session import step_objects

    import numpy as np

    from moldtools.gui.plane_dragger import drag, screen_point

    out: dict = {}
    objs = step_objects(project)
    parts = part_objects(project)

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
    from moldtools.gui import plane_dragger, split_preview

    # the edit's own nodes in the scene: the draggers, then the split's preview
    def edit_nodes() -> list[str]:
        scene = view.getSceneGraph()
        names = (scene.getChild(i).getName().getString() for i in range(scene.getNumChildren()))
        return sorted(n for n in names if n in (plane_dragger.NODE_NAME, split_preview.NODE_NAME))

    nodes_before_edit = edit_nodes()
    Gui.ActiveDocument.setEdit(plane, 0)
    Gui.updateGui()
    nodes_in_edit = edit_nodes()
    editor = plane.ViewObject.Proxy.editor
    panel_at_open = _plane_panel_fields()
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
    out["preview_timings"] = dict(editor.timings)
    out.update(plane_panel(doc, project, plane, panel_at_open))
    Gui.updateGui()
    out["drag_editor_after"] = plane.ViewObject.Proxy.editor is None
    out["scene_nodes"] = [nodes_before_edit, nodes_in_edit, edit_nodes()]  # preview and draggers gone after

    return out


def _plane_panel_fields() -> dict | None:
    """The open plane panel's fields (None if no plane panel is open)."""
    import FreeCADGui as Gui
    from PySide import QtGui

    panel = Gui.getMainWindow().findChild(QtGui.QWidget, "MoldTools_PlanePanel")
    if panel is None or not panel.isVisible() or not Gui.Control.activeDialog():
        return None
    return {"splits": panel.findChild(QtGui.QLabel, "MoldTools_PlaneSplits").text(),
            "offset": float(panel.findChild(QtGui.QWidget, "MoldTools_PlaneOffset").property("rawValue")),
            "tilt": float(panel.findChild(QtGui.QWidget, "MoldTools_PlaneTilt").property("rawValue")),
            "enabled": panel.findChild(QtGui.QCheckBox, "MoldTools_PlaneEnabled").isChecked(),
            "width": panel.minimumSizeHint().width()}


def _panel_button(which):
    import FreeCADGui as Gui
    from PySide import QtGui

    box = next(b for b in Gui.getMainWindow().findChildren(QtGui.QDialogButtonBox)
               if b.isVisible() and b.button(QtGui.QDialogButtonBox.Apply) is not None)
    return box.button(which)


def plane_panel(doc, project, plane, at_open) -> dict:
    """The plane's edit panel, as a user uses it after the drag: it shows the dragged values;
    an offset typed and applied moves the plane (the parts made again, one undo step); the
    plane disabled and applied cuts nothing (a part fewer), enabled again gives the parts
    it had; Close ends the edit."""
    import FreeCADGui as Gui
    from PySide import QtGui

    from moldtools.fc.mold_part import part_objects

    def parts() -> dict:
        return {p.PartName: p.Digest for p in part_objects(project)}

    def apply() -> None:
        _panel_button(QtGui.QDialogButtonBox.Apply).click()
        Gui.updateGui()

    panel = Gui.getMainWindow().findChild(QtGui.QWidget, "MoldTools_PlanePanel")
    out: dict = {"panel_at_open": at_open, "panel_after_drag": _plane_panel_fields(),
                 "plane_after_drag": [plane.Offset.Value, plane.Tilt.Value]}
    before = parts()
    target = plane.Offset.Value + 0.7
    panel.findChild(QtGui.QWidget, "MoldTools_PlaneOffset").setProperty("rawValue", target)
    apply()
    typed = parts()
    volumes = {p.PartName: p.Volume.Value for p in part_objects(project)}
    out["typed"] = {"target": target, "offset": plane.Offset.Value, "tilt": plane.Tilt.Value, "undo": list(doc.UndoNames)[:1],
                    "changed": sorted(n for n in typed if before.get(n) != typed[n]), "splits": plane.Splits,
                    "fields": _plane_panel_fields()}
    from moldtools.fc import session

    def as_cut() -> list[str]:  # the parts as the planes cut them, before any merge
        return sorted(session.result(project, "pulls").unmerged)

    into, cut_before = list(plane.Into), as_cut()
    panel.findChild(QtGui.QCheckBox, "MoldTools_PlaneEnabled").setChecked(False)
    apply()
    out["disabled"] = {"enabled": plane.Enabled, "parts": [len(typed), len(parts())], "fields": _plane_panel_fields(),
                       "undo": list(doc.UndoNames)[:1], "into_before": into, "splits": plane.Splits,
                       "cut": [cut_before, as_cut()]}
    panel.findChild(QtGui.QCheckBox, "MoldTools_PlaneEnabled").setChecked(True)
    apply()
    out["enabled_again"] = {"enabled": plane.Enabled, "volumes": [volumes, {p.PartName: p.Volume.Value
                                                                           for p in part_objects(project)}]}
    _panel_button(QtGui.QDialogButtonBox.Close).click()
    Gui.updateGui()
    out["panel_closed"] = _plane_panel_fields() is None and not Gui.Control.activeDialog()
    out["plane_touched"] = [o.Name for o in doc.Objects if "Touched" in o.State or "Invalid" in o.State]
    return out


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

    import threading

    from moldtools.gui import progress

    out: dict = {}
    objs = step_objects(project)
    holder = objs["parts"]
    watch = Recomputed()
    App.addDocumentObserver(watch)
    # which thread runs each step's function (progress.CancellableRun hands it to a worker),
    # how long it ran and whether a Cancel stopped it inside (a checkpoint raised)
    ran: list = []
    call = progress.CancellableRun.__call__

    def spy(self, label, work):
        def noted():
            entry = [label, threading.current_thread() is not threading.main_thread(), None, "done"]
            ran.append(entry)
            t = time.perf_counter()
            try:
                return work()
            except KeyboardInterrupt:
                entry[3] = "stopped"
                raise
            finally:
                entry[2] = time.perf_counter() - t
        return call(self, label, noted)

    progress.CancellableRun.__call__ = spy

    def parts() -> dict:
        return {p.PartName: p.Digest for p in part_objects(project)}

    def unpinned() -> dict:  # the parts before their registration pins (the assembly's)
        from moldtools.core.steps.s10_refine import AssessmentCache
        from moldtools.fc import session

        return {p.name: AssessmentCache.digest(p.mesh).hex() for p in session.result(project, "assembly").parts}

    def pin_pairs() -> list:
        from moldtools.fc import session

        return [list(p.parts) for p in session.result(project, "pins").report.registered]

    def pinned() -> dict:  # the final parts (with their pins), as the pins step made them
        from moldtools.fc import session

        return {p.name: p.mesh for p in session.result(project, "pins").parts}

    def moved_by(a: dict, b: dict) -> dict:
        """Per part in both: the largest vertex move (mm) from a to b, None if the meshes do
        not have the same vertices and faces."""
        out = {}
        for n in set(a) & set(b):
            same = a[n].vertices.shape == b[n].vertices.shape and np.array_equal(a[n].faces, b[n].faces)
            out[n] = float(np.abs(a[n].vertices - b[n].vertices).max()) if same else None
        return out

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
    def shown() -> dict:  # the parts as merged (before vents, bolts and pins): what a user's plane splits
        from moldtools.fc import session

        return {p.name: p.mesh for p in session.result(project, "pulls").parts}

    def pieces(name: str) -> int:  # how many parts as cut were merged into the shown part `name`
        from moldtools.fc import session

        pulls = session.result(project, "pulls")
        owner = {n: n for n in pulls.unmerged}
        for taken, into in pulls.merge.pairs():
            owner = {n: into if o == taken else o for n, o in owner.items()}
        return sum(o == name for o in owner.values())

    before, unpinned_before, pairs_before, pinned_before = parts(), unpinned(), pin_pairs(), pinned()
    shown_before = shown()
    planes_before = [p.Name for p in holder.Planes]
    watch.names.clear()
    t = time.perf_counter()
    Gui.runCommand("MoldTools_AddPlane")
    Gui.updateGui()
    out["add_seconds"] = time.perf_counter() - t
    added = [p for p in holder.Planes if p.Name not in planes_before]
    after, unpinned_after = parts(), unpinned()
    out["add"] = {"unpinned_changed": sorted(n for n in unpinned_after if unpinned_before.get(n) != unpinned_after[n]),
                  "pin_pairs": [pairs_before, pin_pairs()], "moved_mm": moved_by(pinned_before, pinned()),
                  "planes": [len(planes_before), len(holder.Planes)], "parts": [len(before), len(after)],
                  "new_plane": [{"source": p.Source, "splits": p.Splits, "into": list(p.Into), "note": p.Note,
                                 "normal": list(p.Normal), "origin": list(p.Origin)} for p in added],
                  "changed": sorted(n for n in after if before.get(n) != after[n]),
                  "gone": sorted(set(before) - set(after)), "recomputed": steps_recomputed(),
                  "undo": list(doc.UndoNames)[:1], "status": [o.Status for o in objs.values() if o.Status],
                  "picked": list(map(float, point))}
    # the part each half ends in: itself, or the one the design's merges (made again by name
    # after an edit) joined it to
    from moldtools.fc import session
    owner = {h: h for h in out["add"]["new_plane"][0]["into"]} if added else {}
    for taken, into in session.result(project, "pulls").merge.pairs():
        owner = {h: into if o == taken else o for h, o in owner.items()}
    out["add"]["owners"] = owner
    if added:  # the shown part it split (merged from how many pieces), and its two halves now
        plane, now = added[0], shown()
        normal, origin = np.array(list(plane.Normal)), np.array(list(plane.Origin))
        out["add"]["split"] = {
            "pieces": pieces(plane.Splits), "whole": shown_before[plane.Splits].volume(),
            "halves": [now[n].volume() for n in plane.Into],
            "sides": [[float(((now[n].vertices - origin) @ normal).min()),
                       float(((now[n].vertices - origin) @ normal).max())] for n in plane.Into]}
    # the plane normal against the centerline's direction there
    d = np.diff(branch.points, axis=0)
    out["add"]["branch_direction"] = (d.sum(axis=0) / np.linalg.norm(d.sum(axis=0))).tolist()
    out["shot_added"] = shot("plane_added")

    # Delete, cancelled while it recomputes, once the parts were made again and written to
    # the document (during the vents step, the long one of this recompute): the step stops
    # inside, its object says "cancelled" until the abort; the plane stays, nothing changed
    plane = added[0]
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(plane)
    out["delete_active"] = Gui.Command.get("MoldTools_DeletePlane").isActive()
    seen: dict = {"polls": 0, "labels": []}

    def cancel() -> None:  # Cancel clicked once the progress dialog names the vents step
        seen["polls"] += 1
        shown = [d for d in mw.findChildren(QtGui.QProgressDialog) if d.objectName() == "MoldTools_Progress"
                 and d.isVisible()]
        if shown:
            seen["dialog"] = True
            label = shown[0].labelText()
            if label not in seen["labels"]:
                seen["labels"].append(label)
            if "vents" in label:
                seen["label"] = label
                shown[0].cancel()
                poll.stop()

    undo_before = list(doc.UndoNames)
    stamps = {k: o.ResultStamp for k, o in objs.items()}
    name = plane.Name
    step_of = {o.Name: k for k, o in objs.items()}

    class Statuses:  # each step object's Status as the recompute set it (the abort undoes them)
        def __init__(self) -> None:
            self.seen: list = []

        def slotChangedObject(self, obj, prop) -> None:
            if prop == "Status" and obj.Name in step_of and obj.Status:
                self.seen.append([step_of[obj.Name], obj.Status])

    statuses = Statuses()
    App.addDocumentObserver(statuses)
    first_run = len(ran)
    poll = QtCore.QTimer()
    poll.timeout.connect(cancel)
    poll.start(100)
    watch.names.clear()
    t = time.perf_counter()
    Gui.runCommand("MoldTools_DeletePlane")
    seconds = time.perf_counter() - t
    poll.stop()
    App.removeDocumentObserver(statuses)
    Gui.updateGui()
    out["cancel"] = {**seen, "seconds": seconds, "ran": ran[first_run:], "statuses_during": statuses.seen,
                     "recomputed": steps_recomputed(), "planes": len(holder.Planes),
                     "plane_back": doc.getObject(name) is not None,
                     "parts_same": parts() == after, "stamps_same": {k: o.ResultStamp for k, o in objs.items()} == stamps,
                     "status": [o.Status for o in objs.values() if o.Status],
                     "undo_same": list(doc.UndoNames) == undo_before,
                     "touched": [o.Name for o in doc.Objects if "Touched" in o.State or "Invalid" in o.State],
                     "deleted_planes": list(holder.DeletedPlanes)}

    plane = doc.getObject(name)
    if plane is None:  # not cancelled: nothing more to delete
        App.removeDocumentObserver(watch)
        progress.CancellableRun.__call__ = call
        return out
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(plane)
    watch.names.clear()
    first_run = len(ran)
    t = time.perf_counter()
    Gui.runCommand("MoldTools_DeletePlane")
    Gui.updateGui()
    out["delete_seconds"] = time.perf_counter() - t
    out["delete_ran"] = ran[first_run:]
    final = parts()
    out["delete"] = {"planes": len(holder.Planes), "parts": len(final), "plane_gone": doc.getObject(name) is None,
                     "same_as_before_add": final == before, "recomputed": steps_recomputed(),
                     "undo": list(doc.UndoNames)[:1], "status": [o.Status for o in objs.values() if o.Status],
                     "touched": [o.Name for o in doc.Objects if "Touched" in o.State or "Invalid" in o.State]}
    # the progress dialogs of every recompute so far are gone from the main window
    out["progress_dialogs_left"] = len(mw.findChildren(QtGui.QProgressDialog))
    out["changed_off_main_thread"] = watch.off_main[:20]
    out["steps_run"] = ran
    progress.CancellableRun.__call__ = call
    App.removeDocumentObserver(watch)
    return out
