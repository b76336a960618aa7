"""Selective, ordered cutting planes (paper 3.3.1, 4.4, Figs 8 and 13)."""

from __future__ import annotations

import numpy as np
import pytest

from moldtools.core.steps.s06_criticality import CriticalEdge
from moldtools.core.errors import InputError
from moldtools.core.steps.s07_cutting_planes import (PlaneRecord, apply_cuts, plan_cuts, plane_for_edge, split_solid,
                                                     user_plane)
from moldtools.core.geometry.mesh import TriMesh
from tests.test_cutting_cases import frame_from_axes

FLAT = frame_from_axes([0, 0, 0], [0, 1, 0], [0, 0, 1])  # main plane = xz, normal +y


def _box(lo, hi) -> TriMesh:
    import manifold3d as m3d

    size = np.subtract(hi, lo)
    return TriMesh.from_manifold(m3d.Manifold.cube(tuple(size)).translate(tuple(lo)))


def _parts() -> dict[str, TriMesh]:
    """A block split by the plane y = 0: A above, B below (x, z in [-30, 30])."""
    return {"A": _box([-30, 0, -30], [30, 20, 30]), "B": _box([-30, -20, -30], [30, 0, 30])}


def _edge(branch: int, xz0, xz1, cut: str = "B", y: float = 0.5) -> CriticalEdge:
    """A critical edge lying just on the far side of the split from `cut` (the cast is between)."""
    y = y if cut == "B" else -y
    return CriticalEdge(branch, 0, 60.0, 100.0, cut, np.array([xz0[0], y, xz0[1]], float), np.array([xz1[0], y, xz1[1]], float))


def _fig8_edges() -> list[CriticalEdge]:
    """Three criticalities in B on three lines (z = 0, x = 0, x + z = 10) that cross each other
    inside the block; no line crosses another's edge."""
    return [_edge(1, (-25, 0), (-20, 0)), _edge(2, (0, 20), (0, 25)), _edge(3, (25, -15), (20, -10))]


def _volume(parts: dict[str, TriMesh]) -> float:
    return sum(p.volume() for p in parts.values())


def test_plane_contains_edge_and_main_normal():
    e = _edge(7, (1, 2), (4, 6))
    plane = plane_for_edge(e, FLAT.normal)
    assert abs(plane.normal @ FLAT.normal) < 1e-12 and np.linalg.norm(plane.normal) == pytest.approx(1.0)
    assert np.allclose(plane.signed_distance(np.vstack([e.p0, e.p1, e.p0 + FLAT.normal])), 0.0, atol=1e-12)
    assert np.allclose(plane.into_part, -FLAT.normal)


def _cut(parts, planes):
    """apply_cuts with its records in their report (JSON) form."""
    out, records = apply_cuts(parts, planes)
    return out, [r.to_dict() for r in records]


def test_fig8_selective_cuts_give_four_parts():
    parts0 = _parts()
    planes = plan_cuts(_fig8_edges(), FLAT)
    assert [p.edge.branch for p in planes] == [1, 2, 3] and all(p.warning is None for p in planes)
    parts, records = _cut(parts0, planes)
    b_parts = sorted(k for k in parts if k.startswith("B"))
    assert b_parts == ["B1", "B2", "B3", "B4"] and "A" in parts and len(parts) == 5
    splits = [r["splits"] for r in records]
    assert splits[0] == {"from": "B", "into": ["B1", "B2"]}
    # the second and third planes each cut one of the two halves, not all of B
    assert {splits[1]["from"], splits[2]["from"]} == {"B1", "B2"}
    assert splits[1]["into"] == [splits[1]["from"], "B3"] and splits[2]["into"] == [splits[2]["from"], "B4"]
    assert _volume(parts) == pytest.approx(_volume(parts0), rel=1e-9)
    for k, p in parts.items():
        assert p.is_watertight() and len(p.to_manifold().decompose()) == 1, k
    # A is never touched: only the part holding each edge is cut
    assert np.array_equal(parts["A"].vertices, parts0["A"].vertices)
    # each edge's own sub-part lies directly below it, split by its plane
    for rec, edge in zip(records, _fig8_edges()):
        assert np.allclose(rec["origin"], 0.5 * (edge.p0 + edge.p1))


