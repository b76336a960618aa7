"""Lumen validation: figures of the real LIDC0066 surfaces, safe repairs reported, open,
multi-shell and wrongly scaled surfaces refused with one clear message each."""

from __future__ import annotations

import json

import manifold3d as m3d
import numpy as np
import pytest

from conftest import LIDC, SHARED
from moldtools.core.errors import InputError
from moldtools.core.io.mesh_io import read_mesh, write_stl
from moldtools.core.geometry.lumen import _crossing_pairs, check_units, count_self_intersections, load_lumen, validate_lumen
from moldtools.core.geometry.mesh import TriMesh

GEN04 = LIDC / "LIDC0066_airway_gen0-4_mm.stl"
FULL = LIDC / "LIDC0066_airway_full_mm.stl"
OPEN_CM = SHARED / "data" / "bad" / "trachea_patch_open_cm.stl.gz"


def sphere(radius: float, center=(0.0, 0.0, 0.0), segments: int = 48) -> TriMesh:
    return TriMesh.from_manifold(m3d.Manifold.sphere(radius, segments).translate(tuple(center)))


@pytest.fixture(scope="module")
def gen04() -> TriMesh:
    return read_mesh(GEN04)


def refusal(path, units=None) -> InputError:
    with pytest.raises(InputError) as exc:
        load_lumen(path, units)
    assert str(path) in exc.value.message() and exc.value.fix
    return exc.value


@pytest.mark.shared_data
def test_lidc_gen04_report():
    mesh, rep = load_lumen(GEN04)
    assert rep.triangles == 44_316 and rep.vertices == 22_160
    assert rep.watertight and rep.components == 1 and rep.genus == 0
    assert rep.volume_mm3 == pytest.approx(57_006, abs=5)  # 57.0 mL
    np.testing.assert_allclose(np.subtract(rep.bbox_mm[1], rep.bbox_mm[0]), [102.6, 91.5, 215.5], atol=0.1)
    assert rep.orientation == "outward" and rep.repairs == []
    assert rep.self_intersections == 0
    assert rep.units == "mm" and rep.scale == 1.0
    json.dumps(rep.to_dict())
    mesh.to_manifold()  # usable by the booleans downstream


@pytest.mark.shared_data
def test_lidc_full_report():
    _, rep = load_lumen(FULL)
    assert rep.triangles == 59_364 and rep.genus == 2  # two small loops in the real tree
    assert rep.volume_mm3 == pytest.approx(61_968, abs=5)
    assert rep.self_intersections == 0 and rep.components == 1


@pytest.mark.shared_data
def test_real_open_centimetre_trachea_says_both():
    err = refusal(OPEN_CM)
    msg = err.message()
    assert "open" in msg and "1 boundary loop" in msg
    assert "not in mm: the largest extent 8.934 mm is too small" in msg and "read as cm it is 89.34 mm" in msg
    assert "--units cm" in err.fix and "close the holes" in err.fix
    err = refusal(OPEN_CM, "cm")  # the right units do not make it closed
    assert "open" in err.message() and "--units" not in err.message()


@pytest.mark.shared_data
def test_inverted_mesh_repaired_and_reported(tmp_path, gen04):
    write_stl(tmp_path / "inv.stl", TriMesh(gen04.vertices, gen04.faces[:, ::-1]))
    mesh, rep = load_lumen(tmp_path / "inv.stl")
    assert rep.orientation == "inward"
    assert any("inside-out" in r for r in rep.repairs)
    assert mesh.volume() == pytest.approx(57_006, abs=5) and mesh.is_watertight()


@pytest.mark.shared_data
def test_mixed_winding_made_consistent(tmp_path, gen04):
    faces = gen04.faces.copy()
    flip = np.random.default_rng(0).choice(len(faces), 5000, replace=False)
    faces[flip] = faces[flip, ::-1]
    write_stl(tmp_path / "mixed.stl", TriMesh(gen04.vertices, faces))
    mesh, rep = load_lumen(tmp_path / "mixed.stl")
    assert rep.orientation == "mixed"
    assert mesh.is_watertight() and mesh.volume() == pytest.approx(57_006, abs=5)
    assert any("consistent" in r for r in rep.repairs)
    assert (mesh.face_normals() * gen04.face_normals()).sum(axis=1).min() > 0.99  # all outward again


def test_duplicate_and_degenerate_faces_dropped():
    s = sphere(20.0)
    nv = len(s.vertices)
    faces = s.faces.copy()
    for i in range(10):  # split vertex i: one of its faces uses a copy (as OBJ/PLY exporters do)
        f = np.flatnonzero((faces == i).any(axis=1))[0]
        faces[f][faces[f] == i] = nv + i
    v = np.vstack([s.vertices, s.vertices[:10]])
    faces = np.vstack([faces, s.faces[[0, 5]], [[0, 0, 1]]])
    assert not TriMesh(v, faces).is_watertight()
    mesh, rep = validate_lumen(TriMesh(v, faces))
    text = " ".join(rep.repairs)
    assert "merged 10 duplicate vertices" in text
    assert "dropped 1 degenerate" in text and "dropped 2 duplicate faces" in text
    assert rep.triangles == s.n_faces and mesh.is_watertight()
    assert mesh.volume() == pytest.approx(s.volume())


