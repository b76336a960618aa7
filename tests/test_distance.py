"""Exact point-to-mesh distance and signed distance, against brute force and analytic shapes."""

from __future__ import annotations

import manifold3d as m3d
import numpy as np
import pytest

from conftest import LIDC
from moldtools.core.geometry.distance import MeshDistance, closest_points, signed_distance
from moldtools.core.io.mesh_io import read_mesh
from moldtools.core.geometry.mesh import TriMesh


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


@pytest.mark.shared_data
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


@pytest.fixture()
def threads():
    """Run a test body with a given number of numba threads, then restore the default."""
    import numba

    default = numba.get_num_threads()
    yield numba.set_num_threads
    numba.set_num_threads(default)


@pytest.mark.shared_data
def test_parallel_queries_equal_serial_ones_exactly(lidc_lumen, threads):
    md = MeshDistance(lidc_lumen)
    rng = np.random.default_rng(5)
    lo, hi = lidc_lumen.bbox()
    pts = rng.uniform(lo - 5, hi + 5, (20_000, 3))
    d = rng.normal(size=3)
    lengths = rng.uniform(0, 10, len(pts))
    answers = []
    for n in (1, 2):
        threads(n)
        answers.append((md.query(pts), md.segment_query(pts, d, lengths), md.first_within(pts, d, lengths, 0.8)))
    for serial, parallel in zip(*answers):
        for a, b in zip(serial, parallel):
            assert np.array_equal(a, b, equal_nan=True)
    # and a few queries (run on the calling thread) answer as the same ones among many
    few = md.query(pts[:7])
    assert all(np.array_equal(a, b[:7]) for a, b in zip(few, answers[0][0]))


@pytest.mark.shared_data
def test_upper_bound_and_least(lidc_lumen):
    md = MeshDistance(lidc_lumen)
    rng = np.random.default_rng(6)
    lo, hi = lidc_lumen.bbox()
    pts = rng.uniform(lo - 5, hi + 5, (5000, 3))
    dist, closest, face, _ = md.query(pts)
    bounded, bclosest, bface, _ = md.query(pts, upper_bound=1.5)
    near = dist < 1.5
    assert near.sum() > 100 and (~near).sum() > 100
    assert np.array_equal(bounded[near], dist[near]) and np.array_equal(bface[near], face[near])
    assert np.all(np.isinf(bounded[~near])) and np.all(bface[~near] == -1) and np.isnan(bclosest[~near]).all()
    # one bound per point
    per_point = rng.uniform(0, 4, len(pts))
    b2 = md.query(pts, upper_bound=per_point)[0]
    assert np.array_equal(b2[dist < per_point], dist[dist < per_point]) and np.isinf(b2[dist >= per_point]).all()
    # least: the least distance exact, and every one below exact_below
    least = md.query(pts, least=True, exact_below=1.0)[0]
    assert least.min() == dist.min()
    assert np.array_equal(least[dist < 1.0], dist[dist < 1.0])
    assert np.all(least[np.isfinite(least)] == dist[np.isfinite(least)])
    with pytest.raises(ValueError):
        md.query(pts[:3], upper_bound=-1.0)


@pytest.mark.shared_data
def test_least_of_many_queries_is_exact_wherever_it_lies(lidc_lumen):
    """A `least` query over thousands first answers every 16th: the least of all stays exact
    (the same distance, place and face) whether it lies among those or not, and nothing comes
    back below it."""
    md = MeshDistance(lidc_lumen)
    rng = np.random.default_rng(9)
    for _ in range(12):  # directions: where the traversal's rounding and the reported distance differ
        vi = rng.integers(0, len(lidc_lumen.vertices), 10_000)
        pts = lidc_lumen.vertices[vi] + rng.normal(0, 2.0, (10_000, 3))
        d = rng.normal(size=3)
        lengths = rng.uniform(0, 6, len(pts))
        apart = md.segment_query(pts, d, lengths)[0] > 0.3  # no segment through the lumen: no ties at 0
        pts, lengths = pts[apart], lengths[apart]
        assert len(pts) > 16 * 256
        seg = md.segment_query(pts, d, lengths)
        dist = md.query(pts)
        for full, ask in ((seg, lambda p, ln: md.segment_query(p, d, ln, least=True)),
                          (dist, lambda p, ln: md.query(p, least=True))):
            k = int(np.argmin(full[0]))
            for at in (0, 5):  # among the first answered (index 0), and not (index 5)
                order = np.arange(len(pts))
                order[[at, k]] = order[[k, at]]
                least = ask(pts[order], lengths[order])
                assert np.argmin(least[0]) == at and least[0][at] == full[0][k]
                assert np.array_equal(least[1][at], full[1][k]) and least[-1][at] == full[-1][k]
                assert np.all(least[0][np.isfinite(least[0])] == full[0][order][np.isfinite(least[0])])