def test_fig8_whole_part_cuts_would_give_seven():
    """The paper's counter-example: every plane applied to all of B gives 7 sub-parts."""
    pieces = [_parts()["B"]]
    for plane in plan_cuts(_fig8_edges(), FLAT):
        nxt = []
        for piece in pieces:
            pos, neg = piece.to_manifold().split_by_plane(tuple(plane.normal), float(plane.origin @ plane.normal))
            nxt += [TriMesh.from_manifold(m) for m in (pos, neg) if m.volume() > 1e-9]
        pieces = nxt
    assert len(pieces) == 7


def _part_at(parts: dict[str, TriMesh], p) -> str:
    """The part holding point p (the parts here are axis-aligned boxes)."""
    inside = [k for k, m in parts.items() if np.all(m.bbox()[0] < p) and np.all(p < m.bbox()[1])]
    assert len(inside) == 1, (p, inside)
    return inside[0]


def _d_fully_cut(parts: dict[str, TriMesh]) -> bool:
    """Material just left and right of D (x = 5) is in different parts all along D."""
    return all(_part_at(parts, [4.9, -1, z]) != _part_at(parts, [5.1, -1, z]) for z in (-2.0, 2.0))


def test_fig13_edge_crossed_by_a_plane_goes_first():
    """C's plane (z = 0) crosses D (x = 5, z from -3 to 3); D's plane misses C: D is cut first,
    so D's plane separates the whole of D; in the other order half of D stays uncut."""
    c = _edge(1, (-25, 0), (-20, 0))
    d = _edge(2, (5, -3), (5, 3))
    planes = plan_cuts([c, d], FLAT)
    assert [p.edge.branch for p in planes] == [2, 1]
    parts, records = _cut(_parts(), planes)
    assert sorted(parts) == ["A", "B1", "B2", "B3"] and _d_fully_cut(parts)
    wrong, _ = apply_cuts(_parts(), [plane_for_edge(c, FLAT.normal), plane_for_edge(d, FLAT.normal)])
    assert len(wrong) == 4 and not _d_fully_cut(wrong)


def test_cycle_is_broken_deterministically_with_a_warning():
    c = _edge(1, (-3, 0), (3, 0))
    d = _edge(2, (0.5, -3), (0.5, 3))
    planes = plan_cuts([c, d], FLAT)
    assert [p.edge.branch for p in planes] == [1, 2]
    assert planes[0].warning and "branch 2 edge 0" in planes[0].warning and planes[1].warning is None
    again = plan_cuts([c, d], FLAT)
    assert [p.warning for p in again] == [p.warning for p in planes]


def test_sides_are_independent():
    """A plane for an A-side edge cuts only A, and does not wait for B's edges."""
    a_edge = _edge(4, (-10, -20), (-10, 20), cut="A")
    b_edge = _edge(5, (-15, 5), (-5, 5))  # crossed by the A plane (x = -10), but B is another part
    planes = plan_cuts([a_edge, b_edge], FLAT)
    assert [p.edge.branch for p in planes] == [4, 5] and all(p.warning is None for p in planes)
    parts, records = _cut(_parts(), planes)
    assert sorted(parts) == ["A1", "A2", "B1", "B2"]
    assert np.allclose(planes[0].into_part, FLAT.normal)


def _chain(branch: int, xz: list, cut: str = "B", radius: float = 2.0) -> list[CriticalEdge]:
    return [CriticalEdge(branch, k, 60.0, 100.0, cut, np.array([a[0], 0.5, a[1]], float), np.array([b[0], 0.5, b[1]], float), radius)
            for k, (a, b) in enumerate(zip(xz[:-1], xz[1:]))]


