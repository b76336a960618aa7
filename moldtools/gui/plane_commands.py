"""Commands on the cutting planes: MoldTools_AddPlane (at a picked centerline point) and
MoldTools_DeletePlane (the selected CuttingPlanes). Each is one undo transaction, runs its
`moldtools.fc.plane_edit` function and the recompute through `Gui.doCommand` (so it replays
as a macro); the recompute re-runs only the steps after the cutting planes."""

from __future__ import annotations

import time

import FreeCAD as App
import FreeCADGui as Gui

from moldtools.gui.icons import icon_path
from moldtools.gui.progress import open_edit

CENTERLINES = ("MoldTools::Centerline", "tree")  # the imported centerline, the simplified one


def _picked_centerline():
    """(project, point) of a point or edge picked on a project's centerline, else None."""
    from moldtools.fc.project import project_of

    sel = Gui.Selection.getSelectionEx()
    if len(sel) != 1:
        return None
    obj = sel[0].Object
    if getattr(obj, "ObjectType", "") != CENTERLINES[0] and getattr(obj, "StepName", "") != CENTERLINES[1]:
        return None
    project = project_of(obj)
    if project is None:
        return None
    if sel[0].PickedPoints:
        return project, sel[0].PickedPoints[0]
    edges = [s for s in sel[0].SubObjects if s.ShapeType == "Edge"]
    if not edges:
        return None
    edge = edges[0]
    return project, edge.valueAt(0.5 * (edge.FirstParameter + edge.LastParameter))


def _parts_ready(project) -> bool:
    from moldtools.fc.session import step_objects

    pulls = step_objects(project).get("pulls")
    return pulls is not None and bool(pulls.ResultStamp) and not pulls.Status


def _recompute(doc, what: str) -> None:
    """The recompute of an edit (Cancel undoes the edit too), then the transaction committed;
    its time on the status bar."""
    from moldtools.gui.progress import recompute

    start = time.perf_counter()
    if recompute(doc, what):
        doc.commitTransaction()
        Gui.getMainWindow().statusBar().showMessage(
            f"MoldTools: {what}; parts updated in {time.perf_counter() - start:.1f} s", 10000)


class AddPlaneCommand:
    """MoldTools_AddPlane: a user cutting plane across the centerline at the picked point."""

    def GetResources(self) -> dict:
        return {"Pixmap": icon_path("AddPlane"), "MenuText": "Add cutting plane",
                "ToolTip": "Pick a point or an edge of the centerline first: a new cutting plane across the "
                           "centerline there (normal along it) splits the part of the side that wraps the branch "
                           "more (theta there); the parts after it are made again"}

    def IsActive(self) -> bool:
        picked = None if Gui.Control.activeDialog() else _picked_centerline()
        return picked is not None and _parts_ready(picked[0])

    def Activated(self) -> None:
        from moldtools.core.errors import InputError
        from moldtools.fc.plane_edit import plane_at

        project, point = _picked_centerline()
        try:
            plane_at(project, point)  # nothing added where no part lies there: one message
        except InputError as exc:
            App.Console.PrintError(f"MoldTools: no cutting plane added: {exc.message()}\n")
            Gui.getMainWindow().statusBar().showMessage(f"MoldTools: {exc.message()}", 10000)
            return
        doc = project.Document
        open_edit(doc, "Add cutting plane")
        Gui.doCommand("import moldtools.fc.plane_edit")
        Gui.doCommand(f"_plane = moldtools.fc.plane_edit.add_plane(App.ActiveDocument.getObject({project.Name!r}), "
                      f"App.Vector({point.x!r}, {point.y!r}, {point.z!r}))")
        _recompute(doc, "Add cutting plane")


class DeletePlaneCommand:
    """MoldTools_DeletePlane: the selected cutting planes removed from the design."""

    def GetResources(self) -> dict:
        return {"Pixmap": icon_path("DeletePlane"), "MenuText": "Delete cutting plane",
                "ToolTip": "Remove the selected cutting planes from the design (a planned plane stays deleted "
                           "until the planes are planned again); the parts after them are made again"}

    @staticmethod
    def _selected() -> list:
        return [o for o in Gui.Selection.getSelection() if getattr(o, "ObjectType", "") == "MoldTools::CuttingPlane"]

    def IsActive(self) -> bool:
        return not Gui.Control.activeDialog() and bool(self._selected())

    def Activated(self) -> None:
        planes = self._selected()
        doc = planes[0].Document
        open_edit(doc, "Delete cutting plane")
        Gui.doCommand("import moldtools.fc.plane_edit")
        for plane in planes:
            Gui.doCommand(f"moldtools.fc.plane_edit.delete_plane(App.ActiveDocument.getObject({plane.Name!r}))")
        Gui.Selection.clearSelection()
        _recompute(doc, "Delete cutting plane")
