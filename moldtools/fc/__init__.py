"""FreeCAD document objects of MoldTools (App side only: never imports FreeCADGui).

`make_project(doc, lumen_path, centerline_path, **params)` builds one airway's design as a
MoldProject group (see `moldtools.fc.project`); `doc.recompute()` runs it.

The proxies' module paths are saved in every .FCStd file: `moldtools.fc.lumen`,
`moldtools.fc.centerline`, `moldtools.fc.project`, `moldtools.fc.step_object`,
`moldtools.fc.cutting_plane` and `moldtools.fc.mold_part` must keep their names and class names.
"""


def make_project(doc, lumen_path: str, centerline_path: str, **params):
    """See `moldtools.fc.project.make_project` (imported on use: numpy and the core load then)."""
    from moldtools.fc.project import make_project as make

    return make(doc, lumen_path, centerline_path, **params)
