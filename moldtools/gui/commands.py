"""Workbench commands `MoldTools_<Step>`, in the procedure's order (see `command_names`)."""

from __future__ import annotations

import FreeCAD as App
import FreeCADGui as Gui

from moldtools.gui.icons import icon_path


class ImportAirwayCommand:
    """MoldTools_ImportAirway: lumen mesh + centerline file -> Lumen and Centerline objects."""

    def GetResources(self) -> dict:
        return {
            "Pixmap": icon_path("ImportAirway"),
            "MenuText": "Import airway",
            "ToolTip": "Import a lumen mesh (STL/OBJ/PLY, also .gz) and its centerline "
                       "(IGES/VTK/VTP/Slicer JSON/CSV) as a Lumen and a Centerline object",
        }

    def IsActive(self) -> bool:
        return not Gui.Control.activeDialog()  # a task dialog is already open

    def Activated(self) -> None:
        from moldtools.gui.import_panel import ImportAirwayPanel

        Gui.Control.showDialog(ImportAirwayPanel())


def _project_done(doc):
    """The active project if every step has a result, else None."""
    from moldtools.fc.session import step_objects
    from moldtools.gui.step_commands import active_project

    project = active_project(doc)
    if project is None:
        return None
    objs = step_objects(project).values()
    return project if all(o.ResultStamp and not o.Status for o in objs) else None


class ExportCommand:
    """MoldTools_Export: the design's files (STL, 3MF, report) to a folder, as the CLI writes them."""

    def GetResources(self) -> dict:
        return {"Pixmap": icon_path("Export"), "MenuText": "Export",
                "ToolTip": "Write every mold part and the core as STL, mold.3mf, the TBT part and report.json "
                           "to a folder (the files `moldtools design` writes)"}

    def IsActive(self) -> bool:
        return not Gui.Control.activeDialog() and _project_done(App.ActiveDocument) is not None

    def Activated(self) -> None:
        from moldtools.gui.export_panel import ExportPanel

        Gui.Control.showDialog(ExportPanel(_project_done(App.ActiveDocument)))


class ExplodeCommand:
    """MoldTools_Explode: move each part along its pull in the view (again: back together)."""

    def GetResources(self) -> dict:
        return {"Pixmap": icon_path("Explode"), "MenuText": "Explode",
                "ToolTip": "Show the mold parts moved apart along their pull directions, in the assembly "
                           "check's removal order (the document is not changed); again to put them back"}

    def IsActive(self) -> bool:
        from moldtools.fc.mold_part import part_objects
        from moldtools.gui.step_commands import active_project

        project = active_project(App.ActiveDocument)
        return project is not None and bool(part_objects(project))

    def Activated(self) -> None:
        from moldtools.gui.explode import toggle_explode
        from moldtools.gui.step_commands import active_project

        toggle_explode(active_project(App.ActiveDocument))


def command_names() -> list[str]:
    """Toolbar and menu order: import, the procedure's steps, export; then run all, explode,
    and the cutting planes' add and delete."""
    from moldtools.gui.step_commands import procedure

    return (["MoldTools_ImportAirway"] + [p.command for p in procedure()]
            + ["MoldTools_Export", "MoldTools_RunAll", "MoldTools_Explode", "MoldTools_AddPlane",
               "MoldTools_DeletePlane"])


def register_commands() -> None:
    from moldtools.gui.plane_commands import AddPlaneCommand, DeletePlaneCommand
    from moldtools.gui.step_commands import RunAllCommand, StepCommand, procedure
    from moldtools.gui.view_providers import register

    register()
    Gui.addCommand("MoldTools_ImportAirway", ImportAirwayCommand())
    for step in procedure():
        Gui.addCommand(step.command, StepCommand(step))
    Gui.addCommand("MoldTools_Export", ExportCommand())
    Gui.addCommand("MoldTools_RunAll", RunAllCommand())
    Gui.addCommand("MoldTools_Explode", ExplodeCommand())
    Gui.addCommand("MoldTools_AddPlane", AddPlaneCommand())
    Gui.addCommand("MoldTools_DeletePlane", DeletePlaneCommand())
