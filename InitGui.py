# MoldTools GUI start-up hook, run by FreeCAD's GUI after Init.py (which made the venv's
# packages importable). The workbench class lives in moldtools.gui.workbench.
def _moldtools_init_gui() -> None:
    import FreeCADGui

    from moldtools.gui.workbench import MoldToolsWorkbench

    FreeCADGui.addWorkbench(MoldToolsWorkbench())


_moldtools_init_gui()
del _moldtools_init_gui
