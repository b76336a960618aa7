"""The one meeting point of `TriMesh` and FreeCAD's `Mesh.Mesh`.

To FreeCAD: through a binary STL read by FreeCAD's own reader (0.25-0.7 s for 200k
triangles here, against 1.0 s for `Mesh.Mesh(list of triangles)`; `Mesh.Mesh((points, facets))` and
`addFacets((points, facets))` segfault in FreeCAD 0.20.2). STL stores float32, the
precision FreeCAD's mesh kernel keeps anyway. Back: from `Mesh.Topology`.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from moldtools.core.io.mesh_io import write_stl
from moldtools.core.geometry.mesh import TriMesh


def to_fc_mesh(mesh: TriMesh):
    """A `Mesh.Mesh` with the same triangles (coincident vertices merged, winding kept)."""
    import Mesh

    with tempfile.TemporaryDirectory(prefix="moldtools-mesh-") as tmp:
        path = Path(tmp) / "mesh.stl"
        write_stl(path, mesh)
        out = Mesh.Mesh()
        out.read(str(path))
    return out


def from_fc_mesh(fc_mesh) -> TriMesh:
    """A `TriMesh` (float64 mm) from a `Mesh.Mesh`."""
    points, facets = fc_mesh.Topology
    vertices = np.array([(p.x, p.y, p.z) for p in points], dtype=np.float64).reshape(-1, 3)
    return TriMesh(vertices, np.array(facets, dtype=np.int64).reshape(-1, 3))
