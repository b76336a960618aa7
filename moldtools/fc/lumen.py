"""The Lumen document object: the airway lumen mesh as imported, with its import report.

The mesh is in the design's place (`moldtools.core.geometry.placement`): the file's
coordinates (times `Scale`, 1 unless the airway was sized on import) less `InputOrigin`, as are
all MoldTools objects of the project; exports are written back at the file's coordinates
(times `Scale`).

A `Mesh::FeaturePython`: the mesh itself is saved in the .FCStd; the properties describe
it (from `moldtools.core.geometry.lumen.LumenReport`). Module path saved in files: keep it.
"""

from __future__ import annotations

import json

from moldtools.core.geometry.mesh import TriMesh
from moldtools.fc.mesh_bridge import to_fc_mesh
from moldtools.fc.properties import Prop, StatelessProxy


class LumenProxy(StatelessProxy):
    """Proxy of a Lumen object (no recompute of its own: the mesh is the imported data)."""

    TYPE = "MoldTools::Lumen"
    PROPERTIES = (
        Prop("App::PropertyString", "ObjectType", "Base", "MoldTools object type", read_only=True, hidden=True),
        Prop("App::PropertyFile", "SourceFile", "Lumen", "Mesh file the lumen was imported from", read_only=True),
        Prop("App::PropertyString", "Units", "Lumen", "Units of the source file (converted to mm)", read_only=True),
        Prop("App::PropertyInteger", "Triangles", "Lumen", "Number of triangles", read_only=True),
        Prop("App::PropertyVolume", "Volume", "Lumen", "Enclosed volume", read_only=True),
        Prop("App::PropertyBool", "Watertight", "Lumen", "Closed, every edge shared by two faces", read_only=True),
        Prop("App::PropertyString", "Report", "Lumen", "Import report (JSON)", read_only=True, hidden=True),
        Prop("App::PropertyVector", "InputOrigin", "Lumen",
             "Where the design's origin lies in the file's coordinates: the objects are shown moved by minus "
             "this (the design does not depend on where the scanner put the patient); exports are written "
             "back at the file's coordinates", read_only=True),
        Prop("App::PropertyFloat", "Scale", "Lumen",
             "Size factor applied to the lumen and the centerline about the file's origin on import (0.6: an "
             "adult CT child-sized); the objects and the exports are the file's coordinates times this",
             read_only=True),
    )

    def onDocumentRestored(self, obj) -> None:
        new = "Scale" not in obj.PropertiesList
        super().onDocumentRestored(obj)
        if new:  # made now, or a document from before the scale: imported at the file's size
            obj.Scale = 1.0


def make_lumen(doc, mesh: TriMesh, report, source_file: str, origin_mm=(0.0, 0.0, 0.0), name: str = "Lumen",
               scale: float = 1.0):
    """Add a Lumen object holding `mesh` (mm, in the design's place: the file's coordinates,
    times `scale`, less `origin_mm`) and `report` (a `LumenReport`) to `doc`."""
    import FreeCAD

    obj = doc.addObject("Mesh::FeaturePython", name)
    LumenProxy(obj)
    obj.ObjectType = LumenProxy.TYPE
    obj.Mesh = to_fc_mesh(mesh)
    obj.SourceFile = str(source_file)
    obj.Units = report.units
    obj.Triangles = int(report.triangles)
    obj.Volume = float(report.volume_mm3)
    obj.Watertight = bool(report.watertight)
    obj.Report = json.dumps(report.to_dict())
    obj.InputOrigin = FreeCAD.Vector(*(float(c) for c in origin_mm))
    obj.Scale = float(scale)
    obj.purgeTouched()
    return obj
