"""The wall offset is a true offset: every surface point at distance +/- 0.05 mm from the lumen."""

from __future__ import annotations

import manifold3d as m3d
import numpy as np
import pytest

from conftest import LIDC
from moldtools.core.distance import MeshDistance
from moldtools.core.io.mesh_io import read_mesh
from moldtools.core.mesh import TriMesh
from moldtools.core.offset import offset_surface

TOL_MM = 0.05


def _surface_points(mesh: TriMesh, n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform random points inside random faces (barycentric), plus every vertex."""
    face = rng.integers(0, mesh.n_faces, n)
    tri = mesh.triangles[face]
    uv = rng.random((n, 2))
    uv = np.where(uv.sum(axis=1, keepdims=True) > 1, 1 - uv, uv)
    inner = tri[:, 0] + uv[:, :1] * (tri[:, 1] - tri[:, 0]) + uv[:, 1:] * (tri[:, 2] - tri[:, 0])
    return np.vstack([mesh.vertices, inner])


def _assert_true_offset(lumen: TriMesh, out: TriMesh, wall: float, n: int, seed: int) -> np.ndarray:
    """Watertight, one genus-preserving component, outward, larger, every point at wall +/- tol."""
    assert out.is_watertight()
    solid = out.to_manifold()  # raises unless a valid manifold
    assert len(solid.decompose()) == 1  # no inner void shell, no stray island
    assert out.volume() > lumen.volume() > 0
    pts = _surface_points(out, n, np.random.default_rng(seed))
    sd = MeshDistance(lumen).signed_distance(pts)
    err = np.abs(sd - wall)
    assert err.max() <= TOL_MM, f"offset error {err.max():.4f} mm at {pts[np.argmax(err)]}"
    return sd


def test_sphere_offset_is_the_larger_sphere():
    lumen = TriMesh.from_manifold(m3d.Manifold.sphere(5.0, 128))
    out = offset_surface(lumen, 2.0)
    sd = _assert_true_offset(lumen, out, 2.0, 20000, 0)
    assert np.abs(sd - 2.0).mean() < 0.005
    radius = np.linalg.norm(out.vertices, axis=1)
    assert np.abs(radius - 7.0).max() < 0.01  # the faceted input sits ~1e-3 inside r = 5
    assert out.to_manifold().genus() == 0
    assert out.volume() == pytest.approx(4 / 3 * np.pi * 7.0**3, rel=2e-3)


def test_bent_tubes_with_a_crease_and_a_wide_lumen():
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
    out = offset_surface(lumen, 2.0)
    _assert_true_offset(lumen, out, 2.0, 60000, 1)
    assert out.to_manifold().genus() == 0
    # the axis of the wide tube is 5 mm deep: inside the offset, not a void
    inside = MeshDistance(out).signed_distance([[0.0, 0.0, 10.0]])
    assert inside[0] < -6.5
    # the crease between the two small branches, below the junction, is on the surface
    crease = out.vertices[(np.abs(out.vertices[:, 0]) < 0.2) & (out.vertices[:, 2] < -3)]
    assert len(crease) > 0
    assert np.abs(MeshDistance(lumen).signed_distance(crease) - 2.0).max() <= TOL_MM


@pytest.mark.slow
def test_child_sized_lidc_airway_offset():
    """The real LIDC0066 gen0-4 airway scaled to a child (x0.6): creases at every bifurcation,
    3 mm CT slice steps, capped branch ends, and a slit where two branches' walls meet."""
    lumen = read_mesh(LIDC / "LIDC0066_airway_gen0-4_mm.stl").transformed(np.diag([0.6, 0.6, 0.6, 1.0]))
    out = offset_surface(lumen, 2.0)
    _assert_true_offset(lumen, out, 2.0, 200000, 2)
    # facets at the creases (closest lumen points far apart across one facet) are within tolerance
    _, foot, _ = MeshDistance(lumen).closest_points(out.vertices)
    span = np.linalg.norm(foot[out.faces] - np.roll(foot[out.faces], 1, axis=1), axis=2).max(axis=1)
    crease = np.flatnonzero(span > 1.0)
    assert len(crease) > 100
    centroids = out.triangles[crease].mean(axis=1)
    assert np.abs(MeshDistance(lumen).signed_distance(centroids) - 2.0).max() <= TOL_MM


def test_rejects_bad_parameters():
    lumen = TriMesh.from_manifold(m3d.Manifold.cube((2.0, 2.0, 2.0)))
    with pytest.raises(ValueError):
        offset_surface(lumen, 0.0)
    with pytest.raises(ValueError):
        offset_surface(lumen, 1.0, voxel_mm=-0.1)
