"""Inputs for the cutting tests: trees, main frames and a main body built from capsules.

The body stands in for `build_main_body` ([tbt]) with BodyResult's attributes (body,
local_min, local_max), so the cutting steps are tested on their own. No tests here.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.tree import Branch, CenterlineTree


@dataclass
class Body:
    """BodyResult's attributes used by the cutting steps."""

    body: TriMesh
    local_min: np.ndarray
    local_max: np.ndarray


def frame_from_axes(origin, normal, up) -> MainFrame:
    """Main frame whose local +y is `normal` and local +z is `up` (made orthogonal to it)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    z = np.asarray(up, float) - np.dot(up, n) * n
    z /= np.linalg.norm(z)
    x = np.cross(n, z)
    return MainFrame(np.asarray(origin, float), n, np.vstack([x, n, z]), np.eye(3))


def tree_from_branches(spec: list[tuple[int, int, list, float]]) -> CenterlineTree:
    """(id, parent, points, radius) -> tree; generations and children filled in."""
    gen: dict[int, int] = {}
    branches = []
    for bid, parent, pts, r in spec:
        gen[bid] = 0 if parent < 0 else gen[parent] + 1
        branches.append(Branch(bid, parent, gen[bid], np.array(pts, float), r))
    by_id = {b.id: b for b in branches}
    for b in branches:
        if b.parent >= 0:
            by_id[b.parent].children.append(b.id)
    return CenterlineTree(branches, branches[0].points[0])


def child_tree() -> CenterlineTree:
    """A small child-sized tree in world = local coordinates (main plane xz, +z up), with
    out-of-plane lobar branches (y != 0): trachea, 2 main bronchi, 4 lobar."""
    tr = [[0, 0, 60], [0.5, 0, 35], [0, 0, 10]]
    rmb = [[0, 0, 10], [-8, 1, 2], [-16, 2, -6]]
    lmb = [[0, 0, 10], [10, -1, 3], [20, -2, -4]]
    rul = [[-16, 2, -6], [-24, 9, -2], [-30, 14, 3]]
    rll = [[-16, 2, -6], [-20, -6, -18], [-22, -12, -30]]
    lul = [[20, -2, -4], [28, 6, 0], [34, 10, 4]]
    lll = [[20, -2, -4], [24, -9, -16], [26, -14, -28]]
    return tree_from_branches([(0, -1, tr, 4.0), (1, 0, rmb, 3.0), (2, 0, lmb, 3.0),
                               (3, 1, rul, 2.0), (4, 1, rll, 2.0), (5, 2, lul, 2.0), (6, 2, lll, 2.0)])


def scaled_tree(tree: CenterlineTree, factor: float) -> CenterlineTree:
    """The tree scaled about the world origin (points and radii)."""
    out = CenterlineTree.from_dict(tree.to_dict())
    for b in out.branches:
        b.points = b.points * factor
        b.radius_mm *= factor
    out.root_point = out.root_point * factor
    return out


@lru_cache(maxsize=None)
def lidc_tree(scale: float = 0.6) -> CenterlineTree:
    """LIDC0066's centerline built against its gen0-4 lumen ([centerline]: trimmed, radii
    measured), scaled to child size, then Douglas-Peucker 0.5 mm as the design does."""
    from moldtools.core.case import load_case
    from moldtools.core.steps.s01_centerline_tree import simplify_tree
    from tests.conftest import LIDC

    case = load_case(Path(LIDC) / "LIDC0066_airway_gen0-4_mm.stl", Path(LIDC) / "LIDC0066_centerline_mm.csv")
    return simplify_tree(scaled_tree(case.tree, scale), 0.5)[0]


@lru_cache(maxsize=None)
def sample_case(seed: int = 0, triangles: int = 200_000):
    """The built-in paediatric sample and its centerline tree (radii from its lumen), simplified."""
    from moldtools.core.steps.s01_centerline_tree import build_tree, simplify_tree
    from moldtools.core.io.centerline_io import RawCenterline
    from moldtools.core.sample import SampleParams, make_sample

    sample = make_sample(SampleParams(seed=seed, target_triangles=triangles))
    tree = build_tree(RawCenterline(sample.polylines, None, None, None, "sample"), sample.lumen)
    return sample, simplify_tree(tree, 0.5)[0]


def capsule_body(tree: CenterlineTree, frame: MainFrame, wall_mm: float = 2.0, margin_mm: float = 5.0) -> tuple[Body, TriMesh]:
    """Gross shape = union of capsules of radius (branch radius + wall) along the centerline;
    body = box in the frame enclosing it with the margin, minus the gross shape."""
    import manifold3d as m3d

    pieces = []
    for b in tree.branches:
        r = (b.radius_mm if np.isfinite(b.radius_mm) else 2.0) + wall_mm
        for p, q in zip(b.points[:-1], b.points[1:]):
            d = q - p
            length = float(np.linalg.norm(d))
            if length < 1e-9:
                continue
            z = d / length
            x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
            x /= np.linalg.norm(x)
            y = np.cross(z, x)
            m = np.column_stack([x, y, z, p])
            pieces.append(m3d.Manifold.cylinder(length, r, r, 24).transform(m))
        for p in b.points:
            pieces.append(m3d.Manifold.sphere(r, 24).translate(tuple(p)))
    gross = m3d.Manifold.batch_boolean(pieces, m3d.OpType.Add)
    gross_mesh = TriMesh.from_manifold(gross)
    loc = frame.to_local(gross_mesh.vertices)
    lo, hi = loc.min(axis=0) - margin_mm, loc.max(axis=0) + margin_mm
    box = m3d.Manifold.cube(tuple(hi - lo)).translate(tuple(lo))
    box = box.transform(frame.local_to_world()[:3, :])
    body = TriMesh.from_manifold(box - gross)
    return Body(body, lo, hi), gross_mesh


@lru_cache(maxsize=None)
def real_setup(name: str) -> tuple[CenterlineTree, MainFrame, Body]:
    """Simplified tree, fitted main frame and main body (cached):
    "lidc" / "sample": capsule body; "sample-tbt": the real TBT gross shape and main body
    ([tbt]: build_tbt, build_main_body) of a 60k-triangle sample."""
    from moldtools.core.steps.s02_main_plane import fit_main_frame

    if name == "sample-tbt":
        from moldtools.core.steps.s04_main_body import build_main_body
        from moldtools.core.steps.s03_tbt_part import build_tbt

        sample, tree = sample_case(0, 60_000)
        frame = fit_main_frame(tree)
        return tree, frame, build_main_body(build_tbt(sample.lumen, tree, frame), frame)
    tree = lidc_tree() if name == "lidc" else sample_case()[1]
    frame = fit_main_frame(tree)
    return tree, frame, capsule_body(tree, frame)[0]