def test_two_disjoint_spheres_refused(tmp_path):
    a, b = sphere(20.0), sphere(8.0, (60, 0, 0), 24)
    two = TriMesh(np.vstack([a.vertices, b.vertices]), np.vstack([a.faces, b.faces + len(a.vertices)]))
    write_stl(tmp_path / "two.stl", two)
    err = refusal(tmp_path / "two.stl")
    assert "2 separate shells" in err.message()
    assert f"{a.n_faces:,} triangles" in err.message() and f"{b.n_faces:,} triangles" in err.message()
    assert "keep the largest shell" in err.fix


def test_non_manifold_fin_refused(tmp_path):
    s = sphere(20.0)
    a, b = s.faces[0, 0], s.faces[0, 1]
    fin = TriMesh(np.vstack([s.vertices, [[0, 0, 50]]]), np.vstack([s.faces, [[a, b, len(s.vertices)]]]))
    write_stl(tmp_path / "fin.stl", fin)
    msg = refusal(tmp_path / "fin.stl").message()
    assert "non-manifold" in msg and "open" in msg


def test_empty_file_refused(tmp_path):
    (tmp_path / "e.stl").write_bytes(b"")
    assert "empty" in refusal(tmp_path / "e.stl").message()


@pytest.mark.shared_data
def test_units_metres_and_centimetres(tmp_path, gen04):
    write_stl(tmp_path / "m.stl", TriMesh(gen04.vertices / 1000.0, gen04.faces))
    err = refusal(tmp_path / "m.stl")
    assert "too small" in err.message() and "read as m it is 215.5 mm" in err.message()
    assert "--units m" in err.fix
    mesh, rep = load_lumen(tmp_path / "m.stl", units="m")
    assert rep.scale == 1000.0 and rep.units == "m"
    assert rep.volume_mm3 == pytest.approx(57_006, rel=1e-4)
    # a mm file read as cm is refused too: never scale into an implausible size
    err = refusal(GEN04, "cm")
    assert "215.5 cm = 2155 mm is too large" in err.message() and "--units mm" in err.fix
    err = refusal(GEN04, "inch")
    assert "unknown units" in err.message()


def test_unit_thresholds():
    assert check_units(50.0, None) == (1.0, None)  # child trachea, mm
    assert check_units(250.0, None)[1] is None  # adult tree, mm
    assert "--units cm" in check_units(5.0, None)[1][1]  # 5 cm trachea
    assert "--units m" in check_units(0.2, None)[1][1]
    assert "rescale" in check_units(1.0, None)[1][1]  # neither 1 mm, 10 mm nor 1 m is an airway
    assert check_units(9000.0, None)[1][0].count("too large") == 1


@pytest.mark.shared_data
def test_self_intersections_found(gen04):
    s = sphere(20.0, segments=64)
    top = int(np.argmax(s.vertices[:, 2]))
    v = s.vertices.copy()
    v[top] = [1.3, 0.7, -30.0]  # pull the north pole through the south cap (off-axis: no degeneracy)
    n = count_self_intersections(TriMesh(v, s.faces))
    assert n >= 4  # each of the pole's 4 stretched faces crosses the south cap
    assert count_self_intersections(s) == 0


def test_self_intersection_candidates_complete():
    """On a crumpled sphere (many folds, triangle sizes spread) the KD-tree candidates find
    exactly what the all-pairs test finds."""
    s = sphere(20.0, segments=16)
    rng = np.random.default_rng(3)
    v = s.vertices * rng.uniform(0.6, 1.4, (len(s.vertices), 1)) + rng.normal(0, 5.0, s.vertices.shape)
    mesh = TriMesh(v, s.faces)
    i, j = np.triu_indices(mesh.n_faces, 1)
    normal = mesh.face_normals()
    offset = np.einsum("ij,ij->i", normal, mesh.triangles[:, 0])
    brute = int(_crossing_pairs(mesh, np.stack([i, j], axis=1), normal, offset, 1e-9).sum())
    assert brute > 20
    assert count_self_intersections(mesh) == brute


def test_marching_cubes_surface_has_no_self_intersections():
    from skimage.measure import marching_cubes

    x, y, z = np.mgrid[-20:20:0.5, -20:20:0.5, -30:30:0.5]
    field = np.minimum(np.hypot(x, y) - 6 + 0.5 * np.sin(z / 3), np.hypot(x - z / 3, y) - 4)
    field = np.maximum(field, np.abs(z) - 25)
    v, f, _, _ = marching_cubes(field, 0.0, spacing=(0.5, 0.5, 0.5))
    mesh, rep = validate_lumen(TriMesh(v, f))
    assert rep.self_intersections == 0 and rep.components == 1
    assert rep.triangles > 20_000
