"""clean_parts: every mold part one connected solid; islands merged, slivers dropped (real
booleans on the capsule-in-a-box case, tests/test_parts_geometry.py)."""

from __future__ import annotations

import manifold3d as m3d
import pytest

from moldtools.core.errors import GeometryError
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.steps.s08_mold_parts import CleanParams, clean_parts, face_contact_mm2
from test_parts_geometry import capsule_case


def _components(mesh: TriMesh) -> int:
    return len(mesh.to_manifold().decompose())


@pytest.fixture(scope="module")
def case():
    return capsule_case()


def test_clean_split_is_left_alone(case):
    out, report = clean_parts(case.parts)
    assert report == []
    assert list(out) == ["A", "B"]
    for name in out:
        assert _components(out[name]) == 1 and out[name].is_watertight()
        assert abs(out[name].volume() - case.parts[name].volume()) < 1e-6


def test_trapped_island_merges_into_the_part_it_touches_most(case):
    # a 4 mm cube of B's material (away from the cavity) wrongly labelled A: an island of A
    # enclosed by B, as the lifted cutting mesh leaves between branches
    cube = m3d.Manifold.cube([4.0, 4.0, 4.0]).translate([8.0, -14.0, 5.0])
    b_solid = case.parts["B"].to_manifold()
    b_holed = b_solid - cube
    a_with_island = m3d.Manifold.batch_boolean([case.parts["A"].to_manifold(), cube], m3d.OpType.Add)
    parts = {"A": TriMesh.from_manifold(a_with_island), "B": TriMesh.from_manifold(b_holed)}
    assert _components(parts["A"]) == 2
    out, report = clean_parts(parts)
    assert len(report) == 1 and "island of 64.000 mm3" in report[0] and "merged into part B" in report[0]
    assert "contact 96.00 mm2" in report[0]  # all six faces of the cube touch B
    assert all(_components(m) == 1 and m.is_watertight() for m in out.values())
    assert abs(out["A"].volume() - case.parts["A"].volume()) < 1e-3
    assert abs(out["B"].volume() - b_solid.volume()) < 1e-3
    total_in = sum(m.volume() for m in parts.values())
    assert abs(sum(m.volume() for m in out.values()) - total_in) < 1e-3


def test_island_goes_to_the_largest_contact():
    # Q's island (a slab) lies on top of P (10 x 10 mm2 shared) and against R (10 x 1 mm2)
    p = m3d.Manifold.cube([10.0, 10.0, 10.0])
    r = m3d.Manifold.cube([10.0, 2.0, 10.0]).translate([0.0, 10.0, 10.0])
    slab = m3d.Manifold.cube([10.0, 10.0, 1.0]).translate([0.0, 0.0, 10.0])
    q = m3d.Manifold.cube([5.0, 5.0, 5.0]).translate([30.0, 0.0, 0.0])
    assert face_contact_mm2(p, slab)[0] == pytest.approx(100.0, abs=1e-6)
    assert face_contact_mm2(r, slab)[0] == pytest.approx(10.0, abs=1e-6)
    assert face_contact_mm2(p, r) == (0.0, None)  # they share only an edge
    parts = {name: TriMesh.from_manifold(s) for name, s in
             (("P", p), ("Q", m3d.Manifold.batch_boolean([q, slab], m3d.OpType.Add)), ("R", r))}
    out, report = clean_parts(parts)
    assert report == ["part Q: island of 100.000 mm3 at (5.0, 5.0, 10.5) merged into part P (contact 100.00 mm2)"]
    assert out["P"].volume() == pytest.approx(1100.0, abs=1e-6)
    assert out["Q"].volume() == pytest.approx(125.0, abs=1e-6)
    assert out["R"].volume() == pytest.approx(200.0, abs=1e-6)


def test_sliver_dropped_and_lone_island_kept(case):
    tiny = m3d.Manifold.cube([0.05, 0.05, 0.05]).translate([40.0, 0.0, 0.0])  # 1.25e-4 mm3
    far = m3d.Manifold.cube([2.0, 2.0, 2.0]).translate([100.0, 0.0, 0.0])  # touches nothing
    a = m3d.Manifold.batch_boolean([case.parts["A"].to_manifold(), tiny, far], m3d.OpType.Add)
    out, report = clean_parts({"A": TriMesh.from_manifold(a), "B": case.parts["B"]})
    assert any("dropped a sliver of 0.000125 mm3" in r for r in report)
    assert any("touches no other part; kept as part A_island1" in r for r in report)
    assert list(out) == ["A", "B", "A_island1"]
    assert out["A_island1"].volume() == pytest.approx(8.0, abs=1e-6)
    assert abs(out["A"].volume() - case.parts["A"].volume()) < 1e-3


def test_part_of_slivers_only_is_dropped(case):
    tiny = TriMesh.from_manifold(m3d.Manifold.cube([0.05, 0.05, 0.05]))
    out, report = clean_parts({"A": case.parts["A"], "X": tiny}, CleanParams(sliver_mm3=1e-3))
    assert list(out) == ["A"]
    assert report == ["part X: dropped a sliver of 0.000125 mm3 at (0.0, 0.0, 0.0)", "part X: only slivers, part dropped"]


