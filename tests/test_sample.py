"""The built-in sample airway: determinism, a closed outward solid, anatomy measured on the mesh."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from moldtools.cli import main
from moldtools.core.errors import InputError
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.sample import SampleParams, make_sample, write_sample

SMALL = 30_000  # enough voxels across the thinnest segmental bronchus (r ~1.2 mm)
LOBAR = {"RUL", "RML", "RLL", "LUL", "LLL"}


@pytest.fixture(scope="module")
def normal():
    return make_sample(SampleParams(seed=0, target_triangles=SMALL))


@pytest.fixture(scope="module")
def malacic():
    return make_sample(SampleParams(seed=0, malacia=True, target_triangles=SMALL))


def _frame(sample, s_frac: float) -> tuple[np.ndarray, np.ndarray]:
    """A point at fraction s_frac down the true trachea and a rotation taking its local
    tangent to +z and the anterior direction to +y (rows: lateral, AP, axis)."""
    pts = np.asarray(sample.truth["branches"][0]["points"])
    i = int(round(s_frac * (len(pts) - 1)))
    axis = pts[max(i - 2, 0)] - pts[min(i + 2, len(pts) - 1)]
    axis /= np.linalg.norm(axis)
    ap = np.array([0.0, 1.0, 0.0]) - axis[1] * axis
    ap /= np.linalg.norm(ap)
    return pts[i], np.vstack([np.cross(ap, axis), ap, axis])


def _section(sample, s_frac: float):
    """Cross-section of the lumen mesh normal to the trachea at s_frac (manifold3d slice)."""
    origin, rot = _frame(sample, s_frac)
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = -rot @ origin
    return sample.lumen.transformed(m).to_manifold().slice(0.0)


def _inside(mesh: TriMesh, points: np.ndarray) -> np.ndarray:
    """Point-in-solid by ray parity (manifold3d ray casts, an oblique direction)."""
    solid = mesh.to_manifold()
    d = np.array([0.5773, 0.5774, 0.5775]) * 1000.0
    return np.array([len(solid.ray_cast(tuple(p), tuple(p + d))) % 2 == 1 for p in points])


def test_closed_outward_single_solid(normal):
    mesh = normal.lumen
    assert mesh.is_watertight()
    solid = mesh.to_manifold()
    assert len(solid.decompose()) == 1
    assert solid.genus() == 0
    assert mesh.volume() > 2000.0  # mm3: trachea alone is ~pi * 4^2 * 50 = 2500
    # outward: normals at the vertex farthest along +x point along +x
    far = np.argmax(mesh.triangles[:, :, 0].max(axis=1))
    assert mesh.face_normals()[far, 0] > 0.5


def test_flat_cut_at_trachea_top(normal):
    top = np.asarray(normal.truth["trachea"]["top"])
    up = np.asarray(normal.truth["trachea"]["axis"])
    mesh = normal.lumen
    height = (mesh.vertices - top) @ up
    assert height.max() < 1e-4  # truth is rounded to 1e-6 mm
    on_cap = np.abs(mesh.face_normals() @ up) > 0.999
    cap_area = mesh.face_areas()[on_cap].sum()
    assert 35.0 < cap_area < 65.0  # an ellipse of 3.75 x 4.15 mm: 49 mm2


def test_trachea_radius_and_length_from_mesh(normal):
    section = _section(normal, 0.3)
    radius = np.sqrt(section.area() / np.pi)
    assert 3.6 < radius < 4.3
    # length: from the top cut down to where the section splits in two (the carina crest)
    origin, rot = _frame(normal, 0.0)
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = -rot @ origin
    solid = normal.lumen.transformed(m).to_manifold()
    depth = next(d for d in np.arange(30.0, 70.0, 0.25) if len(solid.slice(-d).decompose()) >= 2)
    assert 45.0 < depth < 60.0


def test_triangle_count_tracks_target():
    mesh = make_sample(SampleParams(target_triangles=60_000)).lumen
    assert 45_000 < mesh.n_faces < 75_000


@pytest.mark.slow
def test_default_size_in_range():
    sample = make_sample(SampleParams())
    assert 100_000 <= sample.lumen.n_faces <= 300_000
    assert sample.lumen.is_watertight()


def test_tree_anatomy(normal):
    branches = normal.truth["branches"]
    names = {b["name"]: b for b in branches}
    assert LOBAR <= set(names)
    assert sum(b["lobar"] for b in branches) == 5
    ids = [b["id"] for b in branches]
    assert all(b["parent"] in ids or b["parent"] == -1 for b in branches)
    assert all(b["parent"] < b["id"] for b in branches)  # parents first
    # left main bronchus longer and more horizontal than the right
    axis_down = -np.asarray(normal.truth["trachea"]["axis"])

    def angle(b):
        p = np.asarray(b["points"])
        d = (p[-1] - p[0]) / np.linalg.norm(p[-1] - p[0])
        return np.degrees(np.arccos(d @ axis_down))

    assert names["LMB"]["length_mm"] > 1.8 * names["RMB"]["length_mm"]
    assert 25.0 < angle(names["RMB"]) < angle(names["LMB"]) < 60.0
    # radii taper by generation
    by_gen: dict[int, list[float]] = {}
    for b in branches:
        by_gen.setdefault(b["generation"], []).append(b["radius_mm"])
    means = [np.mean(by_gen[g]) for g in sorted(by_gen)]
    assert all(a > b for a, b in zip(means, means[1:]))


def test_branches_out_of_main_plane(normal):
    pts = np.vstack(normal.polylines)
    centered = pts - pts.mean(axis=0)
    normal_vec = np.linalg.svd(centered, full_matrices=False)[2][2]
    out = []
    for pl in normal.polylines:
        d = (pl[-1] - pl[0]) / np.linalg.norm(pl[-1] - pl[0])
        out.append(np.degrees(np.arcsin(abs(d @ normal_vec))))
    assert sum(a > 30.0 for a in out) >= 3


def test_centerline_inside_lumen(normal):
    pts = np.vstack(normal.polylines)
    assert _inside(normal.lumen, pts).all()
    # and the blind ends are capped beyond the last centerline point, not at it
    parents = {b["parent"] for b in normal.truth["branches"]}
    for b in normal.truth["branches"]:
        if b["id"] not in parents:
            p = np.asarray(b["points"])
            d = (p[-1] - p[-2]) / np.linalg.norm(p[-1] - p[-2])
            beyond = p[-1] + 0.5 * b["radius_mm"] * d
            assert _inside(normal.lumen, beyond[None])[0], b["name"]
            assert not _inside(normal.lumen, (p[-1] + 2.0 * b["radius_mm"] * d)[None])[0]


def test_malacia_flattens_trachea(normal, malacic):
    def ap_lat(sample):
        (x0, y0), (x1, y1) = (np.asarray(v) for v in _bounds(_section(sample, 0.8)))
        return (y1 - y0) / (x1 - x0)

    r_normal, r_malacia = ap_lat(normal), ap_lat(malacic)
    assert 0.8 < r_normal < 1.0
    assert r_malacia < 0.6
    assert malacic.lumen.volume() < normal.lumen.volume()


def _bounds(section):
    b = section.bounds()  # (xmin, ymin, xmax, ymax)
    return (b[0], b[1]), (b[2], b[3])


def test_write_is_deterministic(tmp_path):
    params = SampleParams(seed=3, target_triangles=15_000)
    digests = []
    for run in ("a", "b"):
        paths = write_sample(tmp_path / run, params)
        assert sorted(paths) == ["centerline.csv", "centerline.igs", "lumen.stl", "truth.json"]
        digests.append({k: hashlib.sha256(p.read_bytes()).hexdigest() for k, p in paths.items()})
    assert digests[0] == digests[1]
    other = write_sample(tmp_path / "c", SampleParams(seed=4, target_triangles=15_000))
    assert hashlib.sha256(other["lumen.stl"].read_bytes()).hexdigest() != digests[0]["lumen.stl"]
    truth = json.loads((tmp_path / "a" / "truth.json").read_text())
    csv = np.loadtxt(tmp_path / "a" / "centerline.csv", delimiter=",", skiprows=1)
    assert (tmp_path / "a" / "centerline.csv").read_text().startswith("x,y,z,branch\n")
    assert len(csv) == sum(len(b["points"]) for b in truth["branches"])
    assert set(csv[:, 3].astype(int)) == {b["id"] for b in truth["branches"]}
    stl = (tmp_path / "a" / "lumen.stl").read_bytes()
    assert int.from_bytes(stl[80:84], "little") == truth["mesh"]["triangles"]


def test_iges_curves_read_back(tmp_path, normal):
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.GCPnts import GCPnts_AbscissaPoint
    from OCP.IGESControl import IGESControl_Reader
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    from moldtools.core.io.iges_write import write_iges_curves

    path = tmp_path / "c.igs"
    write_iges_curves(path, normal.polylines, kind="cubic")
    entities = [ln[:8].strip() for ln in path.read_text().splitlines() if ln[72:73] == "D"][::2]
    assert entities.count("126") == len(normal.polylines)
    reader = IGESControl_Reader()
    reader.ReadFile(str(path))
    reader.TransferRoots()
    exp = TopExp_Explorer(reader.OneShape(), TopAbs_EDGE)
    lengths = []
    while exp.More():
        lengths.append(GCPnts_AbscissaPoint.Length_s(BRepAdaptor_Curve(TopoDS.Edge_s(exp.Current()))))
        exp.Next()
    expected = sorted(b["length_mm"] for b in normal.truth["branches"])
    assert np.allclose(sorted(lengths), expected, rtol=1e-3)


def test_cli_writes_files(tmp_path, capsys):
    out = tmp_path / "sample"
    assert main(["sample", str(out), "--seed", "1", "--malacia", "--triangles", "15000"]) == 0
    printed = capsys.readouterr().out
    assert "triangles" in printed and "volume" in printed
    for name in ("lumen.stl", "centerline.csv", "centerline.igs", "truth.json"):
        assert (out / name).stat().st_size > 0
    truth = json.loads((out / "truth.json").read_text())
    assert truth["params"] == {"seed": 1, "malacia": True, "target_triangles": 15000}
    assert truth["trachea"]["ap_lat_ratio_lower_half"] < 0.6


def test_bad_input(tmp_path, capsys):
    assert main(["sample", str(tmp_path / "x"), "--triangles", "5"]) == 2
    assert capsys.readouterr().err.startswith("error: ")
    assert not (tmp_path / "x").exists()
    assert main(["sample", str(tmp_path / "x"), "--seed", "-1"]) == 2
    assert "seed" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(InputError):
        write_sample(blocker, SampleParams(target_triangles=15_000))
