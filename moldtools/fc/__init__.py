"""FreeCAD document objects of MoldTools (App side only: never imports FreeCADGui).

The proxies' module paths are saved in every .FCStd file: `moldtools.fc.lumen` and
`moldtools.fc.centerline` must keep their names and class names.
"""
