"""The MoldTools workbench: toolbar and menu "MoldTools"."""

from __future__ import annotations

import FreeCADGui as Gui

from moldtools.gui.icons import icon_path


class MoldToolsWorkbench(Gui.Workbench):
    """Design the mold and dissolvable core of a silicone airway (TBT) cast."""

    MenuText = "MoldTools"
    ToolTip = "Design the multi-part 3D-printed mold and dissolvable core of a silicone airway cast"
    Icon = icon_path("MoldTools")

    def Initialize(self) -> None:
        from moldtools.gui.commands import command_names, register_commands

        register_commands()
        self.appendToolbar("MoldTools", command_names())
        self.appendMenu("MoldTools", command_names())

    def GetClassName(self) -> str:
        return "Gui::PythonWorkbench"