def test_open_part_is_a_geometry_error(case):
    mesh = case.parts["A"]
    with pytest.raises(GeometryError, match="part A: not a valid solid"):
        clean_parts({"A": TriMesh(mesh.vertices, mesh.faces[:-1])})


def test_a_mold_island_the_cast_encloses_is_filled_and_reported():
    """A cast shaped as a thick spherical shell encloses a ball of mold (r 6 mm) that no pull
    can take out: the silicone gets it, the cast grows by exactly its volume, and the change
    is reported once, with its volume, thickness (2V/A: 2r/3 for a ball) and place."""
    import numpy as np

    from moldtools.core.params import WallParams
    from moldtools.core.steps.s02_main_plane import MainFrame
    from moldtools.core.steps.s03_tbt_part import TBTParams, TBTResult
    from moldtools.core.steps.s04_main_body import BodyResult
    from moldtools.core.steps.s08_mold_parts import fill_enclosed_islands

    box = m3d.Manifold.cube((40.0, 40.0, 40.0), center=True)
    outer, inner = m3d.Manifold.sphere(10.0, 96), m3d.Manifold.sphere(6.0, 96)
    shell, lumen = outer - inner, m3d.Manifold.sphere(1.0, 32).translate((8.0, 0.0, 0.0))  # a lumen in the wall
    mesh = TriMesh.from_manifold
    tbt = TBTResult(mesh(lumen), mesh(shell), mesh(shell), mesh(shell), mesh(lumen), mesh(shell - lumen),
                    np.zeros(3), np.array([0.0, 0.0, 1.0]), 1.0, 0.0, 0.0, TBTParams(), WallParams())
    body = BodyResult(mesh(box), mesh(m3d.Manifold.cube((1.0, 1.0, 1.0))), mesh(box - shell),
                      np.full(3, -20.0), np.full(3, 20.0))
    frame = MainFrame(np.zeros(3), np.array([0.0, 1.0, 0.0]), np.eye(3), np.eye(3))
    parts = {"A": mesh(box - outer), "A_island1": mesh(inner)}
    kept, cast, notes = fill_enclosed_islands(parts, tbt, body, frame)
    assert list(kept) == ["A"]
    ball = inner.volume()
    assert cast.part.volume() == pytest.approx(tbt.part.volume() + ball, rel=1e-6)
    assert cast.gross.volume() == pytest.approx(tbt.gross.volume() + ball, rel=1e-6)
    assert cast.part.is_watertight() and len(cast.part.to_manifold().decompose()) == 1
    [change] = cast.cast_changes
    assert change["island"] == "A_island1" and change["volume_mm3"] == pytest.approx(ball, abs=1e-3)
    assert change["thickness_mm"] == pytest.approx(2 * 6.0 / 3, rel=2e-3)
    assert np.allclose(change["location_mm"], 0.0, atol=0.05)
    assert len(notes) == 1 and "A_island1" in notes[0] and "4.00 mm thick" in notes[0]
    # an island touching the box is not enclosed: left as a part
    side = {"A": mesh(box - outer), "A_island1": mesh(m3d.Manifold.cube((2.0, 2.0, 40.0), center=True).translate((15.0, 15.0, 0.0)))}
    assert fill_enclosed_islands(side, tbt, body, frame)[0] == side


def test_a_plane_parts_the_mold_until_the_parts_on_its_sides_are_merged():
    """`parts_meet_on`: which planes still part two parts (the workbench draws the others faint)."""
    import manifold3d as m3d
    import numpy as np

    from moldtools.core.steps.s07_cutting_planes import PlaneRecord
    from moldtools.core.steps.s13_merge import parts_meet_on

    def box(lo, hi):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        return m3d.Manifold.cube(tuple(hi - lo)).translate(tuple(lo))

    left, low, high = box((0, 0, 0), (10, 10, 10)), box((10, 0, 0), (20, 10, 5)), box((10, 0, 5), (20, 10, 10))
    x10 = PlaneRecord(np.array([10.0, 0, 0]), np.array([1.0, 0, 0]), "A")
    z5 = PlaneRecord(np.array([15.0, 0, 5]), np.array([0, 0, 1.0]), "A")
    x50 = PlaneRecord(np.array([50.0, 0, 0]), np.array([1.0, 0, 0]), "A")  # cuts nothing
    z5_beside = PlaneRecord(np.array([5.0, 0, 5]), np.array([0, 0, 1.0]), "A")  # z = 5 too, where one part lies
    planes = [x10, z5, x50]
    three = {n: TriMesh.from_manifold(s) for n, s in (("L", left), ("R1", low), ("R2", high))}
    assert parts_meet_on(three, planes) == [True, True, False]
    # R1 and R2 merged: z = 5 parts nothing now (the left part lies across it without a face on it)
    two = {"L": three["L"], "R": TriMesh.from_manifold(low + high)}
    assert parts_meet_on(two, planes + [z5_beside]) == [True, False, False, False]
    # all one part: no plane parts it
    assert parts_meet_on({"M": TriMesh.from_manifold(left + low + high)}, planes) == [False, False, False]