def test_segment_distance_exact_on_a_box(box):
    """Segments past a face, an edge and a corner of the box, and through it (analytic)."""
    mesh, half = box
    md = MeshDistance(mesh)
    hx, hy, hz = half
    starts = np.array([
        [-10.0, 0.0, hz + 0.7],  # along x above the top face: 0.7 over [s = 10 - hx, 10 + hx]
        [hx + 0.3, -10.0, hz + 0.4],  # along y beside the top-right edge: hypot(0.3, 0.4)
        [hx + 1.0, hy + 2.0, -10.0],  # along z past the vertical edge: hypot(1, 2)
        [-10.0, 0.0, 0.0],  # through the box: crosses its surface at s = 10 - hx
        [hx + 2.0, hy + 2.0, hz + 2.0],  # toward the corner, stopping short: 2 sqrt(3) - 1
    ])
    dirs = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 0]]
    expect = [0.7, 0.5, np.hypot(1.0, 2.0), 0.0]
    for p, d, e in zip(starts, dirs, expect):
        dist, s, q, _ = md.segment_query(p[None], d, 20.0)
        assert dist[0] == pytest.approx(e, abs=1e-12)
        assert np.linalg.norm(p + s[0] * np.asarray(d, float) - q[0]) == pytest.approx(e, abs=1e-12)
    dist, s, q, _ = md.segment_query(starts[3][None], [1, 0, 0], 20.0)
    assert s[0] == pytest.approx(10.0 - hx, abs=1e-12)
    corner_dir = -np.ones(3) / np.sqrt(3.0)
    dist, s, q, _ = md.segment_query(starts[4][None], corner_dir, 1.0)
    assert dist[0] == pytest.approx(2.0 * np.sqrt(3.0) - 1.0, abs=1e-12) and s[0] == pytest.approx(1.0)
    assert q[0] == pytest.approx(half, abs=1e-12)


@pytest.mark.shared_data
def test_segment_distance_matches_dense_sampling(lidc_lumen):
    md = MeshDistance(lidc_lumen)
    rng = np.random.default_rng(7)
    vi = rng.integers(0, len(lidc_lumen.vertices), 150)
    starts = lidc_lumen.vertices[vi] + rng.normal(0, 1.5, (150, 3))
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    lengths = rng.uniform(0, 6, 150)
    dist, s, q, face = md.segment_query(starts, d, lengths)
    step = 2e-3
    for i in range(len(starts)):
        ss = np.linspace(0.0, lengths[i], int(lengths[i] / step) + 2)
        sampled = md.query(starts[i] + ss[:, None] * d)[0]
        # exact: never above the sampled minimum, and at most half a step (1-Lipschitz) below
        assert sampled.min() - step / 2 - 1e-12 <= dist[i] <= sampled.min() + 1e-12
    assert np.allclose(np.linalg.norm(starts + s[:, None] * d - q, axis=1), dist, atol=1e-12)
    # the closest points lie on the reported faces
    tri = lidc_lumen.triangles[face]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert np.abs(np.einsum("ij,ij->i", q - tri[:, 0], n)).max() < 1e-9


def test_first_within_on_a_box_face_edge_and_corner(box):
    mesh, half = box
    md = MeshDistance(mesh)
    hx, hy, hz = half
    r = 0.8
    cases = [
        ([0.0, 0.0, hz + 5.0], [0, 0, -1], 5.0 - r),  # straight at the top face
        ([hx + 3.0, hy + 4.0, 0.0], [-0.6, -0.8, 0.0], 5.0 - r),  # at a vertical edge, square on
        ([hx + 2.0, hy + 2.0, hz + 2.0], -np.ones(3) / np.sqrt(3.0), 2.0 * np.sqrt(3.0) - r),  # at a corner
        ([0.0, 0.0, hz + 0.5], [1, 0, 0], 0.0),  # starts within r
        ([0.0, 0.0, hz + 5.0], [0, 0, 1], np.inf),  # moves away
    ]
    for p, d, e in cases:
        s, face = md.first_within(np.array([p]), d, 20.0, r)
        assert s[0] == pytest.approx(e, abs=1e-12)
        assert (face[0] >= 0) == np.isfinite(e)
    # too short to get there
    assert np.isinf(md.first_within(np.array([[0.0, 0.0, hz + 5.0]]), [0, 0, -1], 4.0, r)[0][0])


@pytest.mark.shared_data
def test_first_within_matches_dense_sampling(lidc_lumen):
    md = MeshDistance(lidc_lumen)
    rng = np.random.default_rng(8)
    vi = rng.integers(0, len(lidc_lumen.vertices), 300)
    starts = lidc_lumen.vertices[vi] + rng.normal(0, 2.0, (300, 3))
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    lengths = rng.uniform(0, 6, 300)
    r = 0.75
    entry, _ = md.first_within(starts, d, lengths, r)
    step = 1e-3
    hits = 0
    for i in range(len(starts)):
        ss = np.arange(0.0, lengths[i] + step / 2, step)
        sampled = md.query(starts[i] + ss[:, None] * d)[0]
        inside = np.flatnonzero(sampled <= r)
        if len(inside) == 0:
            if np.isfinite(entry[i]):  # a dip between samples: the entry must be real
                assert md.query(starts[i] + entry[i] * d)[0][0] <= r + 1e-9
            continue
        hits += 1
        assert ss[inside[0]] - step - 1e-12 <= entry[i] <= ss[inside[0]] + 1e-12
        if entry[i] > 0:
            assert md.query(starts[i] + entry[i] * d)[0][0] == pytest.approx(r, abs=1e-9)
    assert hits > 50
