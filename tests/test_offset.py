"""The wall offset is a true offset: every surface point at distance +/- 0.05 mm from the lumen."""

from __future__ import annotations

import manifold3d as m3d
import numpy as np
import pytest

from conftest import LIDC
from moldtools.core.geometry.distance import MeshDistance
from moldtools.core.errors import GeometryError
from moldtools.core.io.mesh_io import read_mesh
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.offset import offset_surface

TOL_MM = 0.05


def facet_points(mesh: TriMesh, order: int = 4) -> np.ndarray:
    """Every facet sampled on a barycentric lattice of the given order (its corners, points
    along its edges and inside it: 15 per facet at order 4), so that a chord straying from
    the offset anywhere, not only at vertices, is seen."""
    uv = np.array([(i, j) for i in range(order + 1) for j in range(order + 1 - i)], dtype=np.float64) / order
    tri = mesh.triangles
    points = tri[:, None, 0] + uv[None, :, :1] * (tri[:, None, 1] - tri[:, None, 0]) \
        + uv[None, :, 1:] * (tri[:, None, 2] - tri[:, None, 0])
    return points.reshape(-1, 3)


def _assert_true_offset(lumen: TriMesh, out: TriMesh, wall: float) -> np.ndarray:
    """Watertight, one genus-preserving component, outward, larger, every facet at wall +/- tol."""
    assert out.is_watertight()
    solid = out.to_manifold()  # raises unless a valid manifold
    assert len(solid.decompose()) == 1  # no inner void shell, no stray island
    assert out.volume() > lumen.volume() > 0
    pts = facet_points(out)
    sd = MeshDistance(lumen).signed_distance(pts)
    err = np.abs(sd - wall)
    assert err.max() <= TOL_MM, f"offset error {err.max():.4f} mm at {pts[np.argmax(err)]}"
    return sd


def test_sphere_offset_is_the_larger_sphere():
    lumen = TriMesh.from_manifold(m3d.Manifold.sphere(5.0, 128))
    out = offset_surface(lumen, 2.0)
    sd = _assert_true_offset(lumen, out, 2.0)
    # facets are split until they are estimated within 0.02 mm: on average far closer
    assert np.abs(sd - 2.0).max() < 0.025
    assert np.abs(sd - 2.0).mean() < 0.01
    radius = np.linalg.norm(out.vertices, axis=1)
    assert np.abs(radius - 7.0).max() < 0.01  # the faceted input sits ~1e-3 inside r = 5
    assert out.to_manifold().genus() == 0
    # chords of a sphere lie inside it, by at most the split tolerance
    assert 4 / 3 * np.pi * 6.98**3 < out.volume() < 4 / 3 * np.pi * 7.0**3


@pytest.mark.parametrize("wall", [2.0, 1.0])  # a thinner wall gets a finer default grid
def test_bent_tubes_with_a_crease_and_a_wide_lumen(wall):
    """Two capsules meeting at 70 deg: a concave crease between them (the carina case);
    the trachea-like one is wider (r = 5) than the wall, so its deep inside must stay filled."""
    def capsule(p0, p1, r):
        return m3d.Manifold.hull_points(np.vstack([
            np.asarray(m3d.Manifold.sphere(r, 96).translate(tuple(p)).to_mesh().vert_properties)[:, :3]
            for p in (p0, p1)]))
    angle = np.radians(70)
    solid = capsule((0, 0, 0), (0, 0, 20), 5.0) + \
        capsule((0, 0, 0), (16 * np.sin(angle), 0, -16 * np.cos(angle)), 2.0) + \
        capsule((0, 0, 0), (-16 * np.sin(angle), 0, -16 * np.cos(angle)), 2.5)
    lumen = TriMesh.from_manifold(solid)
    out = offset_surface(lumen, wall)
    _assert_true_offset(lumen, out, wall)
    assert out.to_manifold().genus() == 0
    # the axis of the wide tube is 5 mm deep: inside the offset, not a void
    inside = MeshDistance(out).signed_distance([[0.0, 0.0, 10.0]])
    assert inside[0] < -(wall + 4.5)
    # vertices are on the offset (moved there exactly, re-measured across creases)
    assert np.abs(MeshDistance(lumen).signed_distance(out.vertices) - wall).max() <= 0.005
    # the crease between the two small branches, below the junction, is on the surface
    assert np.any((np.abs(out.vertices[:, 0]) < 0.2) & (out.vertices[:, 2] < -3))


@pytest.mark.shared_data
def test_child_sized_lidc_airway_offset():
    """The real LIDC0066 gen0-4 airway scaled to a child (x0.6): creases at every bifurcation,
    3 mm CT slice steps, capped branch ends, and a slit where two branches' walls meet."""
    lumen = read_mesh(LIDC / "LIDC0066_airway_gen0-4_mm.stl").transformed(np.diag([0.6, 0.6, 0.6, 1.0]))
    out = offset_surface(lumen, 2.0)
    _assert_true_offset(lumen, out, 2.0)
    # facets at the creases (closest lumen points far apart across one facet), where chords
    # stray most, sampled finer still (45 points each)
    dist = MeshDistance(lumen)
    d, foot, _ = dist.closest_points(out.vertices)
    assert np.abs(d - 2.0).max() <= 0.005
    span = np.linalg.norm(foot[out.faces] - np.roll(foot[out.faces], 1, axis=1), axis=2).max(axis=1)
    crease = np.flatnonzero(span > 1.0)
    assert len(crease) > 100
    pts = facet_points(TriMesh(out.vertices, out.faces[crease]), order=8)
    assert np.abs(dist.signed_distance(pts) - 2.0).max() <= TOL_MM


def test_separate_lumens_are_refused():
    """Two spheres 10 mm apart: their offsets by 2 mm stay apart, two solids."""
    solid = m3d.Manifold.sphere(3.0, 64) + m3d.Manifold.sphere(3.0, 64).translate((16.0, 0.0, 0.0))
    with pytest.raises(GeometryError, match="separate solids"):
        offset_surface(TriMesh.from_manifold(solid), 2.0)


def test_rejects_bad_parameters():
    lumen = TriMesh.from_manifold(m3d.Manifold.cube((2.0, 2.0, 2.0)))
    with pytest.raises(ValueError):
        offset_surface(lumen, 0.0)
    with pytest.raises(ValueError):
        offset_surface(lumen, 1.0, voxel_mm=-0.1)


def test_planes_facing_apart_have_no_crease_and_no_division_by_zero():
    """Tangent planes of a thin sheet's two sides (normals opposite) are parallel: no crease
    line, the point asked about is kept, and numpy prints nothing (it printed `divide by zero`
    to the user); planes at 90 deg meet on their common line."""
    import warnings

    from moldtools.core.geometry.offset import _planes_meet

    pa = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    na = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    pb = np.array([[0.0, 0.0, 0.3], [1.0, 0.0, 0.0]])
    nb = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    near = np.array([[0.2, 0.1, 0.15], [0.5, 0.5, 0.5]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        x, ok = _planes_meet(pa, na, pb, nb, near)
    assert ok.tolist() == [False, True]
    assert np.allclose(x, [[0.2, 0.1, 0.15], [1.0, 0.5, 0.0]])
