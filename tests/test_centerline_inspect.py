"""load_case and `moldtools inspect` on LIDC0066 (gen0-4 mesh, full skeleton centerline)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import LIDC
from moldtools.cli import main
from moldtools.core.case import load_case
from moldtools.core.errors import InputError
from moldtools.core.io.centerline_io import read_centerline

MESH = LIDC / "LIDC0066_airway_gen0-4_mm.stl"
CSV = LIDC / "LIDC0066_centerline_mm.csv"
ROOT = [-1.34, 171.543, 465.5]


def _inspect(capfd, *args: str) -> tuple[int, str, str]:
    rc = main(["inspect", *map(str, args)])
    out, err = capfd.readouterr()
    return rc, out, err


@pytest.mark.shared_data
def test_inspect_lidc_csv(capfd):
    rc, out, err = _inspect(capfd, MESH, CSV)
    assert rc == 0, err
    doc = json.loads(out)  # stdout holds the JSON and nothing else
    lum, cl = doc["lumen"], doc["centerline"]
    assert {"triangles", "watertight", "volume_mm3", "bbox_mm"} <= set(lum)
    assert {"branches", "bifurcations", "endpoints", "root", "max_generation", "points"} <= set(cl)
    assert lum["triangles"] == 44316 and lum["watertight"] is True
    assert lum["volume_mm3"] == pytest.approx(57010, rel=2e-3)  # summary: 57.01 mL
    lo, hi = np.array(lum["bbox_mm"])
    assert hi - lo == pytest.approx([102.6, 91.5, 215.5], abs=0.1)
    assert cl["root"] == pytest.approx(ROOT)
    assert cl["bifurcations"] + 1 <= cl["endpoints"] <= 2 * cl["bifurcations"] + 1
    assert 12 <= cl["branches"] <= 21 and cl["max_generation"] <= 5
    assert any("beyond the lumen" in w for w in cl["warnings"])


@pytest.mark.shared_data
def test_inspect_iges_prints_only_json(capfd, tmp_path):
    """OCCT's messenger prints to stdout; inspect must keep stdout pure JSON."""
    from moldtools.core.io.iges_write import write_iges_curves

    igs = tmp_path / "lidc.igs"
    write_iges_curves(igs, read_centerline(CSV).polylines)
    rc, out, err = _inspect(capfd, MESH, igs, "--root=" + ",".join(map(str, ROOT)))
    assert rc == 0, err
    cl = json.loads(out)["centerline"]
    assert cl["root"] == pytest.approx(ROOT, abs=1e-3)
    with_csv = load_case(MESH, CSV).tree
    assert cl["branches"] == len(with_csv.branches)
    assert cl["endpoints"] == len(with_csv.endpoints)


@pytest.mark.shared_data
def test_units_cm_scale_lumen_and_centerline(tmp_path):
    from moldtools.core.io.mesh_io import read_mesh, write_stl

    mesh = read_mesh(MESH)
    mesh.vertices = mesh.vertices / 10.0
    write_stl(tmp_path / "cm.stl", mesh)
    raw = read_centerline(CSV)
    (tmp_path / "cm.csv").write_text("x,y,z,branch\n" + "".join(
        f"{x / 10},{y / 10},{z / 10},{b}\n" for b, line in zip(raw.branch_ids, raw.polylines)
        for x, y, z in line))
    case = load_case(tmp_path / "cm.stl", tmp_path / "cm.csv", units="cm")
    ref = load_case(MESH, CSV)
    assert case.lumen_report.scale == 10.0
    assert len(case.tree.branches) == len(ref.tree.branches)
    assert np.allclose(case.tree.root_point, ref.tree.root_point, atol=1e-3)
    assert case.tree.branches[0].radius_mm == pytest.approx(ref.tree.branches[0].radius_mm, rel=1e-3)


@pytest.mark.shared_data
def test_scale_makes_the_adult_airway_child_sized():
    ref = load_case(MESH, CSV)
    child = load_case(MESH, CSV, scale=0.6)
    # rel 1e-6: the design's lumen is float32 (as FreeCAD holds it), the scaled corners rounded
    assert child.lumen.volume() == pytest.approx(0.6**3 * ref.lumen.volume(), rel=1e-6)
    assert child.lumen_report.volume_mm3 == pytest.approx(0.6**3 * ref.lumen_report.volume_mm3, rel=1e-9)
    assert np.allclose(child.tree.root_point, 0.6 * ref.tree.root_point, atol=1e-6)
    # the tree is built against the scaled lumen: same branches, radii measured at 0.6x
    assert len(child.tree.branches) == len(ref.tree.branches)
    r_ref = np.array([b.radius_mm for b in ref.tree.branches])
    r_child = np.array([b.radius_mm for b in child.tree.branches])
    assert np.allclose(r_child, 0.6 * r_ref, rtol=0.05)


@pytest.mark.parametrize("scale", [0.0, -1.0, float("nan"), 50.0])
def test_nonsense_scale_is_refused_naming_the_fix(scale):
    with pytest.raises(InputError, match="scale factor") as err:
        load_case(MESH, CSV, scale=scale)
    assert "--scale 0.6" in str(err.value)


@pytest.mark.parametrize("name,text,words", [
    ("bad.csv", "x,y,z\n1,2,oops\n", "numeric"),
    ("bad.csv", "x,y,z\n0,0,0\n1,1,1\n2,2,2\n", "inside the lumen"),
    ("bad.vtp", '<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1">\n<PolyData>', "VTK"),
    ("bad.vtk", "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 5 float\n0 0 0\n",
     "LINES"),
    ("bad.igs", "not IGES at all\n" * 4, "IGES"),
])
@pytest.mark.shared_data
def test_inspect_bad_centerline(capfd, tmp_path, name, text, words):
    """One `error:` line on stderr (no VTK/OCCT chatter), nothing on stdout, exit 2."""
    bad = tmp_path / name
    bad.write_text(text)
    rc, out, err = _inspect(capfd, MESH, bad)
    assert rc == 2 and out == ""
    assert err.startswith("error: ") and err.count("\n") == 1
    assert name in err and words in err and "fix:" in err


def test_inspect_bad_root(capfd):
    with pytest.raises(SystemExit):
        main(["inspect", str(MESH), str(CSV), "--root", "1,2"])
    rc, out, err = _inspect(capfd, MESH, CSV, "--root", "0,0,0")
    assert rc == 2 and "root" in err
