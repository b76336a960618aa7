"""3MF (3D Manufacturing Format, core specification 1.x) for the printer's software: one file
holding every mold part and the core as named objects, in millimetres.

A 3MF file is a ZIP package (Open Packaging Conventions): `[Content_Types].xml`, the root
relationship `_rels/.rels` pointing at the model part `3D/3dmodel.model`, and the model: an
XML `<model unit="millimeter">` whose `<resources>` hold one `<object type="model" name=...>`
per solid (an indexed `<mesh>`: `<vertices>` then `<triangles>`, counter-clockwise seen from
outside), and whose `<build>` places each object once, untransformed. GrabCAD Print, which
drives the Fortus printers, reads it. Coordinates are written with 9 significant digits, so a
corner reads back as the same float32 number the STL holds.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET
from xml.sax.saxutils import quoteattr

import numpy as np

from moldtools.core.errors import InputError
from moldtools.core.geometry.mesh import TriMesh

_CORE_NS = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"
_MODEL_PART = "3D/3dmodel.model"
_CONTENT_TYPES = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
    '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
    '<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>'
    "</Types>\n")
_RELS = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
    f'<Relationship Target="/{_MODEL_PART}" Id="rel0" '
    'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>'
    "</Relationships>\n")


def _object_xml(index: int, name: str, mesh: TriMesh) -> str:
    v = mesh.vertices.astype(np.float32)
    vertices = "".join(f'<vertex x="{x:.9g}" y="{y:.9g}" z="{z:.9g}"/>' for x, y, z in v.tolist())
    triangles = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in mesh.faces.tolist())
    return (f'<object id="{index}" type="model" name={quoteattr(name)}><mesh><vertices>{vertices}</vertices>'
            f"<triangles>{triangles}</triangles></mesh></object>")


def write_3mf(path: str | Path, solids: dict[str, TriMesh], title: str = "MoldTools mold") -> None:
    """Write the named solids (closed, outward meshes in mm) as one 3MF package."""
    objects = "".join(_object_xml(i, name, mesh) for i, (name, mesh) in enumerate(solids.items(), start=1))
    items = "".join(f'<item objectid="{i}"/>' for i in range(1, len(solids) + 1))
    model = (f'<?xml version="1.0" encoding="UTF-8"?>\n<model unit="millimeter" xml:lang="en-US" '
             f'xmlns="{_CORE_NS}"><metadata name="Title">{_escape(title)}</metadata>'
             f'<metadata name="Application">MoldTools</metadata>'
             f"<resources>{objects}</resources><build>{items}</build></model>\n")
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("[Content_Types].xml", _CONTENT_TYPES)
        z.writestr("_rels/.rels", _RELS)
        z.writestr(_MODEL_PART, model)


def _escape(text: str) -> str:
    return quoteattr(text)[1:-1]


def read_3mf(path: str | Path) -> dict[str, TriMesh]:
    """The objects of a 3MF package's model placed by its build, by name (mm); InputError for a
    file that is not one. Only what `write_3mf` writes is read: meshes, no components, no
    build transforms."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read(_MODEL_PART))
    except (OSError, zipfile.BadZipFile, KeyError, ET.ParseError) as exc:
        raise InputError(f"not a readable 3MF package ({exc})", path=path, fix="export it again as 3MF") from exc
    ns = {"m": _CORE_NS}
    if root.get("unit", "millimeter") != "millimeter":
        raise InputError(f"3MF unit is {root.get('unit')}, not millimeter", path=path, fix="export it in mm")
    meshes = {}
    for obj in root.findall("m:resources/m:object", ns):
        mesh = obj.find("m:mesh", ns)
        v = np.array([[float(e.get(k)) for k in ("x", "y", "z")] for e in mesh.find("m:vertices", ns)], float)
        f = np.array([[int(e.get(k)) for k in ("v1", "v2", "v3")] for e in mesh.find("m:triangles", ns)], np.int64)
        meshes[obj.get("id")] = (obj.get("name") or f"object {obj.get('id')}", TriMesh(v, f))
    placed = [item.get("objectid") for item in root.findall("m:build/m:item", ns)]
    return {meshes[i][0]: meshes[i][1] for i in placed if i in meshes}
