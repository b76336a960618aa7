"""Self-checks on real booleans: volumes, walls, demolding (capsule-in-a-box cases)."""

from __future__ import annotations

import math

import manifold3d as m3d
import numpy as np
import pytest

from scipy.spatial import cKDTree

from moldtools.core.params import WallParams
from moldtools.core.steps.s11_checks import (ChecksParams, LumenDistance, _ray_ends, check_demold, check_volumes, check_walls,
                                   surface_samples)
from moldtools.core.geometry.distance import across_frame
from moldtools.core.geometry.mesh import TriMesh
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
    assert res.min_clearance_mm < WallParams().squeezed_wall_mm - params.demold_tol_mm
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


def test_strip_samples_cover_every_face_within_spacing():
    """Every point of a face lies within spacing / sqrt(3) of a sample (the corners and the
    strip points): the strip triangles have edges <= spacing. Fat, sliver and needle faces."""
    rng = np.random.default_rng(11)
    spacing = 0.5
    tri = [rng.uniform(-10, 10, (3, 3)) for _ in range(30)]
    tri += [np.array([[0, 0, 0], [30.0, 0, 0], [30.0, 0.1, 0]]), np.array([[0, 0, 0], [30.0, 0.05, 0], [0.0, 0.1, 0]]),
            np.array([[0, 0, 0], [8.0, 0, 0], [4.0, 0.4, 3.0]])]
    for t in tri:
        mesh = TriMesh(t, [[0, 1, 2]])
        corners, inner = surface_samples(mesh, spacing)
        samples = np.vstack([corners, inner])
        u = rng.uniform(size=(4000, 2))
        u = np.where(u.sum(axis=1, keepdims=True) > 1, 1 - u, u)
        pts = t[0] + u[:, :1] * (t[1] - t[0]) + u[:, 1:] * (t[2] - t[0])
        gap = cKDTree(samples).query(pts)[0].max()
        assert gap <= spacing / math.sqrt(3.0) + 1e-9
        # the samples lie on the face
        n = np.cross(t[1] - t[0], t[2] - t[0])
        assert np.abs((samples - t[0]) @ n).max() <= 1e-9 * np.linalg.norm(n) * 30


def _slab_over_ball(gap: float):
    """A ball of radius 4 (the lumen) and a 60 x 60 x 4 mm slab `gap` above it: the slab's
    bottom is two triangles whose corners are ~39 mm from the ball."""
    ball = TriMesh.from_manifold(m3d.Manifold.sphere(4.0, 256))
    slab = TriMesh.from_manifold(m3d.Manifold.cube([60.0, 60.0, 4.0], center=True).translate([0, 0, 4.0 + gap + 2.0]))
    return LumenDistance(ball), slab


def test_walls_catch_a_point_inside_a_long_face():
    lumen, slab = _slab_over_ball(1.5)
    assert lumen.distance.query(slab.vertices)[0].min() > 35.0  # corners alone would miss it
    res = check_walls("S", slab, lumen)
    assert not res.passed
    # the ball's facets lie within r (1 - cos(pi / 256)) inside the sphere; the strip
    # triangles (<= 0.5 mm) may miss the apex by about h^2 / (8 R)
    assert 1.5 - 1e-3 <= res.min_distance_mm <= 1.5 + 0.5**2 / (8 * 1.5) + 1e-3
    assert np.linalg.norm(np.subtract(res.location, [0.0, 0.0, 5.5])) < 0.5


def test_demolding_catches_a_long_face_sliding_over_the_cast():
    lumen, slab = _slab_over_ball(1.0)
    # pulled sideways the bottom slides 1.0 mm over the ball: passes, exactly at 1.0
    res = check_demold("S", slab, np.array([1.0, 0.0, 0.0]), lumen)
    assert res.passed and res.min_clearance_mm == pytest.approx(1.0, abs=2e-3)
    assert abs(res.location[1]) < 0.5 and res.location[2] == pytest.approx(5.0)
    # 0.6 mm over it: the points above the ball are within the limit from the start
    lumen, slab = _slab_over_ball(0.6)
    res = check_demold("S", slab, np.array([1.0, 0.0, 0.0]), lumen)
    assert not res.passed and res.at_step_mm == 0.0 and 0.6 - 1e-3 <= res.min_clearance_mm < 0.75
    assert res.location[2] == pytest.approx(4.6) and np.hypot(res.location[0], res.location[1]) < 2.0


def test_reported_failure_is_that_of_tracing_every_ray():
    """The pruned search reports what sphere tracing every sampled point reports."""
    case = capsule_case(wrap_split(45.0))
    lumen = LumenDistance(case.lumen)
    params = ChecksParams()
    d = np.array([0.0, 1.0, 0.0])
    res = check_demold("A", case.parts["A"], d, lumen, params)
    limit = WallParams().squeezed_wall_mm - params.demold_tol_mm
    x = np.vstack(surface_samples(case.parts["A"], params.sample_mm))
    reach = limit + params.report_band_mm + lumen.sample_cover_mm
    s_end = _ray_ends(lumen.samples, x, across_frame(d), reach)
    x, s_end = x[s_end > 0], s_end[s_end > 0]
    # every ray traced (as the check did before it pruned): its first step below the limit
    s, first_s, first_c = np.zeros(len(x)), np.full(len(x), np.inf), np.full(len(x), np.inf)
    active = np.arange(len(x))
    while len(active):
        c = lumen(x[active] + s[active, None] * d)[0]
        below = c < limit
        first_s[active[below]], first_c[active[below]] = s[active[below]], c[below]
        s[active] += np.maximum(c - limit, params.min_step_mm)
        active = active[~below & (s[active] <= s_end[active])]
    s = first_s.min()
    assert not res.passed and res.at_step_mm == pytest.approx(s, abs=1e-9)
    # the capsule is symmetric: rays on either side fail after the same pull
    earliest = np.flatnonzero(first_s == s)
    assert any(res.min_clearance_mm == pytest.approx(first_c[i], abs=1e-9)
               and np.allclose(res.location, x[i], atol=1e-3) for i in earliest)
