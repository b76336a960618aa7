"""TriMesh basics: volume, watertightness, the double-precision manifold3d round trip."""

from __future__ import annotations

import manifold3d as m3d
import numpy as np
import pytest

from moldtools.core.geometry.mesh import TriMesh


def _box() -> TriMesh:
    return TriMesh.from_manifold(m3d.Manifold.cube([2.0, 3.0, 4.0]))


def test_box_volume_area_bbox():
    box = _box()
    assert np.isclose(box.volume(), 24.0)
    assert np.isclose(box.area(), 2 * (6 + 8 + 12))
    lo, hi = box.bbox()
    assert np.allclose(lo, 0) and np.allclose(hi, [2, 3, 4])


def test_watertight_detects_holes_and_flipped_faces():
    box = _box()
    assert box.is_watertight()
    assert not TriMesh(box.vertices, box.faces[1:]).is_watertight()  # a hole
    flipped = box.faces.copy()
    flipped[0] = flipped[0, ::-1]
    assert not TriMesh(box.vertices, flipped).is_watertight()  # inconsistent winding
    assert not TriMesh(np.zeros((0, 3)), np.zeros((0, 3))).is_watertight()


def test_manifold_round_trip_keeps_double_precision():
    # a vertex far from the origin: float32 would move it by ~1e-5 mm
    sphere = m3d.Manifold.sphere(5.0, 64).translate((300.123456789, -200.0, 150.0))
    mesh = TriMesh.from_manifold(sphere)
    again = TriMesh.from_manifold(mesh.to_manifold())
    assert again.n_faces == mesh.n_faces
    assert np.abs(again.vertices - mesh.vertices).max() < 1e-12
    assert np.isclose(again.volume(), sphere.volume(), rtol=1e-12)


def test_transformed_mirror_keeps_outward_winding():
    box = _box()
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
    assert np.isclose(box.transformed(mirror).volume(), 24.0)


def test_the_solid_is_kept_with_the_mesh_only_while_its_arrays_are_unchanged():
    import pickle

    cube = TriMesh.from_manifold(m3d.Manifold.cube([1.0, 2.0, 3.0]))
    assert cube.to_manifold() is cube.to_manifold()
    moved = TriMesh(cube.vertices, cube.faces)
    assert moved.to_manifold().volume() == pytest.approx(6.0)
    cube.vertices = cube.vertices * 2.0  # new arrays: the old solid no longer stands for it
    assert cube.to_manifold().volume() == pytest.approx(48.0)
    back = pickle.loads(pickle.dumps(cube))
    assert np.array_equal(back.vertices, cube.vertices) and back.to_manifold().volume() == pytest.approx(48.0)
