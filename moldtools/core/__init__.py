"""Headless geometry of MoldTools. Nothing here imports FreeCAD; files are read and written
only through `moldtools.core.io`."""
