"""The Lumen document object: the airway lumen mesh as imported, with its import report.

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
    )


def make_lumen(doc, mesh: TriMesh, report, source_file: str, name: str = "Lumen"):
    """Add a Lumen object holding `mesh` (mm) and `report` (a `LumenReport`) to `doc`."""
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
    obj.purgeTouched()
    return obj
