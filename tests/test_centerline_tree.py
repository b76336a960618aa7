"""Centerline tree: root, topology, repairs, trimming to the lumen, radii, Douglas-Peucker."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import LIDC
from moldtools.core.steps.s01_centerline_tree import TreeParams, build_tree, simplify_tree
from moldtools.core.errors import InputError
from moldtools.core.io.centerline_io import RawCenterline, read_centerline
from moldtools.core.io.mesh_io import read_mesh
from moldtools.core.geometry.tree import CenterlineTree
from test_centerline_io import DATA

LIDC_CSV = LIDC / "LIDC0066_centerline_mm.csv"
LIDC_ROOT = [-1.34, 171.543, 465.5]


@pytest.fixture(scope="module")
def lidc_raw() -> RawCenterline:
    return read_centerline(LIDC_CSV)


@pytest.fixture(scope="module")
def lidc_tree(lidc_raw) -> CenterlineTree:
    return build_tree(lidc_raw)


@pytest.fixture(scope="module")
def lidc_trimmed(lidc_raw) -> CenterlineTree:
    return build_tree(lidc_raw, read_mesh(LIDC / "LIDC0066_airway_gen0-4_mm.stl"))


@pytest.fixture(scope="module")
def sample():
    from moldtools.core.sample import SampleParams, make_sample

    return make_sample(SampleParams(target_triangles=60_000))


def _signature(tree: CenterlineTree) -> list[tuple]:
    """Order-free description: per branch (generation, end point, parent's end point, length)."""
    out = []
    for b in tree.branches:
        parent_end = tree.branch(b.parent).points[-1] if b.parent >= 0 else tree.root_point
        out.append((b.generation, b.points[-1], parent_end, b.length_mm, len(b.children)))
    return sorted(out, key=lambda t: tuple(np.round(t[1], 3)))


def _same_tree(a: CenterlineTree, b: CenterlineTree, tol_mm: float) -> None:
    assert len(a.branches) == len(b.branches)
    assert np.allclose(a.root_point, b.root_point, atol=tol_mm)
    sa, sb = _signature(a), _signature(b)
    for x in sa:  # each branch of a has a twin in b: same generation, children, ends
        twin = min(sb, key=lambda y: np.linalg.norm(y[1] - x[1]))
        assert np.linalg.norm(twin[1] - x[1]) <= tol_mm
        assert np.linalg.norm(twin[2] - x[2]) <= tol_mm
        assert twin[0] == x[0] and twin[4] == x[4]
        assert twin[3] == pytest.approx(x[3], abs=2 * tol_mm)


def _check_structure(tree: CenterlineTree) -> None:
    """Parents first, ids 0..n-1, children consistent, child starts at its parent's end."""
    seen = set()
    for i, b in enumerate(tree.branches):
        assert b.id == i
        assert b.parent in seen or (b.parent == -1 and i == 0)
        seen.add(b.id)
        for c in b.children:
            child = tree.branch(c)
            assert child.parent == b.id and child.generation == b.generation + 1
            assert np.allclose(child.points[0], b.points[-1])
    assert np.allclose(tree.branches[0].points[0], tree.root_point)


# --- LIDC0066: the full skeleton tree -------------------------------------------------------------
@pytest.mark.shared_data
def test_lidc_tree_matches_the_file(lidc_raw, lidc_tree):
    t = lidc_tree
    _check_structure(t)
    assert len(t.branches) == 61 and len(t.bifurcations) == 30 and len(t.endpoints) == 31
    assert t.root_point == pytest.approx(LIDC_ROOT)
    assert t.max_generation == 9
    assert t.n_points == lidc_raw.n_points - 60  # each child's first point is its parent's last
    # parent links agree with the CSV's: map each tree branch to the file's branch by geometry
    file_of = {}
    for b in t.branches:
        k = next(i for i, p in enumerate(lidc_raw.polylines)
                 if len(p) == len(b.points) and np.allclose(p, b.points))
        file_of[b.id] = lidc_raw.branch_ids[k]
    for b in t.branches:
        want = lidc_raw.parent_ids[lidc_raw.branch_ids.index(file_of[b.id])]
        assert (file_of[b.parent] if b.parent >= 0 else -1) == want
    trachea = t.branches[0]
    assert trachea.generation == 0 and trachea.length_mm == pytest.approx(117.4, abs=0.1)
    assert trachea.radius_mm == pytest.approx(7.32, abs=0.01)  # from the file's radius_mm


@pytest.mark.shared_data
def test_shuffled_reversed_gapped_split_gives_the_same_tree(lidc_raw, lidc_tree):
    rng = np.random.default_rng(7)
    lines = []
    for line, parent in zip(lidc_raw.polylines, lidc_raw.parent_ids):
        line = line.copy()
        if parent >= 0 and np.linalg.norm(line[1] - line[0]) > 1.6:
            # a 0.7 mm gap at the junction, as exporters leave them
            line[0] = line[0] + 0.7 * (line[1] - line[0]) / np.linalg.norm(line[1] - line[0])
        if len(line) > 12 and rng.random() < 0.5:  # split at an arbitrary point
            k = int(rng.integers(4, len(line) - 4))
            lines += [line[:k + 1], line[k:]]
        else:
            lines.append(line)
    lines = [p[::-1] if rng.random() < 0.5 else p for p in lines]
    order = rng.permutation(len(lines))
    messy = RawCenterline([lines[i] for i in order])
    tree = build_tree(messy)
    _check_structure(tree)
    assert any("gap" in w for w in tree.warnings)
    _same_tree(tree, lidc_tree, tol_mm=1.0)


def test_vmtk_style_overlapping_paths_merge(sample):
    """One line per root -> end path, sharing their proximal parts, as vmtkcenterlines writes."""
    truth = {b["id"]: b for b in sample.truth["branches"]}
    clean = build_tree(RawCenterline(sample.polylines))
    paths = []
    for b in truth.values():
        if any(c["parent"] == b["id"] for c in truth.values()):
            continue  # only terminal branches end a path
        chain, k = [], b["id"]
        while k >= 0:
            chain.append(np.asarray(sample.polylines[k]))
            k = truth[k]["parent"]
        pts = np.vstack([c if i == 0 else c[1:] for i, c in enumerate(reversed(chain))])
        paths.append(pts)
    tree = build_tree(RawCenterline(paths))
    assert any("overlapping" in w for w in tree.warnings)
    _check_structure(tree)
    assert len(tree.branches) == len(clean.branches) == 20
    _same_tree(tree, clean, tol_mm=3.0 * 1.0)  # junctions move by up to overlap_factor * gap


def test_real_vmtk_aorta_centerline():
    tree = build_tree(read_centerline(DATA / "aorta-centerline.vtp"))
    _check_structure(tree)
    assert len(tree.branches) == 3 and len(tree.bifurcations) == 1 and len(tree.endpoints) == 2
    # the inlet (thickest end, MaximumInscribedSphereRadius up to 7.6 mm) is the root
    assert tree.root_point == pytest.approx([222.096, 175.870, 21.673], abs=1e-3)
    assert tree.branches[0].radius_mm > 6.0 > max(b.radius_mm for b in tree.branches[1:])


# --- sample: truth known -------------------------------------------------------------------------
def test_sample_tree_against_truth(sample):
    tree = build_tree(RawCenterline(sample.polylines), sample.lumen)
    _check_structure(tree)
    truth = sample.truth["branches"]
    assert len(tree.branches) == len(truth) == 20
    assert tree.root_point == pytest.approx(sample.truth["trachea"]["top"], abs=0.5)
    assert max(len(b.children) for b in tree.branches) == 3  # the sample's trifurcation
    for b in tree.branches:
        t = min(truth, key=lambda x: np.linalg.norm(np.asarray(x["points"][-1]) - b.points[-1]))
        assert np.linalg.norm(np.asarray(t["points"][-1]) - b.points[-1]) < 1e-6
        assert b.generation == t["generation"]
        assert b.length_mm == pytest.approx(t["length_mm"], abs=0.1)
        assert b.radius_mm == pytest.approx(t["radius_mm"], rel=0.12)  # measured from the mesh


def test_sample_iges_round_trip(sample, tmp_path):
    """The sample's IGES (type 126 from OCCT) reads back into the same tree as its polylines."""
    from moldtools.core.io.iges_write import write_iges_curves

    path = tmp_path / "c.igs"
    write_iges_curves(path, sample.polylines, kind="cubic")
    tree = build_tree(read_centerline(path))
    _same_tree(tree, build_tree(RawCenterline(sample.polylines)), tol_mm=0.05)


# --- topology cases ------------------------------------------------------------------------------
def _line(a, b, n=20) -> np.ndarray:
    return np.linspace(a, b, n)


def test_trifurcation_and_root_override():
    trunk = _line([0, 0, 60], [0, 0, 0])
    kids = [_line([0, 0, 0], [20 * np.cos(a), 20 * np.sin(a), -15]) for a in (0, 2.1, 4.2)]
    tree = build_tree(RawCenterline([kids[1][::-1], trunk, kids[0], kids[2][::-1]]))
    _check_structure(tree)
    assert len(tree.branches) == 4 and len(tree.bifurcations) == 1
    assert len(tree.branches[0].children) == 3
    assert tree.root_point == pytest.approx([0, 0, 60])  # highest of the longest ends
    other = build_tree(RawCenterline([trunk, *kids]), params=TreeParams(root_mm=(20.2, 0, -15)))
    assert other.root_point == pytest.approx(kids[0][-1])
    assert len(other.branches) == 4 and other.max_generation == 1
    assert len(other.branches[0].children) == 3
    with pytest.raises(InputError, match="root"):
        build_tree(RawCenterline([trunk, *kids]), params=TreeParams(root_mm=(100, 100, 100)))


def test_close_junctions_merge_into_a_trifurcation():
    trunk = _line([0, 0, 60], [0, 0, 0])
    a = _line([0, 0, 0], [-20, 0, -15])
    stub = _line([0, 0, 0], [0.3, 0, -0.5], 2)  # second junction 0.6 mm below the first
    b = _line([0.3, 0, -0.5], [20, 5, -15])
    c = _line([0.3, 0, -0.5], [20, -5, -15])
    tree = build_tree(RawCenterline([trunk, a, stub, b, c]))
    assert len(tree.branches) == 4 and len(tree.branches[0].children) == 3
    assert any("trifurcation" in w for w in tree.warnings)


def test_spur_dropped():
    trunk = _line([0, 0, 60], [0, 0, 0])
    a = _line([0, 0, 0], [-20, 0, -15])
    b = _line([0, 0, 0], [20, 0, -15])
    spur = _line([0, 0, 30], [0.6, 0.3, 29.8], 3)
    tree = build_tree(RawCenterline([trunk, a, b, spur]))
    assert len(tree.branches) == 3
    assert any("spur" in w for w in tree.warnings)


def test_disconnected_pieces():
    trunk = _line([0, 0, 60], [0, 0, 0])
    a = _line([0, 0, 0], [-20, 0, -15])
    b = _line([0, 0, 0], [20, 0, -15])
    crumb = _line([50, 50, 50], [52, 50, 50], 4)
    tree = build_tree(RawCenterline([trunk, a, b, crumb]))
    assert len(tree.branches) == 3
    assert any("disconnected" in w for w in tree.warnings)
    far = _line([0, 0, -5], [0, 40, -40])  # 5 mm below the junction: not bridged
    with pytest.raises(InputError, match="pieces") as err:
        build_tree(RawCenterline([trunk, a, b, far], source="cl.csv"))
    assert "cl.csv" in err.value.message() and "fix:" in err.value.message()


def test_small_loop_opened():
    """A skeleton 'bubble': two paths up to 3 mm apart between the same two junctions, inside
    a 4 mm tube: opened; without a radius to say it is one tube, refused."""
    trunk = _line([0, 0, 60], [0, 0, 30])
    straight = _line([0, 0, 30], [0, 0, 10])
    t = np.linspace(0, 1, 20)[:, None]
    bent = np.hstack([3.0 * np.sin(np.pi * t), 0 * t, 30 - 20 * t])
    a = _line([0, 0, 10], [-20, 0, -5])
    b = _line([0, 0, 10], [20, 0, -5])
    lines = [trunk, bent, a, straight, b]
    tree = build_tree(RawCenterline(lines, radii=[np.full(len(p), 4.0) for p in lines]))
    _check_structure(tree)
    assert any("loop" in w for w in tree.warnings)
    assert len(tree.branches) == 3 and len(tree.bifurcations) == 1
    assert tree.branches[0].length_mm == pytest.approx(50.0, abs=1e-6)  # the straight path kept
    with pytest.raises(InputError, match="loop"):
        build_tree(RawCenterline(lines))


def test_loop_refused():
    trunk = _line([0, 0, 60], [0, 0, 0])
    a = _line([0, 0, 0], [-20, 0, -15])
    b = _line([0, 0, 0], [20, 0, -15])
    bridge = _line([-20, 0, -15], [20, 0, -15])
    with pytest.raises(InputError, match="loop") as err:
        build_tree(RawCenterline([trunk, a, b, bridge], source="loopy.vtp"))
    assert "loopy.vtp" in err.value.message()


# --- LIDC0066 against its gen0-4 mesh -----------------------------------------------------------
@pytest.mark.shared_data
def test_lidc_trimmed_to_the_gen04_mesh(lidc_raw, lidc_tree, lidc_trimmed):
    from moldtools.core.geometry.distance import signed_distance

    t = lidc_trimmed
    _check_structure(t)
    assert len(lidc_tree.branches) == 61
    assert 12 <= len(t.branches) <= 21  # the mesh holds generations 0-4 (21 branches)
    assert t.max_generation <= 5
    assert any("beyond the lumen" in w for w in t.warnings)
    assert t.root_point == pytest.approx(LIDC_ROOT)
    lumen = read_mesh(LIDC / "LIDC0066_airway_gen0-4_mm.stl")
    sd = signed_distance(lumen, t.all_points())
    assert sd.max() < 0  # the skeleton's excursions through the wall are pulled back inside
    assert any("outside the wall" in w for w in t.warnings)
    # radii measured from the surface, against the file's skeleton radius_mm (a voxel distance
    # transform, which reads larger)
    for b in t.branches:
        k = min(range(len(lidc_raw.polylines)),
                key=lambda i: np.linalg.norm(lidc_raw.polylines[i] - b.points[min(1, len(b.points) - 1)],
                                             axis=1).min())
        ratio = b.radius_mm / float(np.median(lidc_raw.radii[k]))
        assert 0.3 < ratio < 1.2
        if b.generation <= 1:
            assert ratio == pytest.approx(1.0, abs=0.1)
    assert t.branches[0].radius_mm == pytest.approx(7.3, abs=0.3)


# --- Douglas-Peucker and JSON --------------------------------------------------------------------
def _keyset(points: np.ndarray) -> set:
    return {tuple(np.round(p, 6)) for p in points}


@pytest.mark.shared_data
def test_douglas_peucker_keeps_nodes_and_bounds_error(lidc_tree, sample):
    from moldtools.core.steps.s01_centerline_tree import _point_segment

    simple, report = simplify_tree(lidc_tree, tol_mm=0.5)
    assert report["points_before"] == lidc_tree.n_points == 688
    assert report["points_after"] == simple.n_points < 0.7 * report["points_before"]
    assert report["reduction"] == pytest.approx(1 - report["points_after"] / report["points_before"])
    assert _keyset(simple.bifurcations) == _keyset(lidc_tree.bifurcations)
    assert _keyset(simple.endpoints) == _keyset(lidc_tree.endpoints)
    assert np.allclose(simple.root_point, lidc_tree.root_point)
    for a, b in zip(lidc_tree.branches, simple.branches):
        d, _, _ = _point_segment(a.points, b.points[:-1], b.points[1:])
        assert d.max() <= 0.5 + 1e-9
        assert a.children == b.children and a.radius_mm == b.radius_mm
    dense = build_tree(RawCenterline(sample.polylines))
    _, rep = simplify_tree(dense)
    assert rep["reduction"] > 0.9  # paper 4.1: "about 90 %"


@pytest.mark.shared_data
def test_json_round_trip(lidc_trimmed):
    back = CenterlineTree.from_json(lidc_trimmed.to_json())
    assert len(back.branches) == len(lidc_trimmed.branches)
    assert back.warnings == lidc_trimmed.warnings
    assert np.allclose(back.root_point, lidc_trimmed.root_point)
    for a, b in zip(lidc_trimmed.branches, back.branches):
        assert (a.id, a.parent, a.generation, a.children) == (b.id, b.parent, b.generation, b.children)
        assert np.allclose(a.points, b.points, atol=1e-6)
        assert a.radius_mm == pytest.approx(b.radius_mm)
