"""The MoldTools workbench (FreeCAD GUI): commands, task panels, view providers.

Qt is used through FreeCAD's `PySide` shim, so Qt5 (FreeCAD 0.20, 1.0) and Qt6 builds work.
"""
