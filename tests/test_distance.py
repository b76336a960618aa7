"""Exact point-to-mesh distance and signed distance, against brute force and analytic shapes."""

from __future__ import annotations

import manifold3d as m3d
import numpy as np
import pytest

from conftest import LIDC
from moldtools.core.distance import MeshDistance, closest_points, signed_distance
from moldtools.core.io.mesh_io import read_mesh
from moldtools.core.mesh import TriMesh


def _brute_distance(mesh: TriMesh, points: np.ndarray) -> np.ndarray:
    """Distance by another method than Ericson's regions: plane projection when it falls
    inside the triangle, else the nearest of the three clamped edge projections."""
    tri = mesh.triangles
    out = np.empty(len(points))
    for i, p in enumerate(points):
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        n = np.cross(b - a, c - a)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        h = np.einsum("ij,ij->i", p - a, n)
        foot = p - h[:, None] * n
        inside = np.ones(len(tri), dtype=bool)
        for u, w in ((a, b), (b, c), (c, a)):
            inside &= np.einsum("ij,ij->i", np.cross(w - u, foot - u), n) >= 0
        best = np.where(inside, np.abs(h), np.inf)
        for u, w in ((a, b), (b, c), (c, a)):
            e = w - u
            t = np.clip(np.einsum("ij,ij->i", p - u, e) / np.einsum("ij,ij->i", e, e), 0, 1)
            best = np.minimum(best, np.linalg.norm(u + t[:, None] * e - p, axis=1))
        out[i] = best.min()
    return out