def test_straight_run_shares_one_plane_and_a_bend_does_not():
    straight = _chain(3, [(-20, 5), (-10, 5.3), (0, 5.1), (10, 5.4)])  # within 0.5 x 2 mm of the chord
    planes = plan_cuts(straight, FLAT)
    assert len(planes) == 1 and planes[0].covers == [(3, 0), (3, 1), (3, 2)]
    assert np.abs(planes[0].signed_distance(np.vstack([e.p0 for e in straight] + [straight[-1].p1]))).max() <= 1.0
    parts, records = _cut(_parts(), planes)
    assert sorted(parts) == ["A", "B1", "B2"] and records[0]["covers"] == [[3, 0], [3, 1], [3, 2]]
    bent = _chain(4, [(-20, 5), (-10, 5), (-10, 15), (-10, 25)])  # a right angle after the first edge
    planes = plan_cuts(bent, FLAT)
    assert [p.covers for p in planes] == [[(4, 0)], [(4, 1), (4, 2)]]
    parts, records = _cut(_parts(), planes)
    assert len(parts) == 4 and all(r["splits"] for r in records)


def test_names_count_per_side():
    """B cut three times, then A twice: A's sub-parts are A1..A3 whatever B's numbers are."""
    edges = _fig8_edges() + [_edge(8, (-10, -20), (-10, -25), cut="A"), _edge(9, (20, 20), (25, 20), cut="A")]
    parts, records = _cut(_parts(), plan_cuts(edges, FLAT))
    assert sorted(parts) == ["A1", "A2", "A3", "B1", "B2", "B3", "B4"]
    assert all(p.is_watertight() for p in parts.values())


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sample", pytest.param("lidc", marks=pytest.mark.shared_data), "sample-tbt"])
def test_whole_chain_on_real_trees(name):
    """Sample and LIDC0066 x 0.6 (capsule bodies), and the sample with the real TBT body:
    split, theta, planned cuts; every part a solid, volume kept."""
    from moldtools.core.steps.s06_criticality import find_critical_edges
    from moldtools.core.steps.s05_cutting_mesh import build_cutting_mesh, split_body
    from tests.test_cutting_cases import real_setup

    tree, frame, body = real_setup(name)
    cut = build_cutting_mesh(tree, frame, body)
    a, b = split_body(body.body, cut, frame)
    critical = find_critical_edges(cut, tree, frame)
    planes = plan_cuts(critical, frame)
    covered = sorted(c for p in planes for c in p.covers)
    assert covered == sorted((c.branch, c.edge) for c in critical)
    parts, records = _cut({"A": a, "B": b}, planes)
    applied = [r for r in records if r["splits"]]
    assert len(parts) == 2 + len(applied) and len(applied) >= len(planes) - 2
    assert all(p.is_watertight() for p in parts.values())
    total = body.body.to_manifold().volume()
    assert sum(p.volume() for p in parts.values()) == pytest.approx(total, rel=1e-6)
    # a plane cuts only parts of its own side
    for r in applied:
        assert r["splits"]["from"][0] == r["edge"]["cut"] and all(n[0] == r["edge"]["cut"] for n in r["splits"]["into"])


def test_plane_cut_stays_local_on_a_non_convex_part():
    """B is a U in the main plane (base z < -5, pillars at both ends up to z = 15). The plane
    of an edge over the left pillar (z = 5) also slices the right pillar; that stray top goes
    back to the other half, so each side is one solid and the right pillar stays whole."""
    u = TriMesh.from_manifold(
        _box([-30, -20, -15], [30, 0, -5]).to_manifold() + _box([-30, -20, -5], [-20, 0, 15]).to_manifold()
        + _box([20, -20, -5], [30, 0, 15]).to_manifold())
    parts0 = {"A": _box([-30, 0, -15], [30, 20, 15]), "B": u}
    parts, records = _cut(parts0, plan_cuts([_edge(1, (-28, 5), (-22, 5))], FLAT))
    assert records[0]["splits"] == {"from": "B", "into": ["B1", "B2"]}
    assert records[0]["pieces"] == [1, 1] and records[0]["strays_given_back"] == 1
    small, big = sorted((parts["B1"], parts["B2"]), key=lambda m: m.volume())
    assert small.volume() == pytest.approx(10 * 20 * 10, rel=1e-9)  # the left pillar's top only
    assert small.bbox()[1][0] == pytest.approx(-20.0)
    assert big.volume() + small.volume() == pytest.approx(u.volume(), rel=1e-9)
    assert len(big.to_manifold().decompose()) == 1


