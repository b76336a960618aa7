"""Cutting mesh (paper 4.3, Fig. 12) and the split of the body into A and B."""

from __future__ import annotations

import numpy as np
import pytest

from moldtools.core.steps.s05_cutting_mesh import CuttingMeshParams, build_cutting_mesh, split_body
from moldtools.core.geometry.tree import CenterlineTree
from tests.test_cutting_cases import Body, capsule_body, child_tree, frame_from_axes, real_setup, tree_from_branches

FLAT = frame_from_axes([0, 0, 0], [0, 1, 0], [0, 0, 1])  # world = local


def _mesh_edges(faces: np.ndarray) -> set[tuple[int, int]]:
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return set(map(tuple, e.tolist()))


def centroid(mesh) -> np.ndarray:
    """Volume centroid of a closed mesh (signed tetrahedra from the origin)."""
    t = mesh.triangles
    vol = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])) / 6.0
    return (vol[:, None] * t.sum(axis=1) / 4.0).sum(axis=0) / vol.sum()


def _vertex_index(mesh_vertices: np.ndarray, p: np.ndarray) -> int:
    d = np.linalg.norm(mesh_vertices - p, axis=1)
    assert d.min() < 1e-9, f"centerline point {p} is not a mesh vertex"
    return int(np.argmin(d))


def _check_edges_constrained(tree: CenterlineTree, cut) -> int:
    """Every kept centerline edge is an edge of the lifted surface, between the tree's 3D points."""
    edges = _mesh_edges(cut.surface.faces)
    count = 0
    for bid, k, p0, p1 in tree.edges():
        if (bid, k) not in cut.edge_faces:
            continue
        a, b = _vertex_index(cut.surface.vertices, p0), _vertex_index(cut.surface.vertices, p1)
        assert tuple(sorted((a, b))) in edges
        fi, fj = cut.edge_faces[(bid, k)]
        assert {a, b} <= set(cut.surface.faces[fi]) and {a, b} <= set(cut.surface.faces[fj]) and fi != fj
        count += 1
    return count


@pytest.fixture(scope="module")
def child_case():
    tree = child_tree()
    body, _ = capsule_body(tree, FLAT)
    return tree, body, build_cutting_mesh(tree, FLAT, body)


@pytest.fixture(scope="module")
def lidc_case():
    tree, frame, body = real_setup("lidc")
    return tree, frame, body, build_cutting_mesh(tree, frame, body)


def test_child_mesh_holds_every_centerline_edge(child_case):
    tree, body, cut = child_case
    n_edges = len(tree.edges())
    assert cut.n_centerline_edges == n_edges == 14
    assert len(cut.edge_faces) == n_edges and not cut.warnings
    assert _check_edges_constrained(tree, cut) == n_edges


def test_threshold_and_grid_clearance(child_case):
    tree, body, cut = child_case
    proj = [np.hypot(p1[0] - p0[0], p1[2] - p0[2]) for _, _, p0, p1 in tree.edges()]
    assert cut.threshold_mm == pytest.approx(float(np.median(proj)))
    v = cut.local.vertices
    grid = np.abs(v[:, 1]) == 0
    cl = tree.all_points()
    on_cl = np.array([np.linalg.norm(cl - p, axis=1).min() < 1e-9 for p in v])
    # lifted centerline vertices keep their out-of-plane offset; the grid lies on the plane
    assert np.allclose(v[on_cl, 1], [cl[np.argmin(np.linalg.norm(cl - p, axis=1)), 1] for p in v[on_cl]])
    corners_or_far = grid & ~on_cl
    # grid points closer than the threshold to a projected centerline edge were removed
    from moldtools.core.steps.s05_cutting_mesh import _dist_to_segments

    a = np.array([p0[[0, 2]] for *_, p0, _ in tree.edges()])
    b = np.array([p1[[0, 2]] for *_, _, p1 in tree.edges()])
    d = _dist_to_segments(v[corners_or_far][:, [0, 2]], a, b)
    x0, x1, z0, z1 = cut.rect_local
    corner = np.isin(v[corners_or_far][:, 0], [x0, x1]) & np.isin(v[corners_or_far][:, 2], [z0, z1])
    assert (d[~corner] >= cut.threshold_mm - 1e-9).all()


