"""Self-checks on real booleans: volumes, walls, demolding (capsule-in-a-box cases)."""

from __future__ import annotations

import math

import manifold3d as m3d
import numpy as np
import pytest

from moldtools.core.checks import ChecksParams, LumenDistance, check_demold, check_volumes, check_walls
from moldtools.core.mesh import TriMesh
from test_parts_geometry import R_LUMEN, WALL, capsule_case, wrap_split


@pytest.fixture(scope="module")
def mid():
    case = capsule_case()
    return case, LumenDistance(case.lumen)


def test_volumes_of_a_clean_split_pass(mid):
    case, _ = mid
    res = check_volumes(case.parts, case.box, case.gross_m)
    assert res.passed
    # float32 vertices of the TriMesh round trip leave ~1e-4 mm3 slivers between solids
    assert res.rel_error < 1e-8 and res.gap_mm3 < 1e-8 * res.envelope_mm3 and res.overlaps == []
    assert max(res.overlap_mm3, res.outside_mm3) < 1e-8 * res.envelope_mm3
    assert res.cavity_mm3 == pytest.approx(case.gross.volume(), rel=1e-6)
    assert res.parts_mm3 + res.cavity_mm3 == pytest.approx(case.box.volume(), rel=1e-9)


def test_volumes_catch_overlap_gap_and_outside(mid):
    case, _ = mid
    slab = m3d.Manifold.cube([10.0, 2.0, 10.0]).translate([8.0, -1.0, 5.0])  # 1 mm into B
    grown = TriMesh.from_manifold(case.parts["A"].to_manifold() + slab)
    res = check_volumes({"A": grown, "B": case.parts["B"]}, case.box, case.gross_m)
    assert not res.passed
    assert res.overlap_mm3 == pytest.approx(100.0, rel=1e-6)
    assert res.overlaps == [{"parts": ["A", "B"], "volume_mm3": pytest.approx(100.0, rel=1e-6)}]
    res = check_volumes({"A": case.parts["A"]}, case.box, case.gross_m)
    assert not res.passed and res.gap_mm3 == pytest.approx(case.parts["B"].volume(), rel=1e-6)
    # a part sticking out of the box
    out = TriMesh.from_manifold(case.parts["A"].to_manifold() + m3d.Manifold.cube([5.0, 5.0, 5.0]).translate([17.0, 5.0, 0.0]))
    res = check_volumes({"A": out, "B": case.parts["B"]}, case.box, case.gross_m)
    assert not res.passed and res.outside_mm3 == pytest.approx(4 * 25.0, rel=1e-6)


def test_walls_pass_at_the_wall_and_catch_a_thin_one(mid):
    case, lumen = mid
    for name in ("A", "B"):
        res = check_walls(name, case.parts[name], lumen)
        assert res.passed and res.min_distance_mm == pytest.approx(WALL, abs=2e-3)
        assert np.linalg.norm(np.subtract(res.location, res.lumen_point)) == pytest.approx(res.min_distance_mm, abs=1e-3)
    thin = capsule_case(gross_radius=R_LUMEN + 1.5)
    res = check_walls("A", thin.parts["A"], lumen)
    assert not res.passed and res.min_distance_mm == pytest.approx(1.5, abs=2e-3)
    # a part that intrudes into the cavity (bored to r = 5 only) is caught here too
    bored = TriMesh.from_manifold(case.box - m3d.Manifold.cylinder(60.0, 5.0, 5.0, 128, center=True))
    res = check_walls("T", bored, lumen)
    assert not res.passed and res.min_distance_mm == pytest.approx(1.0, abs=2e-3)


def test_mid_split_demolds_along_the_normal(mid):
    case, lumen = mid
    res = check_demold("A", case.parts["A"], np.array([0.0, 1.0, 0.0]), lumen)
    assert res.passed and res.message == ""
    # the closest approach is the wall itself, at the start
    assert res.min_clearance_mm == pytest.approx(WALL, abs=2e-3) and res.at_step_mm == 0.0
    # A's lowest point (the split plane) must rise past the lumen's top
    assert res.n_rays > 0 and res.pull_length_mm > R_LUMEN


def test_wrap_within_eq1_demolds_with_the_lip_clearance():
    case = capsule_case(wrap_split(30.0))
    lumen = LumenDistance(case.lumen)
    res = check_demold("A", case.parts["A"], np.array([0.0, 1.0, 0.0]), lumen)
    # the lip (radius 6 cos 30 from the axis) slides past the lumen (radius 4)
    expected = (R_LUMEN + WALL) * math.cos(math.radians(30.0)) - R_LUMEN
    assert res.passed
    assert res.min_clearance_mm == pytest.approx(expected, abs=0.03)
    assert res.at_step_mm == pytest.approx(3.0, abs=0.3)  # the lip crosses the equator


def test_wrap_beyond_eq1_fails_with_where():
    y0 = wrap_split(45.0)
    case = capsule_case(y0)
    lumen = LumenDistance(case.lumen)
    params = ChecksParams()
    res = check_demold("A", case.parts["A"], np.array([0.0, 1.0, 0.0]), lumen, params)
    assert not res.passed
    assert res.min_clearance_mm < params.compression_mm - params.demold_tol_mm
    assert abs(res.location[1] - y0) < 0.3  # a lip point
    assert 0.0 < res.at_step_mm < abs(y0)
    assert "does not come off" in res.message and "limit 0.8 mm" in res.message
    # the part below comes off
    low = check_demold("B", case.parts["B"], np.array([0.0, -1.0, 0.0]), lumen, params)
    assert low.passed


def test_sideways_pull_of_a_blind_tube_fails():
    # along the tube's axis the blind cap is in the way
    case = capsule_case()
    lumen = LumenDistance(case.lumen)
    res = check_demold("A", case.parts["A"], np.array([0.0, 0.0, 1.0]), lumen)
    assert not res.passed and res.location[2] < 0  # the far cap's wall hits the near cap
