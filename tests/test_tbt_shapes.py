"""Analytic airways for the frame/TBT/body tests, and checks that they are what they claim.

`y_airway()` builds a Y-shaped lumen from manifold3d cylinders and spheres (trachea with a
flat top, two main bronchi with round blind ends) and its CenterlineTree, optionally
moved by a rigid transform so that nothing lies on the world axes. In the airway's own frame
x is the patient's right, y anterior, z superior; the right main bronchus is the shorter,
steeper one. `lidc_tree()` builds the LIDC0066 tree straight from its CSV columns (the
centerline import's build_tree refuses the file for a loop in its deeper generations).
`synthetic_case()` and `lidc_case()` build frame and TBT once per session.
"""

from __future__ import annotations

import csv
import functools
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import manifold3d as m3d
import numpy as np
import pytest
from conftest import LIDC

from moldtools.core.steps.s02_main_plane import MainFrame, fit_main_frame, rotation_between
from moldtools.core.io.mesh_io import read_mesh
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.steps.s03_tbt_part import TBTParams, TBTResult, build_tbt
from moldtools.core.geometry.tree import Branch, CenterlineTree

SEGMENTS = 96


@dataclass
class Tube:
    start: np.ndarray
    direction: np.ndarray  # unit
    length_mm: float
    radius_mm: float


@dataclass
class Airway:
    lumen: TriMesh
    tree: CenterlineTree
    tubes: list[Tube]
    pose: np.ndarray  # 4x4, airway frame -> world
    trachea_top: np.ndarray  # world point, centre of the flat cut


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _cylinder(t: Tube) -> m3d.Manifold:
    m = np.eye(4)
    m[:3, :3] = rotation_between(np.array([0.0, 0.0, 1.0]), t.direction)
    m[:3, 3] = t.start
    cyl = m3d.Manifold.cylinder(t.length_mm, t.radius_mm, t.radius_mm, SEGMENTS)
    return cyl.transform(m[:3, :])


def _sphere(centre: np.ndarray, r: float) -> m3d.Manifold:
    return m3d.Manifold.sphere(r, SEGMENTS).translate(tuple(centre))


def random_pose(seed: int) -> np.ndarray:
    """A rigid transform with a rotation far from the axes and an offset of ~100 mm."""
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    m = np.eye(4)
    m[:3, :3] = q
    m[:3, 3] = rng.uniform(-150, 150, 3)
    return m


def y_airway(
    pose: np.ndarray | None = None,
    left_lift_deg: float = 0.0,
    trachea_radius_mm: float = 5.0,
    mirror: bool = False,
    top_tilt_deg: float = 0.0,
) -> Airway:
    """Trachea 50 mm (r 5, flat top at z = 50), right bronchus 22 mm at 25 deg (r 3.5),
    left bronchus 32 mm at 45 deg (r 3.2), tilted `left_lift_deg` towards anterior.
    `mirror` swaps the sides (right bronchus towards -x). `top_tilt_deg` cuts the trachea top
    obliquely (a plane tilted about x) instead of square, as a CT slice does."""
    sx = -1.0 if mirror else 1.0
    lift = np.radians(left_lift_deg)
    carina = np.zeros(3)
    trachea = Tube(carina, np.array([0.0, 0.0, 1.0]), 56.0, trachea_radius_mm)
    right = Tube(carina, _unit([sx * np.sin(np.radians(25)), 0, -np.cos(np.radians(25))]), 22.0, 3.5)
    left_dir = np.array([-sx * np.sin(np.radians(45)), 0, -np.cos(np.radians(45))])
    left_dir = _unit(left_dir * np.cos(lift) + np.array([0.0, np.sin(lift), 0.0]))
    left = Tube(carina, left_dir, 32.0, 3.2)

    solid = _cylinder(trachea) + _sphere(carina, trachea_radius_mm)
    for t in (right, left):
        solid = solid + _cylinder(t) + _sphere(t.start + t.direction * t.length_mm, t.radius_mm)
    # flat cut of the trachea top at z = 50 (tilted about x by top_tilt_deg)
    tilt = np.radians(top_tilt_deg)
    cut_normal = np.array([0.0, -np.sin(tilt), np.cos(tilt)])
    solid = solid.trim_by_plane(tuple(-cut_normal), float(-cut_normal @ np.array([0, 0, 50.0])))
    lumen = TriMesh.from_manifold(solid)

    def pts(t: Tube, n: int, stop_mm: float) -> np.ndarray:
        return t.start + np.outer(np.linspace(0, stop_mm, n), t.direction)

    trachea_pts = pts(trachea, 7, 48.0)[::-1]  # root (top) first; the centerline stops short
    branches = [
        Branch(0, -1, 0, trachea_pts, trachea_radius_mm, [1, 2]),
        Branch(1, 0, 1, pts(right, 5, right.length_mm), right.radius_mm),
        Branch(2, 0, 1, pts(left, 6, left.length_mm), left.radius_mm),
    ]
    pose = np.eye(4) if pose is None else pose
    lumen = lumen.transformed(pose)
    for b in branches:
        b.points = b.points @ pose[:3, :3].T + pose[:3, 3]
    tubes = [
        Tube(pose[:3, :3] @ t.start + pose[:3, 3], pose[:3, :3] @ t.direction, t.length_mm, t.radius_mm)
        for t in (trachea, right, left)
    ]
    top = pose[:3, :3] @ np.array([0.0, 0.0, 50.0]) + pose[:3, 3]
    return Airway(lumen, CenterlineTree(branches, branches[0].points[0]), tubes, pose, top)


