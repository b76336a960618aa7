"""Main plane and main frame (paper 4.2): fit, R1/R2, the A-side convention, round trips."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import LIDC
from test_tbt_shapes import lidc_tree, random_pose, sample_tree, y_airway

from moldtools.core.errors import InputError
from moldtools.core.steps.s02_main_plane import MainFrame, fit_main_frame, rotation_between
from moldtools.core.sample import SampleParams, make_sample
from moldtools.core.geometry.tree import Branch, CenterlineTree


def _is_rotation(r: np.ndarray) -> bool:
    return np.allclose(r @ r.T, np.eye(3), atol=1e-12) and np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_planar_tree_gives_its_plane_and_the_anatomical_axes_exactly(seed):
    pose = random_pose(seed)
    a = y_airway(pose)
    f = fit_main_frame(a.tree)
    rot = pose[:3, :3]
    # airway frame: x right, y anterior, z superior; A (+normal) is anterior
    np.testing.assert_allclose(f.normal, rot[:, 1], atol=1e-12)
    np.testing.assert_allclose(f.axis(0), rot[:, 0], atol=1e-12)
    np.testing.assert_allclose(f.axis(2), rot[:, 2], atol=1e-12)
    local = f.to_local(a.tree.all_points())
    np.testing.assert_allclose(local[:, 1], 0.0, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 5])
def test_rotations_are_proper_and_R2_turns_about_y(seed):
    f = fit_main_frame(y_airway(random_pose(seed), left_lift_deg=25).tree)
    for r in (f.R1, f.R2, f.rotation):
        assert _is_rotation(r)
    np.testing.assert_allclose(f.R1 @ f.normal, [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(f.R2 @ [0, 1, 0], [0, 1, 0], atol=1e-12)  # keeps the plane on xz
    # R1 is the smallest rotation taking the normal to +y: its axis is normal x y
    axis = np.cross(f.normal, [0, 1, 0])
    np.testing.assert_allclose(f.R1 @ axis, axis, atol=1e-12)


def test_out_of_plane_tree_least_squares_and_trachea_up():
    a = y_airway(random_pose(7), left_lift_deg=30)
    f = fit_main_frame(a.tree)
    pts = a.tree.all_points()
    local = f.to_local(pts)
    # least squares: the residual along the normal is the smallest singular value
    s = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    assert np.sum(local[:, 1] ** 2) == pytest.approx(s[-1] ** 2, rel=1e-9)
    assert abs(local[:, 1].mean()) < 1e-9
    # the trachea (last point -> first, the root) maps onto +z, up to its out-of-plane part
    t = a.tree.root_branch.points
    up = f.to_local(t[0]) - f.to_local(t[-1])
    assert abs(up[0]) < 1e-9 and up[2] > 0
    # anterior is still A: the lifted left bronchus ends on the +y side
    assert f.to_local(a.tree.branch(2).points[-1])[1] > 0


def test_round_trips_and_matrices():
    f = fit_main_frame(y_airway(random_pose(3), left_lift_deg=20).tree)
    p = np.random.default_rng(0).uniform(-200, 200, (50, 3))
    np.testing.assert_allclose(f.to_world(f.to_local(p)), p, atol=1e-10)
    np.testing.assert_allclose(f.to_local(f.to_world(p)), p, atol=1e-10)
    w2l, l2w = f.world_to_local(), f.local_to_world()
    np.testing.assert_allclose(w2l @ l2w, np.eye(4), atol=1e-12)
    ph = np.c_[p, np.ones(len(p))]
    np.testing.assert_allclose((ph @ w2l.T)[:, :3], f.to_local(p), atol=1e-10)
    np.testing.assert_allclose(f.to_local(p[0]), f.to_local(p)[0])  # single point, shape (3,)
    g = MainFrame.from_dict(f.to_dict())
    np.testing.assert_allclose(g.world_to_local(), w2l)


def test_the_A_side_follows_the_anatomy_not_the_coordinates():
    # mirrored airway: the short (right) bronchus lies towards -x, so the right-handed
    # (right, anterior, superior) frame has its normal on -y
    f = fit_main_frame(y_airway(mirror=True).tree)
    np.testing.assert_allclose(f.normal, [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(f.axis(0), [-1, 0, 0], atol=1e-12)
    # an explicit hint wins
    f = fit_main_frame(y_airway(mirror=True).tree, normal_hint=np.array([0, 1, 0]))
    np.testing.assert_allclose(f.normal, [0, 1, 0], atol=1e-12)


def test_equal_lengths_fall_back_to_the_steeper_bronchus():
    a = y_airway()
    right, left = a.tree.branch(1), a.tree.branch(2)
    # give the left bronchus the right one's length: the steeper (25 deg, +x) is still right
    left.points = left.points[0] + (left.points - left.points[0]) * (right.length_mm / left.length_mm)
    f = fit_main_frame(a.tree)
    np.testing.assert_allclose(f.normal, [0, 1, 0], atol=1e-12)


@pytest.mark.shared_data
def test_lidc_frame_is_anterior_and_right_in_scanner_ras():
    # LIDC0066 is in scanner RAS (x right, y anterior, z superior); nothing in the rule knows it
    tree = lidc_tree(LIDC / "LIDC0066_centerline_mm.csv", scale=0.6, max_generation=4)
    f = fit_main_frame(tree)
    assert f.normal @ [0, 1, 0] > 0.9
    assert f.axis(0) @ [1, 0, 0] > 0.9
    assert f.axis(2) @ [0, 0, 1] > 0.9
    for r in (f.R1, f.R2):
        assert _is_rotation(r)


@pytest.mark.parametrize("seed,malacia", [(0, False), (1, False), (2, False), (0, True)])
def test_sample_frame_is_anterior_and_right(seed, malacia):
    # the built-in sample is RAS-like (x right, y anterior, z superior)
    sample = make_sample(SampleParams(seed=seed, malacia=malacia, target_triangles=20_000))
    f = fit_main_frame(sample_tree(sample.truth))
    assert f.normal @ [0, 1, 0] > 0.9
    assert f.axis(0) @ [1, 0, 0] > 0.9
    assert f.axis(2) @ [0, 0, 1] > 0.9


def test_a_tree_without_bifurcation_is_refused():
    line = np.c_[np.zeros(5), np.zeros(5), np.linspace(50, 0, 5)]
    tree = CenterlineTree([Branch(0, -1, 0, line)], line[0])
    with pytest.raises(InputError, match="no main plane"):
        fit_main_frame(tree)


def test_rotation_between_handles_opposite_vectors():
    for a in ([0, 1, 0], [0, -1, 0], [1, 2, 3]):
        r = rotation_between(np.array(a, float), np.array([0.0, 1.0, 0.0]))
        assert _is_rotation(r)
        np.testing.assert_allclose(r @ (np.array(a) / np.linalg.norm(a)), [0, 1, 0], atol=1e-12)
