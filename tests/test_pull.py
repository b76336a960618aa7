"""Pull directions from the cavity facets' feasible cone (LP) on the capsule-in-a-box case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from moldtools.core.errors import InputError
from moldtools.core.steps.s09_pull import (ApproachLimit, CavitySurface, cavity_facets, facet_slack, pull_direction,
                                 smoothed_normals)
from test_parts_geometry import HALF_LENGTH, R_LUMEN, WALL, capsule_case, wrap_split


def _capsule_distance(p: np.ndarray) -> np.ndarray:
    """Distance of points from the capsule's axis segment."""
    z = np.clip(p[:, 2], -HALF_LENGTH, HALF_LENGTH)
    return np.linalg.norm(p - np.stack([0 * z, 0 * z, z], axis=1), axis=1)


def test_slack_is_eq1_read_on_the_facets():
    # r = 4: (r + 0.8) / (r + 2) = 0.8 = cos(alpha), so sin(alpha) = 0.6 (alpha 36.87 deg)
    assert facet_slack(4.0) == pytest.approx(0.6, abs=1e-12)
    assert facet_slack(8.0) == pytest.approx(math.sqrt(1 - (8.8 / 10) ** 2), abs=1e-12)
    assert facet_slack(2.0) > facet_slack(4.0)  # thin branches wrap more


@pytest.fixture(scope="module")
def mid():
    case = capsule_case()
    return case, CavitySurface(case.gross)


def test_cavity_facets_are_the_faces_on_the_gross_surface(mid):
    case, cavity = mid
    for name in ("A", "B"):
        part = case.parts[name]
        facets = cavity_facets(part, cavity)
        centroids = part.triangles.mean(axis=1)
        on = np.abs(_capsule_distance(centroids) - (R_LUMEN + WALL)) < 0.02
        assert len(facets) > 1000
        assert set(facets.tolist()) == set(np.flatnonzero(on).tolist())


def test_mid_split_pulls_along_the_main_normal(mid):
    case, cavity = mid
    for name, nominal in (("A", [0.0, 1.0, 0.0]), ("B", [0.0, -1.0, 0.0])):
        part = case.parts[name]
        facets = cavity_facets(part, cavity)
        # start off-nominal: the LP must still find the symmetric optimum
        res = pull_direction(part, facets, np.array(nominal) + [0.3, 0.0, 0.2], facet_slack(4.0), name=name)
        assert res.feasible and res.direction is not None
        assert np.allclose(res.direction, nominal, atol=2e-3)
        # the equator facets are square to the motion: margin = the full slack (+ smoothing)
        assert 0.58 < res.margin < 0.63
        assert res.n_facets == len(facets) and 0 < res.n_constraints < len(facets)


def test_wrap_within_eq1_is_feasible_with_the_right_margin():
    case = capsule_case(wrap_split(30.0))
    part = case.parts["A"]
    facets = cavity_facets(part, CavitySurface(case.gross))
    res = pull_direction(part, facets, np.array([0.0, 1.0, 0.0]), facet_slack(4.0), name="A")
    assert res.feasible
    assert res.direction[1] > 0.999
    # lip facets face the motion by 30 deg (sin 30 = 0.5; smoothing rounds the lip a little)
    assert 0.6 - 0.5 - 0.01 < res.margin < 0.6 - math.sin(math.radians(25.0))
    assert 25.0 < res.worst_angle_deg < 30.5


def test_wrap_beyond_eq1_has_an_empty_cone():
    y0 = wrap_split(45.0)
    case = capsule_case(y0)
    part = case.parts["A"]
    facets = cavity_facets(part, CavitySurface(case.gross))
    res = pull_direction(part, facets, np.array([0.0, 1.0, 0.0]), facet_slack(4.0), name="A")
    assert not res.feasible and res.direction is None and res.margin < 0
    assert "needs another cut" in res.message
    # the limiting facet is on the lip (the split plane), not inside the wrap
    assert abs(res.worst_point[1] - y0) < 0.5
    assert res.worst_angle_deg > res.allowed_angle_deg
    # the part below that cut comes off along -y
    low = case.parts["B"]
    res_b = pull_direction(low, cavity_facets(low, CavitySurface(case.gross)), np.array([0.0, -1.0, 0.0]),
                           facet_slack(4.0), name="B")
    assert res_b.feasible and res_b.direction[1] < -0.999


