"""The removal order: rigid parts get pulls that slide along the faces they share with what is
still in place, are moved past it, and come off round by round; what cannot is named as locked.
Real manifold3d solids; the parts here touch no cast (their lumen is far away)."""

from __future__ import annotations

import manifold3d as m3d
import numpy as np
import pytest

from moldtools.core.design_params import DesignParams
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.steps.s09_pull import PartCone, PullResult, cone_direction
from moldtools.core.steps.s11_checks import LumenDistance, check_demold
from moldtools.core.steps.s13_assembly import AssemblyParams
from moldtools.core.steps.s13_disassembly import plan_disassembly

X, Z = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
PARAMS = DesignParams()
LUMEN = LumenDistance(TriMesh.from_manifold(m3d.Manifold.cube((2.0, 2.0, 2.0)).translate((500.0, 500.0, 500.0))))


def _box(lo, hi) -> m3d.Manifold:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return m3d.Manifold.cube(tuple(hi - lo)).translate(tuple(lo))


def _plan(solids: dict[str, m3d.Manifold], pulls: dict[str, np.ndarray], plate: m3d.Manifold):
    parts = {n: TriMesh.from_manifold(s) for n, s in solids.items()}
    empty = np.zeros((0, 3))
    cones = {n: PartCone(n, pulls[n], empty, empty, np.zeros(0)) for n in parts}
    refined = {n: cone_direction(empty, empty, np.zeros(0), pulls[n], n) for n in parts}
    demolds = {n: check_demold(n, parts[n], pulls[n], LUMEN, PARAMS.checks, PARAMS.wall) for n in parts}
    return plan_disassembly(parts, cones, refined, demolds, TriMesh.from_manifold(plate), LUMEN, PARAMS)


FAR_PLATE = _box((100, 100, 100), (110, 110, 105))


def test_parts_pulled_apart_keep_their_pulls_and_come_off_at_once():
    report, removed = _plan({"A": _box((0, 0, 0), (10, 10, 10)), "B": _box((10, 0, 0), (20, 10, 10))},
                            {"A": -X, "B": X}, FAR_PLATE)
    assert report.passed and report.order == ["A", "B"] and report.blocking == []
    assert {n: r.round for n, r in removed.items()} == {"A": 1, "B": 1}
    assert np.allclose(removed["A"].pull.direction, -X) and np.allclose(removed["B"].pull.direction, X)


def test_a_pull_into_a_neighbour_is_turned_to_slide_off_it():
    a, b = _box((0, 0, 0), (10, 10, 10)), _box((10, 0, 0), (20, 10, 10))
    report, removed = _plan({"A": a, "B": b}, {"A": X, "B": X}, FAR_PLATE)
    assert report.passed and sorted(report.order) == ["A", "B"]
    d = removed["A"].pull.direction
    assert d @ X <= 1e-9  # it no longer presses on B's face
    for t in (0.25, 1.0, 5.0):  # and moved along it, it never shares volume with B
        assert (a.translate(tuple(t * d)) ^ b).volume() < 1e-9


def test_a_part_in_its_neighbours_pocket_comes_off_after_it():
    # B: a block with a pocket open at the top; A fills the pocket; the plate lies on both
    block = _box((0, 0, 0), (30, 30, 10))
    pocket = _box((10, 10, 5), (20, 20, 10))
    plate = _box((5, 5, 10), (25, 25, 12))
    report, removed = _plan({"A": pocket, "B": block - pocket}, {"A": Z, "B": Z}, plate)
    assert report.passed and report.order == ["B", "A"]
    assert removed["B"].round == 1 and removed["A"].round == 2
    assert removed["B"].pull.direction @ Z < -0.99  # away from the plate, out from under A
    assert removed["A"].pull.direction @ Z <= 1e-9  # then A, still under the plate, slides off
    # the answer the other way round would be wrong: A alone cannot leave B's pocket
    assert all(b.part != "B" or b.by != "A" for b in report.blocking)


def test_parts_held_between_plates_are_locked_and_named():
    block = _box((0, 0, 0), (30, 30, 10))
    pocket = _box((10, 10, 5), (20, 20, 10))
    plates = _box((-5, -5, 10), (35, 35, 12)) + _box((-5, -5, -2), (35, 35, 0))  # above and below
    report, removed = _plan({"A": pocket, "B": block - pocket}, {"A": Z, "B": Z}, plates)
    assert not report.passed and report.order == [] and report.locked == ["A", "B"] and removed == {}
    assert len(report.warnings) == 2
    assert "part A cannot be taken off" in report.warnings[0] and "B" in report.warnings[0].split(":")[-1]


def test_a_rigid_row_is_a_hard_limit_of_the_pull_lp():
    # a free part pressed from +X and -X may only move across X
    rigid = np.array([X, -X])
    empty = np.zeros((0, 3))
    res = cone_direction(empty, empty, np.zeros(0), X + Z, "P", rigid=rigid)
    assert res.feasible and abs(res.direction @ X) < 1e-7
    boxed = cone_direction(empty, empty, np.zeros(0), X, "P", rigid=np.vstack([rigid, Z, -Z, [0, 1, 0], [0, -1, 0]]))
    assert not boxed.feasible and boxed.direction is None and isinstance(boxed, PullResult)


def test_nonsense_parameters_are_refused():
    from moldtools.core.errors import InputError

    with pytest.raises(InputError):
        AssemblyParams(overlap_mm3=-1.0).validate()


def test_a_shared_layer_thinner_than_the_printer_makes_does_not_block():
    from moldtools.core.steps.s13_assembly import first_block, sampled_travels, solid_box

    def ridged(height: float):
        # B has a ridge `height` mm into A's side, A the matching notch
        bump = _box((10.0 - height, 4.0, 0.0), (10.0, 6.0, 10.0))
        return _box((0, 0, 0), (10, 10, 10)) - bump, _box((10, 0, 0), (20, 10, 10)) + bump

    y = np.array([0.0, 1.0, 0.0])  # A slides along +Y past the ridge
    travels = sampled_travels(0.25, 10.0)
    a, b = ridged(0.05)
    assert first_block(a, y, solid_box(a), b, solid_box(b), travels, AssemblyParams()) is None
    # a layer as thin is seen when asked to
    assert first_block(a, y, solid_box(a), b, solid_box(b), travels, AssemblyParams(interference_mm=0.01)) is not None
    # the same ridge 1 mm high is a wall A runs into at once
    a, b = ridged(1.0)
    hit = first_block(a, y, solid_box(a), b, solid_box(b), travels, AssemblyParams())
    assert hit is not None and hit[0] == 0.25 and hit[1] == pytest.approx(0.25 * 1.0 * 10.0, rel=1e-6)


def test_a_contact_smaller_than_a_printed_road_is_no_row():
    from moldtools.core.geometry.distance import MeshDistance
    from moldtools.core.steps.s13_assembly import contact_normals

    def rows(side: float, **kw):  # two rods end to end, sharing a side x side face
        a = TriMesh.from_manifold(_box((0, 0, 0), (10, side, side)))
        return contact_normals(a, MeshDistance(TriMesh.from_manifold(_box((10, 0, 0), (20, side, side)))), **kw)

    assert len(rows(0.3)) == 0  # 0.09 mm2: under the 0.25 mm2 of a road squared
    held = rows(1.0)  # 1 mm2: a face that holds the rod
    assert held.shape == (1, 3) and np.allclose(held[0], X)
    assert rows(0.3, min_area_mm2=0.0).shape == (1, 3)