def lidc_tree(csv_path: Path, scale: float = 1.0, max_generation: int | None = None) -> CenterlineTree:
    """CenterlineTree from the LIDC0066 CSV (branch_id, parent_id, generation, point_index,
    x_mm, y_mm, z_mm, radius_mm), scaled; branches deeper than `max_generation` dropped."""
    points: dict[int, list] = defaultdict(list)
    meta: dict[int, tuple[int, int, list]] = {}
    with open(csv_path, newline="") as fh:
        for row in csv.DictReader(fh):
            bid = int(row["branch_id"])
            points[bid].append([float(row[k]) for k in ("x_mm", "y_mm", "z_mm")])
            meta.setdefault(bid, (int(row["parent_id"]), int(row["generation"]), []))[2].append(
                float(row["radius_mm"])
            )
    branches = {
        bid: Branch(bid, p, g, np.array(points[bid]) * scale, float(np.median(r)) * scale)
        for bid, (p, g, r) in sorted(meta.items())
        if max_generation is None or g <= max_generation
    }
    for b in branches.values():
        if b.parent in branches:
            branches[b.parent].children.append(b.id)
    ordered = sorted(branches.values(), key=lambda b: (b.generation, b.id))
    return CenterlineTree(ordered, ordered[0].points[0])


def sample_tree(truth: dict) -> CenterlineTree:
    """The built-in sample's true tree (truth.json's branches, parents first)."""
    branches = [Branch(b["id"], b["parent"], b["generation"], np.array(b["points"]), b["radius_mm"])
                for b in truth["branches"]]
    by_id = {b.id: b for b in branches}
    for b in branches:
        if b.parent in by_id:
            by_id[b.parent].children.append(b.id)
    return CenterlineTree(branches, branches[0].points[0])


# --- the shapes are what they claim ------------------------------------------------------
def test_y_airway_is_a_closed_solid_of_the_expected_volume():
    a = y_airway(random_pose(1))
    assert a.lumen.is_watertight()
    # cylinders + end spheres, minus overlaps: bounded by the plain sum of the parts
    t, r, l = a.tubes
    upper = np.pi * (t.radius_mm**2 * 50 + r.radius_mm**2 * r.length_mm + l.radius_mm**2 * l.length_mm)
    upper += 4 / 3 * np.pi * (t.radius_mm**3 + r.radius_mm**3 + l.radius_mm**3)
    trachea_only = np.pi * t.radius_mm**2 * 50
    assert trachea_only < a.lumen.volume() < upper
    # the flat top lies at the trachea top, perpendicular to the trachea
    up = a.tubes[0].direction
    h = (a.lumen.vertices - a.trachea_top) @ up
    assert h.max() == pytest.approx(0.0, abs=1e-4)


def test_y_airway_tree_matches_the_tubes():
    a = y_airway(random_pose(2))
    assert [b.id for b in a.tree.branches] == [0, 1, 2]
    assert a.tree.root_branch.children == [1, 2]
    np.testing.assert_allclose(a.tree.branch(1).points[0], a.tree.branch(0).points[-1])
    assert a.tree.branch(1).length_mm < a.tree.branch(2).length_mm  # right is shorter


# --- built once per test session, shared by test_tbt and test_body ------------------------
# The default parameters: the default offset grid (0.6 mm) is the fast one.
FAST = TBTParams()


@functools.lru_cache(maxsize=None)
def synthetic_case(kind: str) -> tuple[Airway, MainFrame, TBTResult]:
    """"square": planar Y airway, trachea cut square; "oblique": the left bronchus 20 deg out
    of the plane and the trachea top cut 15 deg obliquely, as a CT slice cuts it."""
    if kind == "square":
        airway = y_airway(random_pose(4))
    else:
        airway = y_airway(random_pose(5), left_lift_deg=20, top_tilt_deg=15)
    frame = fit_main_frame(airway.tree)
    return airway, frame, build_tbt(airway.lumen, airway.tree, frame, FAST)


@functools.lru_cache(maxsize=None)
def lidc_case() -> tuple[TriMesh, CenterlineTree, MainFrame, TBTResult]:
    """LIDC0066 gen0-4 at child size (x 0.6), its tree from the CSV (generations 0-4)."""
    mesh = read_mesh(LIDC / "LIDC0066_airway_gen0-4_mm.stl")
    lumen = TriMesh(mesh.vertices * 0.6, mesh.faces)
    tree = lidc_tree(LIDC / "LIDC0066_centerline_mm.csv", scale=0.6, max_generation=4)
    frame = fit_main_frame(tree)
    return lumen, tree, frame, build_tbt(lumen, tree, frame, FAST)