def test_surface_covers_body_section_and_faces_a(child_case):
    tree, body, cut = child_case
    x0, x1, z0, z1 = cut.rect_local
    assert x0 < body.local_min[0] and x1 > body.local_max[0] and z0 < body.local_min[2] and z1 > body.local_max[2]
    t = cut.local.triangles[:, :, [0, 2]]
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    area2d = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    assert area2d.sum() == pytest.approx((x1 - x0) * (z1 - z0), rel=1e-9)
    assert (cut.surface.face_normals() @ FLAT.normal > 0).all()
    # open surface: exactly one boundary loop, the rectangle
    _, counts = cut.surface.edge_use_counts()
    assert set(counts.tolist()) == {1, 2}


def test_tip_and_trachea_extensions(child_case):
    tree, body, cut = child_case
    v = cut.local.vertices
    top = tree.root_branch.points[0]
    # the trachea's cut runs straight up to the grid's top edge, at the root's height
    assert np.any(np.all(np.isclose(v, [top[0], top[1], cut.rect_local[3]]), axis=1))
    for b in tree.branches:
        if b.children:
            continue
        d = b.points[-1] - b.points[-2]
        d /= np.linalg.norm(d)
        beyond = v - b.points[-1]
        along = beyond @ d
        off = np.linalg.norm(beyond - np.outer(along, d), axis=1)
        assert np.any((off < 1e-6) & (along > b.radius_mm + 2.0)), f"branch {b.id} has no extension past its cap"


def test_split_volumes_and_sides(child_case):
    tree, body, cut = child_case
    a, b = split_body(body.body, cut, FLAT)
    total = body.body.to_manifold().volume()
    assert a.is_watertight() and b.is_watertight()
    assert (a.volume() + b.volume()) == pytest.approx(total, rel=1e-6)
    assert a.volume() > 0.2 * total and b.volume() > 0.2 * total
    assert (centroid(a) - centroid(b)) @ FLAT.normal > 10.0
    # A and B are disjoint: their intersection has no volume
    assert (a.to_manifold() ^ b.to_manifold()).volume() == pytest.approx(0.0, abs=1e-6 * total)


def test_rotated_frame_gives_the_same_mesh(child_case):
    tree, body, cut = child_case
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    shift = np.array([120.0, -40.0, 300.0])
    moved = CenterlineTree.from_dict(tree.to_dict())
    for br in moved.branches:
        br.points = br.points @ q.T + shift
    moved.root_point = moved.branches[0].points[0]
    frame = frame_from_axes(shift, q @ FLAT.normal, q @ np.array([0, 0, 1.0]))
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = q, shift
    body2 = Body(body.body.transformed(m), body.local_min, body.local_max)
    cut2 = build_cutting_mesh(moved, frame, body2)
    assert cut2.threshold_mm == pytest.approx(cut.threshold_mm)
    assert len(cut2.edge_faces) == len(cut.edge_faces)
    assert np.allclose(np.sort(cut2.local.vertices, axis=0), np.sort(cut.local.vertices, axis=0), atol=1e-6)
    a, b = split_body(body2.body, cut2, frame)
    assert (centroid(a) - centroid(b)) @ frame.normal > 10.0


def test_deterministic(child_case):
    tree, body, cut = child_case
    again = build_cutting_mesh(tree, FLAT, body)
    assert np.array_equal(again.surface.vertices, cut.surface.vertices)
    assert np.array_equal(again.surface.faces, cut.surface.faces)
    assert again.edge_faces == cut.edge_faces


def _crossing_tree() -> CenterlineTree:
    """Branch 3 (generation 2, out of plane) crosses branch 1 (generation 1) in projection."""
    return tree_from_branches([
        (0, -1, [[0, 0, 40], [0, 0, 20]], 4.0),
        (1, 0, [[0, 0, 20], [-10, 0, 10], [-20, 0, 0]], 3.0),
        (2, 0, [[0, 0, 20], [10, 0, 10], [20, 0, 0]], 3.0),
        (3, 2, [[10, 0, 10], [-15, 10, 15]], 2.0),
    ])