def test_split_solid_is_the_cut_apply_cuts_makes():
    """split_solid (the drag preview's cut) halves a part as apply_cuts does: the same two
    volumes, positive side first, the volume kept; None for a plane that misses the part."""
    parts = _parts()
    rec = PlaneRecord([10.0, -10.0, 0.0], [1.0, 0.0, 0.0], "B", "user", "B", into_part=[0.0, -1.0, 0.0])
    halves, pieces, given = split_solid(parts["B"].to_manifold(), rec)
    assert pieces == (1, 1) and given == 0
    assert halves[0].volume() == pytest.approx(20 * 20 * 60, rel=1e-9)  # x > 10
    assert halves[1].volume() == pytest.approx(40 * 20 * 60, rel=1e-9)  # x < 10
    assert TriMesh.from_manifold(halves[0]).bbox()[0][0] == pytest.approx(10.0)
    cut, _ = apply_cuts(parts, [rec])
    assert sorted(m.volume() for n, m in cut.items() if n.startswith("B")) == pytest.approx(
        sorted(h.volume() for h in halves), rel=1e-9)
    far = PlaneRecord([50.0, -10.0, 0.0], [1.0, 0.0, 0.0], "B", "user", "B")
    assert split_solid(parts["B"].to_manifold(), far) is None


def test_user_plane_across_the_centerline_splits_the_part_of_its_side():
    """A user plane at a centerline point: normal along the tangent, the part it splits the
    first of its side met from the point along the main normal (- for B), laid into the
    plane; refused where the centerline runs along the main normal or no part lies there."""
    # B cut in two along z: B1 (z < 0) and B2 (z > 0); the centerline runs along x at y = 0.5
    parts = {"A": _box([-30, 0, -30], [30, 20, 30]), "B1": _box([-30, -20, -30], [30, 0, 0]),
             "B2": _box([-30, -20, 0], [30, 0, 30]), "B_rim": _box([-40, -20, -40], [-30, 0, 40])}
    rec = user_plane(np.array([5.0, 0.5, 10.0]), np.array([2.0, 0.0, 0.0]), parts, FLAT.normal, "B")
    assert rec.source == "user" and rec.side == "B" and rec.splits == "B2"
    assert np.allclose(rec.normal, [1, 0, 0]) and np.allclose(rec.into_part, [0, -1, 0])
    assert user_plane(np.array([5.0, 0.5, -10.0]), np.array([1.0, 0.0, 0.0]), parts, FLAT.normal, "B").splits == "B1"
    assert user_plane(np.array([5.0, -0.5, 10.0]), np.array([1.0, 0.0, 0.0]), parts, FLAT.normal, "A").splits == "A"
    # tilted 30 deg out of the main plane: into the part is the main normal laid into the plane
    t = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6), 0.0])
    tilted = user_plane(np.array([5.0, 0.5, 10.0]), t, parts, FLAT.normal, "B")
    assert tilted.into_part @ t == pytest.approx(0.0, abs=1e-12) and tilted.into_part[1] < 0
    with pytest.raises(InputError):  # along the main normal
        user_plane(np.array([5.0, 0.5, 10.0]), np.array([0.0, 1.0, 0.0]), parts, FLAT.normal, "B")
    with pytest.raises(InputError):  # outside the mold: no part of B below the point
        user_plane(np.array([100.0, 0.5, 10.0]), np.array([1.0, 0.0, 0.0]), parts, FLAT.normal, "B")
