"""Solids are checked as their STL will read back: float32 corners, equal ones welded."""

from __future__ import annotations

from pathlib import Path

import manifold3d as m3d
import numpy as np
import pytest
from scipy.spatial import cKDTree

from moldtools.core.geometry.printable import as_written, printable
from moldtools.core.errors import GeometryError
from moldtools.core.io.mesh_io import read_mesh, write_stl
from moldtools.core.geometry.mesh import TriMesh


def _two_cubes_along_an_edge(gap_mm: float) -> TriMesh:
    """Two unit cubes whose edges lie gap_mm apart (distinct vertices in float64)."""
    a = TriMesh.from_manifold(m3d.Manifold.cube([1.0, 1.0, 1.0]).translate((100.0, 0.0, 0.0)))
    b = TriMesh.from_manifold(m3d.Manifold.cube([1.0, 1.0, 1.0]).translate((101.0 + gap_mm, 1.0 + gap_mm, 0.0)))
    return TriMesh(np.vstack([a.vertices, b.vertices]), np.vstack([a.faces, b.faces + len(a.vertices)]))


def test_edge_contact_below_float32_resolution_is_separated(tmp_path):
    mesh = _two_cubes_along_an_edge(1e-9)
    assert mesh.is_watertight()  # in float64 the two shells are apart
    assert not as_written(mesh).is_watertight()  # in an STL their edges fuse
    fixed = printable("cubes", mesh)
    write_stl(tmp_path / "cubes.stl", fixed)
    back = read_mesh(tmp_path / "cubes.stl")
    assert back.is_watertight()
    assert np.isclose(back.volume(), 2.0, rtol=1e-3)
    # every corner stays within 0.01 mm of where it was (the manifold round trip reorders them)
    assert cKDTree(mesh.vertices).query(fixed.vertices)[0].max() < 0.01


def test_a_clean_solid_is_left_alone():
    mesh = TriMesh.from_manifold(m3d.Manifold.sphere(3.0, 48))
    assert printable("sphere", mesh) is mesh


def test_an_open_mesh_is_refused():
    box = TriMesh.from_manifold(m3d.Manifold.cube([1.0, 1.0, 1.0]))
    with pytest.raises((GeometryError, ValueError)):
        printable("open", TriMesh(box.vertices, box.faces[1:]))


def test_booleans_far_from_the_origin_are_printable(tmp_path):
    """Cut spheres placed where a scanner puts a patient (~1.7 m from the origin, float32 step
    1.2e-4 mm): some leave edges that fuse in float32; every one reads back watertight, with
    its volume, after `printable`."""
    rng = np.random.default_rng(1)
    fixed = 0
    for trial in range(120):
        s = m3d.Manifold.sphere(5.0, 64)
        for _ in range(6):
            cube = m3d.Manifold.cube((4.0, 4.0, 4.0), True).rotate(tuple(rng.uniform(0, 90, 3)))
            s = s - cube.translate(tuple(rng.uniform(-4, 4, 3)))
        mesh = TriMesh.from_manifold(s.translate((1400.0, -518.0, 1134.0)))
        out = printable(f"trial {trial}", mesh)
        if out is mesh:
            continue
        fixed += 1
        write_stl(tmp_path / "t.stl", out)
        back = read_mesh(tmp_path / "t.stl")
        assert back.is_watertight() and len(back.to_manifold().decompose()) == 1, trial
        assert back.volume() == pytest.approx(mesh.volume(), rel=1e-5), trial
        assert cKDTree(mesh.vertices).query(out.vertices)[0].max() < 0.01, trial
    assert fixed >= 2  # the case this test is for did occur (3 of the 120 with the locked manifold3d)


def test_a_knife_thin_part_far_from_the_origin_is_given_as_the_file_holds_it(tmp_path):
    """A wedge 2e-4 mm thick at its thin end (a plane grazing the cavity), where a scanner puts
    the patient (float32 step 1.2e-4 mm): its STL is watertight but holds another volume;
    `printable` gives the float32 form, so what is checked and written reads back equal."""
    wedge = m3d.Manifold.cube((10.0, 0.02, 5.0)) - m3d.Manifold.cube((12.0, 1.0, 6.0)).rotate(
        (0.0, 0.0, 0.1135)).translate((-1.0, 0.0002, -0.5))
    mesh = TriMesh.from_manifold(wedge.translate((1400.123456, -518.98765, 1134.5555)))
    assert as_written(mesh).is_watertight()
    assert abs(as_written(mesh).volume() - mesh.volume()) > 1e-5 * mesh.volume()  # the case is real
    out = printable("wedge", mesh)
    write_stl(tmp_path / "w.stl", out)
    back = read_mesh(tmp_path / "w.stl")
    assert back.is_watertight() and back.volume() == pytest.approx(out.volume(), rel=1e-9)
    assert out.volume() == pytest.approx(mesh.volume(), rel=0.05)  # the same wedge, to float32


def test_a_knot_of_slivers_that_snaps_into_a_closed_pocket_is_printable(tmp_path):
    """A corner of part A2 of sample seed 9 at 100k triangles (cut out of it with a 2 mm cube,
    tests/data/printable): a knot of sliver faces (edges down to 3e-9 mm) whose float32 corners
    close four faces into a pocket glued to the surface; moving the fused corners apart did
    not part them, and the design wrote nothing. Collapsing the short edges does."""
    data = np.load(Path(__file__).parent / "data" / "printable" / "sample_seed9_A2_corner.npz")
    mesh = TriMesh(data["vertices"], data["faces"].astype(np.int64))
    assert mesh.is_watertight() and not as_written(mesh).is_watertight()  # the case is real
    out = printable("A2", mesh)
    write_stl(tmp_path / "a2.stl", out)
    back = read_mesh(tmp_path / "a2.stl")
    assert back.is_watertight()
    assert back.volume() == pytest.approx(mesh.volume(), rel=1e-5)
    # no corner moved by more than 64 float32 steps at these coordinates (~17 mm: 1.9e-6 mm each)
    assert cKDTree(mesh.vertices).query(back.vertices)[0].max() < 64 * 2e-6
