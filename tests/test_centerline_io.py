"""Centerline readers, on files the project did not write (tests/data/centerline/PROVENANCE.md,
shared/data), plus the encodings VTK's own writer produces from the real VMTK file."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from conftest import LIDC, SHARED
from moldtools.core.errors import InputError
from moldtools.core.io.centerline_io import read_centerline

DATA = Path(__file__).resolve().parent / "data" / "centerline"
INCH = 25.4
LIDC_CSV = LIDC / "LIDC0066_centerline_mm.csv"
LIDC_VTK = LIDC / "LIDC0066_centerline_mm.vtk"
SLICER = SHARED / "data" / "formats" / "slicer_vmtk_network_curve.mrk.json"


def _csv_rows() -> list[dict]:
    with open(LIDC_CSV, newline="") as fh:
        return list(csv.DictReader(fh))


def _near(points: np.ndarray, target, tol: float) -> bool:
    return bool(np.linalg.norm(points - np.asarray(target, dtype=float), axis=1).min() <= tol)


# --- CSV ----------------------------------------------------------------------------------------
@pytest.mark.shared_data
def test_lidc_csv_branches_parents_radii():
    raw = read_centerline(LIDC_CSV)
    rows = _csv_rows()
    assert len(raw.polylines) == 61 and raw.n_points == len(rows) == 748
    assert raw.branch_ids == list(range(61))
    parents = {int(r["branch_id"]): int(r["parent_id"]) for r in rows}
    assert raw.parent_ids == [parents[b] for b in raw.branch_ids]
    first = rows[0]
    assert np.allclose(raw.polylines[0][0], [float(first[k]) for k in ("x_mm", "y_mm", "z_mm")])
    assert raw.radii[0][0] == pytest.approx(float(first["radius_mm"]))
    # the file's points run from the parent junction outwards
    for b, p in zip(raw.branch_ids, raw.parent_ids):
        if p >= 0:
            assert np.allclose(raw.polylines[b][0], raw.polylines[p][-1])


@pytest.mark.shared_data
def test_csv_plain_and_variants(tmp_path):
    raw = read_centerline(LIDC_CSV)
    pts = np.vstack(raw.polylines[:3])
    ids = np.repeat([7, 3, 9], [len(p) for p in raw.polylines[:3]])
    no_header = tmp_path / "plain.csv"
    no_header.write_text("".join(f"{x},{y},{z},{b}\n" for (x, y, z), b in zip(pts, ids)))
    got = read_centerline(no_header)
    assert got.branch_ids == [7, 3, 9]
    for a, b in zip(got.polylines, raw.polylines[:3]):
        assert np.allclose(a, b)
    # semicolon, header in other words, rows shuffled but with a point index
    order = np.random.default_rng(1).permutation(len(pts))
    index = np.concatenate([np.arange(len(p)) for p in raw.polylines[:3]])
    semi = tmp_path / "semi.txt"
    semi.write_text("Branch;X;Y;Z;point_index\n" + "".join(
        f"{ids[i]};{pts[i, 0]};{pts[i, 1]};{pts[i, 2]};{index[i]}\n" for i in order))
    got = read_centerline(semi)
    assert sorted(got.branch_ids) == [3, 7, 9]
    for b, line in zip(got.branch_ids, got.polylines):
        k = [7, 3, 9].index(b)
        assert np.allclose(line, raw.polylines[k])
    # x,y,z only: one polyline
    xyz = tmp_path / "xyz.csv"
    xyz.write_text("x,y,z\n" + "".join(f"{x} ,{y}, {z}\n" for x, y, z in raw.polylines[0]))
    got = read_centerline(xyz)
    assert len(got.polylines) == 1 and np.allclose(got.polylines[0], raw.polylines[0])


# --- VTK legacy and XML -------------------------------------------------------------------------
@pytest.mark.shared_data
def test_lidc_vtk_matches_csv():
    vtk = read_centerline(LIDC_VTK)
    csv_raw = read_centerline(LIDC_CSV)
    assert vtk.branch_ids == csv_raw.branch_ids
    assert len(vtk.polylines) == 61
    for a, b, ra, rb in zip(vtk.polylines, csv_raw.polylines, vtk.radii, csv_raw.radii):
        assert np.allclose(a, b, atol=1e-3)
        assert np.allclose(ra, rb, atol=1e-3)


def test_vmtk_vtp_zlib():
    raw = read_centerline(DATA / "aorta-centerline.vtp")
    assert len(raw.polylines) == 2
    assert raw.n_points == 408  # 409 in the file, its first two points are the same
    assert np.allclose(raw.polylines[0][0], raw.polylines[1][0])  # both start at the inlet
    radii = np.concatenate(raw.radii)
    assert radii.min() == pytest.approx(2.7758680852, abs=1e-6)
    assert radii.max() == pytest.approx(7.5780218521, abs=1e-6)
    pts = np.vstack(raw.polylines)
    assert pts.min(axis=0) == pytest.approx([210.20038, 101.31447, 21.673107], abs=1e-4)


@pytest.mark.parametrize("mode", ["ascii", "binary", "appended-raw", "appended-base64"])
def test_vtp_encodings(tmp_path, mode):
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader, vtkXMLPolyDataWriter

    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(DATA / "aorta-centerline.vtp"))
    reader.Update()
    writer = vtkXMLPolyDataWriter()
    writer.SetInputData(reader.GetOutput())
    out = tmp_path / f"{mode}.vtp"
    writer.SetFileName(str(out))
    writer.SetCompressorTypeToNone()
    if mode == "ascii":
        writer.SetDataModeToAscii()
    elif mode == "binary":
        writer.SetDataModeToBinary()
    else:
        writer.SetDataModeToAppended()
        writer.SetEncodeAppendedData(mode.endswith("base64"))
    assert writer.Write() == 1
    head = out.read_bytes()[:4000]
    assert (b'format="ascii"' in head) == (mode == "ascii")
    assert (b'format="appended"' in head) == mode.startswith("appended")
    want = read_centerline(DATA / "aorta-centerline.vtp")
    got = read_centerline(out)
    assert len(got.polylines) == 2
    for a, b in zip(got.polylines, want.polylines):
        assert np.allclose(a, b, atol=1e-4)


@pytest.mark.shared_data
def test_legacy_vtk_binary(tmp_path):
    from vtkmodules.vtkIOLegacy import vtkPolyDataReader, vtkPolyDataWriter

    reader = vtkPolyDataReader()
    reader.SetFileName(str(LIDC_VTK))
    reader.Update()
    writer = vtkPolyDataWriter()
    writer.SetInputData(reader.GetOutput())
    out = tmp_path / "binary.vtk"
    writer.SetFileName(str(out))
    writer.SetFileTypeToBinary()
    assert writer.Write() == 1
    assert b"BINARY" in out.read_bytes()[:200]
    got = read_centerline(out)
    want = read_centerline(LIDC_VTK)
    assert got.branch_ids == want.branch_ids
    for a, b in zip(got.polylines, want.polylines):
        assert np.allclose(a, b, atol=1e-4)


# --- Slicer markups -----------------------------------------------------------------------------
@pytest.mark.shared_data
def test_slicer_lps_to_ras_and_radius():
    raw = read_centerline(SLICER)
    doc = json.loads(SLICER.read_text())
    lps = np.array([cp["position"] for cp in doc["markups"][0]["controlPoints"]])
    assert len(raw.polylines) == 1 and len(raw.polylines[0]) == 5
    assert np.allclose(raw.polylines[0], lps * [-1, -1, 1])
    assert raw.polylines[0][0] == pytest.approx([11.895425796508789, 155.7244415283203, -172.2557830810547])
    assert raw.radii[0] == pytest.approx([8.228440338726596, 8.228440338726596, 8.03511792345997,
                                          7.973094500197515, 7.973094500197515])


@pytest.mark.shared_data
def test_slicer_ras_kept(tmp_path):
    doc = json.loads(SLICER.read_text())
    doc["markups"][0]["coordinateSystem"] = "RAS"
    path = tmp_path / "ras.mrk.json"
    path.write_text(json.dumps(doc))
    raw = read_centerline(path)
    lps = np.array([cp["position"] for cp in doc["markups"][0]["controlPoints"]])
    assert np.allclose(raw.polylines[0], lps)


# --- IGES (OCCT), all in inches except IGESio's file ------------------------------------------
def test_iges_106_copious_data_inches():
    raw = read_centerline(DATA / "106-012.igs")
    assert len(raw.polylines) == 1
    line = raw.polylines[0]
    corners = np.array([[15.5, 14.5, 0.0], [15.75, 15.0, 1.0], [16.0, 14.75, 2.0],
                        [16.5, 15.5, 3.0]]) * INCH
    assert np.allclose(line[0], corners[0]) and np.allclose(line[-1], corners[-1])
    for c in corners:
        assert _near(line, c, 1e-6)
    steps = np.linalg.norm(np.diff(line, axis=0), axis=1)
    assert steps.max() <= 0.25 + 1e-9  # sampled along the curve


def test_iges_110_lines():
    raw = read_centerline(DATA / "f110x.igs")
    ends = sorted((tuple(np.round(p[0], 4)), tuple(np.round(p[-1], 4))) for p in raw.polylines)
    assert len(raw.polylines) == 2
    want = sorted([
        (tuple(np.round(np.array([2.3321, 2.9549, 0.0]) * INCH, 4)),
         tuple(np.round(np.array([0.8321, 0.9549, 0.0]) * INCH, 4))),
        (tuple(np.round(np.array([4.099, 2.2049, 0.0]) * INCH, 4)),
         tuple(np.round(np.array([5.224, 1.2049, 0.0]) * INCH, 4))),
    ])
    assert ends == want


def test_iges_112_parametric_spline():
    raw = read_centerline(DATA / "112-000.igs")
    assert len(raw.polylines) == 1
    line = raw.polylines[0]
    # the segments' start points (coefficient A of each segment); the file's segments do not
    # quite join (segment 1 ends at y = 7.750925 in, segment 2 starts at 7.75), and OCCT's
    # conversion to B-splines moves the joints by up to 0.08 mm
    knots = np.array([[3, 8], [3.75, 7.75], [4, 7.5], [4, 7.25], [3.75, 7], [3.5, 7],
                      [3.25, 7.25], [3.25, 7.5]]) * INCH
    for k in knots:
        assert _near(line[:, :2], k, 0.1)
    assert np.allclose(line[0, :2], knots[0], atol=1e-3)
    assert np.allclose(line[:, 2], 0.0)


def test_iges_126_rational_bspline():
    raw = read_centerline(DATA / "126-000.igs")
    line = raw.polylines[0]
    assert np.allclose(line[0], [7 * INCH, 7 * INCH, 0], atol=1e-6)
    assert np.allclose(line[-1], [8 * INCH, 7 * INCH, 0], atol=1e-6)
    ctrl = np.array([[7, 7], [7.01111, 7.15385], [7.03333, 7.46154], [6.86667, 8.15385],
                     [7.5, 7.92308], [8.13333, 8.15385], [7.96667, 7.46154], [7.98889, 7.15385],
                     [8, 7]]) * INCH
    lo, hi = ctrl.min(axis=0), ctrl.max(axis=0)  # a B-spline stays in its control hull
    assert (line[:, :2] >= lo - 1e-6).all() and (line[:, :2] <= hi + 1e-6).all()
    assert line[:, 1].max() > 7.5 * INCH  # and bulges towards the upper control points


def test_iges_igesio_mixed_with_transforms():
    raw = read_centerline(DATA / "sample_curves.igs")
    assert len(raw.polylines) == 10
    ends = [(np.round(p[0], 6), np.round(p[-1], 6)) for p in raw.polylines]

    def has(a, b):
        return any((np.allclose(s, a) and np.allclose(e, b)) or (np.allclose(s, b) and np.allclose(e, a))
                   for s, e in ends)

    assert has([-4, -4, 0], [4, 4, 0])  # 126
    assert has([4, -1, 0], [5, 1, 0])  # 110 under a 124 translation by 4
    assert has([3, 0, 1], [-1, 2, 0])  # 106 form 12, 3D
    assert has([8, 0, 1], [4, 2, 0])  # the same 106 under a 124 translation by 5
    spline = next(p for p in raw.polylines if np.allclose(p[0], [-4, -4, 0]))
    assert 1.5 < spline[:, 2].max() < 3.5  # pulled up by its control point at z = 3.5


# --- bad input ----------------------------------------------------------------------------------
@pytest.mark.parametrize("name,content,words", [
    ("garbage.igs", "this is not an IGES file\n" * 3, "IGES"),
    ("empty.csv", "", "empty"),
    ("text.csv", "x,y,z\n1,2,three\n", "numeric"),
    ("cols.csv", "1 2\n3 4\n", "columns"),
    ("nomarkups.json", '{"a": 1}', "markups"),
    ("points.mrk.json", '{"markups": [{"type": "Fiducial", "controlPoints": []}]}', "not a curve"),
    ("broken.json", '{"markups": [', "JSON"),
    ("truncated.vtp", '<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1">\n<PolyData>',
     "VTK"),
    ("surface.vtk", "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n"
                    "0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 2\n", "LINES"),
    ("grid.vtk", "# vtk DataFile Version 3.0\nx\nASCII\nDATASET STRUCTURED_POINTS\n"
                 "DIMENSIONS 1 1 1\nORIGIN 0 0 0\nSPACING 1 1 1\n", "POLYDATA"),
    ("one.csv", "1,2,3\n1,2,3\n", "distinct points"),
    ("lumen.stl", "solid x\nendsolid x\n", "format"),
])
def test_bad_files(tmp_path, name, content, words):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(InputError) as err:
        read_centerline(path)
    msg = err.value.message()
    assert name in msg and "fix:" in msg and words.lower() in msg.lower()


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_centerline(tmp_path / "nope.csv")
