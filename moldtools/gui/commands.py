"""Workbench commands `MoldTools_<Step>`."""

from __future__ import annotations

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


COMMANDS = {"MoldTools_ImportAirway": ImportAirwayCommand}
COMMAND_NAMES = tuple(COMMANDS)


def register_commands() -> None:
    for name, cls in COMMANDS.items():
        Gui.addCommand(name, cls())
