"""Scripts that run inside real FreeCAD (freecadcmd or the GUI under Xvfb), and the
pytest-side launcher `freecad_process`."""