def _winding(mesh: TriMesh, pts: np.ndarray) -> np.ndarray:
    """Generalized winding number (van Oosterom-Strackee solid angles): 1 inside, 0 outside."""
    a, b, c = (mesh.triangles[None, :, k] - pts[:, None] for k in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
    det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("pfi,pfi->pf", a, b) * lc + np.einsum("pfi,pfi->pf", b, c) * la \
        + np.einsum("pfi,pfi->pf", c, a) * lb
    return np.arctan2(det, den).sum(axis=1) / (2 * np.pi)


def _box_sd(points: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Analytic signed distance of the axis-aligned box [-half, half]."""
    q = np.abs(points) - half
    outside = np.linalg.norm(np.maximum(q, 0), axis=1)
    inside = np.minimum(q.max(axis=1), 0)
    return outside + inside


@pytest.fixture(scope="module")
def lidc_lumen() -> TriMesh:
    """The real LIDC0066 gen0-4 airway at child size (x0.6)."""
    return read_mesh(LIDC / "LIDC0066_airway_gen0-4_mm.stl").transformed(np.diag([0.6, 0.6, 0.6, 1.0]))


@pytest.fixture(scope="module")
def box() -> tuple[TriMesh, np.ndarray]:
    half = np.array([3.0, 2.0, 1.5])
    mesh = TriMesh.from_manifold(m3d.Manifold.cube(2 * half, center=True))
    return mesh, half


def test_matches_brute_force_on_sphere_and_lumen_like_shape():
    rng = np.random.default_rng(1)
    sphere = TriMesh.from_manifold(m3d.Manifold.sphere(5.0, 48))
    # a non-convex solid: two crossing cylinders (concave creases where they meet)
    cross = m3d.Manifold.cylinder(20, 2.0, 2.0, 40, center=True) + \
        m3d.Manifold.cylinder(20, 1.5, 1.5, 40, center=True).rotate((0, 60, 0))
    crossing = TriMesh.from_manifold(cross)
    for mesh, span in ((sphere, 8.0), (crossing, 12.0)):
        pts = rng.uniform(-span, span, (300, 3))
        # and points right on and next to the surface
        pts = np.vstack([pts, mesh.vertices[:50], mesh.vertices[:50] + rng.normal(0, 1e-3, (50, 3))])
        dist, closest, face = closest_points(mesh, pts)
        assert np.abs(dist - _brute_distance(mesh, pts)).max() < 1e-10
        # the closest point lies on the reported face, at the reported distance
        assert np.allclose(np.linalg.norm(closest - pts, axis=1), dist)
        tri = mesh.triangles[face]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        assert np.abs(np.einsum("ij,ij->i", closest - tri[:, 0], n)).max() < 1e-9


def test_box_signed_distance_exact_at_faces_edges_and_corners(box):
    mesh, half = box
    rng = np.random.default_rng(2)
    pts = rng.uniform(-6, 6, (3000, 3))
    # points hugging edges and corners from inside and outside (where face-normal signs fail)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    edge_mid = np.array([[0, 1, 1], [1, 0, 1], [1, 1, 0], [0, -1, 1], [-1, 0, -1], [1, -1, 0]]) * half
    near = []
    for base in np.vstack([corners, edge_mid]):
        for eps in (1e-4, 1e-2, 0.3):
            near.append(base + eps * rng.normal(size=(40, 3)))
    pts = np.vstack([pts] + near)
    md = MeshDistance(mesh)
    sd = md.signed_distance(pts)
    truth = _box_sd(pts, half)
    assert np.abs(sd - truth).max() < 1e-9
    # sign exactly right wherever the point is not on the surface itself
    off = np.abs(truth) > 1e-12
    assert np.all(np.sign(sd[off]) == np.sign(truth[off]))


def test_sphere_and_cylinder_signed_distance_within_facet_error():
    rng = np.random.default_rng(3)
    r = 10.0
    n_seg = 256
    sphere = TriMesh.from_manifold(m3d.Manifold.sphere(r, n_seg))
    # a facet inscribed in the sphere lies at most circumradius^2 / (2 r) inside it
    edge = np.linalg.norm(sphere.triangles - np.roll(sphere.triangles, 1, axis=1), axis=2).max()
    sag = edge**2 / (3 * 2 * r) * 1.01 + 1e-5  # circumradius <= edge / sqrt(3) for these facets
    pts = rng.uniform(-15, 15, (4000, 3))
    rad = np.linalg.norm(pts, axis=1)
    sd = signed_distance(sphere, pts)
    assert np.abs(sd - (rad - r)).max() < sag
    clear = np.abs(rad - r) > sag
    assert np.all(np.sign(sd[clear]) == np.sign(rad[clear] - r))

    # cylinder r=4, z in [0, 20]: exact analytic sd includes the rim edges
    cyl = TriMesh.from_manifold(m3d.Manifold.cylinder(20.0, 4.0, 4.0, 512))
    pts = rng.uniform([-7, -7, -3], [7, 7, 23], (4000, 3))
    radial = np.hypot(pts[:, 0], pts[:, 1]) - 4.0
    axial = np.abs(pts[:, 2] - 10.0) - 10.0
    truth = np.hypot(np.maximum(radial, 0), np.maximum(axial, 0)) + np.minimum(np.maximum(radial, axial), 0)
    sd = MeshDistance(cyl).signed_distance(pts)
    sag = 4.0 * (1 - np.cos(np.pi / 512)) * 2
    assert np.abs(sd - truth).max() < sag
    clear = np.abs(truth) > sag
    assert np.all(np.sign(sd[clear]) == np.sign(truth[clear]))


def test_signs_on_a_real_lumen_agree_with_winding(lidc_lumen):
    """Sign near the LIDC airway (saddles, carina, caps) equals the generalized winding number."""
    mesh = lidc_lumen
    rng = np.random.default_rng(4)
    face = rng.integers(0, mesh.n_faces, 120)
    tri = mesh.triangles[face]
    centre = tri.mean(axis=1)
    n = mesh.face_normals()[face]
    pts = np.vstack([centre + n * 0.05, centre - n * 0.05, mesh.vertices[rng.integers(0, len(mesh.vertices), 100)]
                     + rng.normal(0, 0.2, (100, 3))])
    sd = MeshDistance(mesh).signed_distance(pts)
    # winding number of a closed mesh: 1 inside, 0 outside (van Oosterom-Strackee solid angles)
    winding = np.concatenate([_winding(mesh, chunk) for chunk in np.array_split(pts, 17)])
    inside = winding > 0.5
    assert inside[:120].sum() == 0 and inside[120:240].sum() == 120
    assert np.all((sd < 0) == inside)


def test_degenerate_faces_and_empty_mesh():
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], dtype=float)
    mesh = TriMesh(v, [[0, 1, 2], [0, 1, 3]])  # first face has zero area
    dist, closest, face = closest_points(mesh, [[0.5, 0.5, 1.0], [3.0, 0.0, 0.0]])
    assert dist[0] == pytest.approx(1.0)
    assert dist[1] == pytest.approx(1.0)
    with pytest.raises(ValueError):
        MeshDistance(TriMesh(np.zeros((0, 3)), np.zeros((0, 3))))
