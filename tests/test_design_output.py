"""Solids are checked as their STL will read back: float32 corners, equal ones welded."""

from __future__ import annotations

import manifold3d as m3d
import numpy as np
import pytest
from scipy.spatial import cKDTree

from moldtools.core.design import _as_written, _printable
from moldtools.core.errors import GeometryError
from moldtools.core.io.mesh_io import read_mesh, write_stl
from moldtools.core.mesh import TriMesh


def _two_cubes_along_an_edge(gap_mm: float) -> TriMesh:
    """Two unit cubes whose edges lie gap_mm apart (distinct vertices in float64)."""
    a = TriMesh.from_manifold(m3d.Manifold.cube([1.0, 1.0, 1.0]).translate((100.0, 0.0, 0.0)))
    b = TriMesh.from_manifold(m3d.Manifold.cube([1.0, 1.0, 1.0]).translate((101.0 + gap_mm, 1.0 + gap_mm, 0.0)))
    return TriMesh(np.vstack([a.vertices, b.vertices]), np.vstack([a.faces, b.faces + len(a.vertices)]))


def test_edge_contact_below_float32_resolution_is_separated(tmp_path):
    mesh = _two_cubes_along_an_edge(1e-9)
    assert mesh.is_watertight()  # in float64 the two shells are apart
    assert not _as_written(mesh).is_watertight()  # in an STL their edges fuse
    fixed = _printable("cubes", mesh)
    write_stl(tmp_path / "cubes.stl", fixed)
    back = read_mesh(tmp_path / "cubes.stl")
    assert back.is_watertight()
    assert np.isclose(back.volume(), 2.0, rtol=1e-3)
    # every corner stays within 0.01 mm of where it was (the manifold round trip reorders them)
    assert cKDTree(mesh.vertices).query(fixed.vertices)[0].max() < 0.01


def test_a_clean_solid_is_left_alone():
    mesh = TriMesh.from_manifold(m3d.Manifold.sphere(3.0, 48))
    assert _printable("sphere", mesh) is mesh


def test_an_open_mesh_is_refused():
    box = TriMesh.from_manifold(m3d.Manifold.cube([1.0, 1.0, 1.0]))
    with pytest.raises((GeometryError, ValueError)):
        _printable("open", TriMesh(box.vertices, box.faces[1:]))