def test_crossing_projections_warn_and_resolve():
    tree = _crossing_tree()
    body, _ = capsule_body(tree, FLAT)
    cut = build_cutting_mesh(tree, FLAT, body)
    crossing = [w for w in cut.warnings if "branches 1 and 3" in w]
    assert len(crossing) == 1 and "branch 3 gives way" in crossing[0]
    # the higher-generation branch's crossing edge is dropped, every other edge kept
    assert (3, 0) not in cut.edge_faces
    assert set(cut.edge_faces) == {(0, 0), (1, 0), (1, 1), (2, 0), (2, 1)}
    assert _check_edges_constrained(tree, cut) == 5
    a, b = split_body(body.body, cut, FLAT)
    assert (a.volume() + b.volume()) == pytest.approx(body.body.to_manifold().volume(), rel=1e-6)
    again = build_cutting_mesh(tree, FLAT, body)
    assert again.warnings == cut.warnings and np.array_equal(again.surface.faces, cut.surface.faces)


def test_folding_branch_warns():
    """A branch whose projection runs back over its own previous edge folds onto itself."""
    tree = tree_from_branches([
        (0, -1, [[0, 0, 40], [0, 0, 20]], 4.0),
        (1, 0, [[0, 0, 20], [-20, 0, 10]], 3.0),
        (2, 0, [[0, 0, 20], [20, 0, 10], [10, 8, 15]], 3.0),
    ])
    body, _ = capsule_body(tree, FLAT)
    cut = build_cutting_mesh(tree, FLAT, body)
    assert any("branch 2 folds onto itself" in w for w in cut.warnings)
    assert (2, 1) not in cut.edge_faces and (2, 0) in cut.edge_faces


def test_bad_grid_is_input_error(child_case):
    from moldtools.core.errors import InputError

    tree, body, _ = child_case
    with pytest.raises(InputError, match="grid"):
        build_cutting_mesh(tree, FLAT, body, CuttingMeshParams(grid_mm=0.0))


@pytest.mark.shared_data
def test_lidc_child_size(lidc_case):
    tree, frame, body, cut = lidc_case
    n_edges = len(tree.edges())
    kept = _check_edges_constrained(tree, cut)
    assert kept == len(cut.edge_faces) and kept >= 0.9 * n_edges
    # every edge left out is on a branch a warning says gave way
    for bid, k, *_ in tree.edges():
        if (bid, k) not in cut.edge_faces:
            assert any(f"branch {bid} gives way" in w for w in cut.warnings), (bid, k)
    a, b = split_body(body.body, cut, frame)
    total = body.body.to_manifold().volume()
    assert (a.volume() + b.volume()) == pytest.approx(total, rel=1e-6)
    assert (centroid(a) - centroid(b)) @ frame.normal > 10.0
    # islands are reported by name and volume, and stay small
    for w in split_body(body.body, cut, frame).warnings:
        assert "island" in w or "sliver" in w
    pieces = sorted((m.volume() for m in [*a.to_manifold().decompose(), *b.to_manifold().decompose()]), reverse=True)
    assert pieces[1] > 0.2 * total and sum(pieces[2:]) < 1e-5 * total


def test_a_body_shattered_into_many_islands_is_reported_in_one_readable_line():
    # a tangled cutting mesh can leave a side in dozens of crumbs (84 on one child airway, where
    # meshing each crumb to locate it never ended): the side keeps them all, the warning names
    # the largest few by where their box lies and counts the rest
    import manifold3d as m3d

    from moldtools.core.steps.s05_cutting_mesh import _solid_pieces

    main = m3d.Manifold.cube([20.0, 20.0, 20.0])
    crumbs = [m3d.Manifold.cube([0.5, 0.5, 0.5]).translate([30.0 + 2.0 * (k % 10), 2.0 * (k // 10), 0.0])
              for k in range(84)]
    crumbs[0] = m3d.Manifold.cube([2.0, 1.0, 1.0]).translate([-10.0, 0.0, 0.0])  # the largest island
    warnings: list[str] = []
    side = _solid_pieces(m3d.Manifold.batch_boolean([main, *crumbs], m3d.OpType.Add), "A", warnings)
    assert side.volume() == pytest.approx(8000.0 + 2.0 + 83 * 0.125, rel=1e-9)
    assert len(side.to_manifold().decompose()) == 85
    assert len(warnings) == 1
    line = warnings[0]
    assert line.startswith("part A has 84 island(s) besides its main piece (8000.0 mm3): 2.0 mm3 at (-9.0, 0.5, 0.5)")
    assert line.count(" mm3 at ") == 5 and line.endswith(" and 79 more")