def test_an_approach_limit_turns_the_pull_away(mid):
    """A move that came too close towards `toward` is a row like a facet's: the new pull faces
    it by at most the limit's slack, and the cavity facets still allow it."""
    case, cavity = mid
    part = case.parts["A"]
    facets = cavity_facets(part, cavity)
    toward = np.array([0.0, 0.6, 0.8])
    free = pull_direction(part, facets, np.array([0.0, 1.0, 0.0]), facet_slack(4.0), name="A")
    assert free.direction @ toward > 0.59  # +y faces it by 0.6
    limit = ApproachLimit(np.array([0.0, 9.0, 3.0]), toward, 0.45)
    res = pull_direction(part, facets, np.array([0.0, 1.0, 0.0]), facet_slack(4.0), name="A", limits=[limit])
    assert res.feasible and res.direction @ toward <= 0.45 + 1e-6
    assert res.direction[1] > 0.9 and res.direction[2] < -0.1  # turned away, about the axis
    assert res.n_facets == len(facets)
    # a limit no direction can meet together with the facets empties the cone
    blocked = ApproachLimit(np.array([0.0, 9.0, 0.0]), np.array([0.0, 1.0, 0.0]), 0.02)
    res = pull_direction(part, facets, np.array([0.0, 1.0, 0.0]), facet_slack(4.0), name="A", limits=[blocked])
    assert not res.feasible and res.direction is None


def test_smoothing_removes_facet_texture_only(mid):
    case, cavity = mid
    part = case.parts["A"]
    facets = cavity_facets(part, cavity)
    raw = smoothed_normals(part, facets, 0.0)
    smooth = smoothed_normals(part, facets, 1.0)
    # on the smooth capsule the averaged normals stay within a few degrees of the facets'
    cos = np.einsum("ij,ij->i", raw, smooth)
    assert np.percentile(cos, 5) > math.cos(math.radians(5.0))


def test_bad_slack_is_an_input_error(mid):
    case, cavity = mid
    part = case.parts["A"]
    with pytest.raises(InputError, match="slack must be > 0"):
        pull_direction(part, cavity_facets(part, cavity), np.array([0.0, 1.0, 0.0]), 0.0)


def test_part_without_cavity_facets_keeps_its_nominal_direction(mid):
    case, _ = mid
    res = pull_direction(case.parts["A"], np.array([], dtype=int), np.array([0.0, 0.0, 2.0]), 0.6)
    assert res.feasible and np.allclose(res.direction, [0.0, 0.0, 1.0]) and res.n_facets == 0


def test_slack_follows_the_nearest_branch_radius(mid):
    from moldtools.core.steps.s09_pull import PullParams, branch_radius_at, facet_slacks
    from moldtools.core.geometry.tree import Branch, CenterlineTree

    trunk = Branch(0, -1, 0, [[0, 0, 20], [0, 0, 0]], radius_mm=4.0, children=[1])
    side = Branch(1, 0, 1, [[0, 0, 0], [20, 0, -5]], radius_mm=2.0)
    tree = CenterlineTree([trunk, side], root_point=[0, 0, 20])
    r = branch_radius_at(np.array([[1.0, 0, 15], [15.0, 0, -3], [0.0, 0.5, 3.0]]), tree)
    assert r.tolist() == [4.0, 2.0, 4.0]
    case, cavity = mid
    part = case.parts["A"]
    facets = cavity_facets(part, cavity)
    assert np.all(facet_slacks(part, facets, None, PullParams(radius_mm=4.0)) == facet_slack(4.0))
    with pytest.raises(InputError, match="needs the centerline tree"):
        facet_slacks(part, facets, None, PullParams())
    trunk.radius_mm = float("nan")
    with pytest.raises(InputError, match="branch 0 has no measured radius"):
        facet_slacks(part, facets, tree, PullParams())
