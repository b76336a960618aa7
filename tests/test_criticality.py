"""Theta criticality (paper 3.3.1, Eq. 1, Fig. 6; ARCHITECTURE "Reading the paper precisely")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from moldtools.core.steps.s06_criticality import (
    CriticalityParams,
    edge_theta_deg,
    evaluate_theta,
    find_critical_edges,
    theta_min_deg,
)
from moldtools.core.steps.s05_cutting_mesh import build_cutting_mesh
from moldtools.core.errors import InputError
from tests.test_cutting_cases import capsule_body, frame_from_axes, real_setup, tree_from_branches

FLAT = frame_from_axes([0, 0, 0], [0, 1, 0], [0, 0, 1])


def test_theta_min_eq1():
    assert theta_min_deg(4.0) == pytest.approx(106.26, abs=0.005)
    assert theta_min_deg(4.0) == pytest.approx(180 - 2 * math.degrees(math.acos(4.8 / 6.0)))
    # thinner tubes tolerate a sharper angle, so the paper's 106 deg covers every r <= 4 mm
    assert theta_min_deg(2.0) < theta_min_deg(4.0) < theta_min_deg(8.0) < 180.0
    assert theta_min_deg(2.0, wall_mm=3.0, squeezed_wall_mm=1.2) != theta_min_deg(2.0)
    with pytest.raises(InputError):
        theta_min_deg(-1.0)
    with pytest.raises(InputError):
        theta_min_deg(3.0, wall_mm=0.5, squeezed_wall_mm=0.8)


@pytest.mark.parametrize("h, expected", [(0.0, 180.0), (-1.0, 90.0), (1.0, 270.0), (-math.sqrt(3), 60.0)])
def test_edge_theta_exact(h, expected):
    """Edge along x at height h, both neighbours at y = 0 one unit across: a valley (h < 0)
    leaves A a sharp wedge, a ridge (h > 0) a reflex angle."""
    p0, p1 = np.array([0.0, h, 0.0]), np.array([2.0, h, 0.0])
    qa, qb = np.array([1.0, 0.0, 1.0]), np.array([0.5, 0.0, -1.0])
    assert edge_theta_deg(p0, p1, qa, qb) == pytest.approx(expected, abs=1e-9)
    assert edge_theta_deg(p1, p0, qb, qa) == pytest.approx(expected, abs=1e-9)


def test_edge_theta_asymmetric_and_rising_edge():
    # one side flat, the other rising 45 deg: theta = 180 - 45; the edge may climb out of plane
    p0, p1 = np.array([0.0, 0.0, 0.0]), np.array([0.0, 3.0, 4.0])
    qa = np.array([1.0, 0.0, 0.0]) + 0.5 * (p0 + p1)
    qb = np.array([-1.0, 1.0, 0.0]) + 0.5 * (p0 + p1)
    assert edge_theta_deg(p0, p1, qa, qb) == pytest.approx(135.0, abs=1e-9)


def _line_tree(y: float, radius: float = 3.0):
    """One straight branch along -z at out-of-plane offset y, plus a side pair in the plane."""
    trachea = [[0, y, 40 - 5 * k] for k in range(9)]
    return tree_from_branches([
        (0, -1, trachea, radius),
        (1, 0, [[0, y, 0], [-20, 0, -15]], 2.0),
        (2, 0, [[0, y, 0], [20, 0, -15]], 2.0),
    ])


def _theta(tree, params=CriticalityParams()):
    body, _ = capsule_body(tree, FLAT)
    cut = build_cutting_mesh(tree, FLAT, body)
    return cut, evaluate_theta(cut, tree, FLAT, params)


def test_flat_mesh_theta_180():
    cut, rep = _theta(_line_tree(0.0))
    assert len(rep.theta_deg) == len(cut.edge_faces) == 10
    assert np.allclose(list(rep.theta_deg.values()), 180.0, atol=1e-9)
    assert rep.critical == [] and rep.warnings == []


def test_valley_is_cut_b_and_ridge_cut_a():
    for y, side in ((-12.0, "B"), (12.0, "A")):
        tree = _line_tree(y)
        cut, rep = _theta(tree)
        inner = [rep.theta_deg[(0, k)] for k in range(1, 7)]  # away from the trachea's ends
        assert all((t < 90.0) if side == "B" else (t > 270.0) for t in inner)
        crit = {(c.branch, c.edge): c for c in rep.critical}
        for k in range(1, 7):
            c = crit[(0, k)]
            assert c.cut == side and c.theta_min_deg == pytest.approx(theta_min_deg(3.0))
            assert np.allclose(c.p0, tree.branch(0).points[k]) and np.allclose(c.p1, tree.branch(0).points[k + 1])
        # mirror symmetry: the ridge's theta is 360 - the valley's
    _, valley = _theta(_line_tree(-12.0))
    _, ridge = _theta(_line_tree(12.0))
    for k in range(8):
        assert valley.theta_deg[(0, k)] + ridge.theta_deg[(0, k)] == pytest.approx(360.0, abs=1e-6)


def test_valley_theta_matches_the_mesh_geometry():
    """theta from the traces equals 180 - the two slopes towards the third vertices."""
    tree = _line_tree(-12.0)
    cut, rep = _theta(tree)
    v, f = cut.local.vertices, cut.local.faces
    for k in range(1, 7):
        p0, p1 = tree.branch(0).points[k], tree.branch(0).points[k + 1]
        slopes = []
        for face in cut.edge_faces[(0, k)]:
            q = max(v[f[face]], key=lambda c: min(np.linalg.norm(c - p0), np.linalg.norm(c - p1)))
            # branch along z: Pi is the xy-plane; the trace climbs with the face's slope across x
            n = np.cross(p1 - p0, q - p0)
            slopes.append(math.degrees(math.atan(abs(n[0] / n[1]))))
        assert rep.theta_deg[(0, k)] == pytest.approx(180.0 - sum(slopes), abs=1e-6)


def test_fixed_threshold_and_missing_radius():
    tree = _line_tree(-3.0, radius=float("nan"))
    cut, rep = _theta(tree)
    assert any("branch 0 has no measured radius" in w for w in rep.warnings)
    assert all(c.theta_min_deg == 106.0 for c in rep.critical if c.branch == 0)
    strict = evaluate_theta(cut, tree, FLAT, CriticalityParams(fixed_theta_min_deg=170.0))
    loose = evaluate_theta(cut, tree, FLAT, CriticalityParams(fixed_theta_min_deg=10.0))
    assert len(strict.critical) > len(rep.critical) >= len(loose.critical) == 0
    found = find_critical_edges(cut, tree, FLAT, CriticalityParams(fixed_theta_min_deg=170.0))
    assert [c.to_dict() for c in found] == [c.to_dict() for c in strict.critical]


@pytest.mark.shared_data
def test_lidc_child_size_counts():
    tree, frame, body = real_setup("lidc")
    cut = build_cutting_mesh(tree, frame, body)
    rep = evaluate_theta(cut, tree, frame)
    assert len(rep.theta_deg) == len(cut.edge_faces)
    assert all(0.0 < t < 360.0 for t in rep.theta_deg.values())
    crit = rep.critical
    assert 0 < len(crit) < len(rep.theta_deg)
    for c in crit:
        r = tree.branch(c.branch).radius_mm
        assert c.theta_min_deg == pytest.approx(theta_min_deg(r))
        assert (c.theta_deg < c.theta_min_deg) if c.cut == "B" else (c.theta_deg > 360 - c.theta_min_deg)
    again = evaluate_theta(build_cutting_mesh(tree, frame, body), tree, frame)
    assert again.theta_deg == rep.theta_deg


def test_centerline_grid_heights_follow_an_off_plane_branch():
    """With grid_height="centerline" the grid beside a branch 12 mm off the plane sits near
    its height: no valley, theta near 180, no criticality (plane mode: theta < 90, cut B)."""
    from moldtools.core.steps.s05_cutting_mesh import CuttingMeshParams

    tree = _line_tree(-12.0)
    body, _ = capsule_body(tree, FLAT)
    cut = build_cutting_mesh(tree, FLAT, body, CuttingMeshParams(grid_height="centerline"))
    rep = evaluate_theta(cut, tree, FLAT)
    inner = [rep.theta_deg[(0, k)] for k in range(1, 7)]
    assert all(abs(t - 180.0) < 20.0 for t in inner)
    assert not [c for c in rep.critical if c.branch == 0 and 1 <= c.edge <= 6]
    grid = np.abs(cut.local.vertices[:, 0]) > 8.0  # off the branch's line, away from the children
    assert cut.local.vertices[grid, 1].min() < -6.0
    with pytest.raises(InputError, match="grid_height"):
        build_cutting_mesh(tree, FLAT, body, CuttingMeshParams(grid_height="smooth"))
