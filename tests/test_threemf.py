"""3MF export: every solid comes back named, in mm, watertight and with its volume; a file
that is not a 3MF package gets one clear error."""

from __future__ import annotations

import zipfile

import manifold3d as m3d
import numpy as np
import pytest

from moldtools.core.errors import InputError
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.io.threemf import read_3mf, write_3mf


def test_named_solids_come_back_as_written(tmp_path):
    solids = {"A1": TriMesh.from_manifold(m3d.Manifold.sphere(5.0, 48).translate((300.25, -120.5, 911.0))),
              "B2 & <core>": TriMesh.from_manifold(m3d.Manifold.cube((10.0, 4.0, 2.0)) - m3d.Manifold.cube((1.0, 1.0, 9.0)))}
    write_3mf(tmp_path / "mold.3mf", solids)
    with zipfile.ZipFile(tmp_path / "mold.3mf") as z:
        assert {"[Content_Types].xml", "_rels/.rels", "3D/3dmodel.model"} <= set(z.namelist())
        assert b'unit="millimeter"' in z.read("3D/3dmodel.model")
    back = read_3mf(tmp_path / "mold.3mf")
    assert list(back) == list(solids)
    for name, mesh in solids.items():
        got = back[name]
        assert got.is_watertight() and got.n_faces == mesh.n_faces
        # corners written with 9 digits come back as the same float32 numbers the STL holds
        assert np.array_equal(got.vertices.astype(np.float32), mesh.vertices.astype(np.float32))
        assert got.volume() == pytest.approx(mesh.volume(), rel=1e-6)


def test_a_file_that_is_no_3mf_is_refused(tmp_path):
    (tmp_path / "x.3mf").write_text("solid nonsense")
    with pytest.raises(InputError, match="x.3mf: not a readable 3MF package"):
        read_3mf(tmp_path / "x.3mf")
