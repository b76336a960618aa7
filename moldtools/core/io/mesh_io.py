"""Mesh files: binary STL writing, and reading (extended by the lumen import)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from moldtools.core.mesh import TriMesh

_STL_DTYPE = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def write_stl(path: str | Path, mesh: TriMesh, name: str = "moldtools") -> None:
    """Write a binary STL (mm, float32, outward normals)."""
    data = np.zeros(mesh.n_faces, dtype=_STL_DTYPE)
    data["normal"] = mesh.face_normals()
    data["v"] = mesh.triangles
    header = name.encode("ascii", "replace")[:80].ljust(80, b" ")
    with open(path, "wb") as fh:
        fh.write(header)
        fh.write(np.uint32(mesh.n_faces).tobytes())
        fh.write(data.tobytes())
