"""Lumen and Centerline objects in real freecadcmd: import LIDC0066, save, reopen, compare."""

from __future__ import annotations

import json

import pytest

from conftest import LIDC, SHARED
from fc.freecad_process import run_freecad

pytestmark = pytest.mark.freecad


@pytest.fixture(scope="module")
def sample(tmp_path_factory) -> dict:
    from moldtools.core.sample import SampleParams, write_sample

    files = write_sample(tmp_path_factory.mktemp("sample"), SampleParams())
    return {"files": {k: str(v) for k, v in files.items()},
            "truth": json.loads(files["truth.json"].read_text())}


@pytest.fixture(scope="module")
def airway(tmp_path_factory, sample):
    files = sample["files"]
    args = {
        "sample": {"lumen": files["lumen.stl"],
                   "centerlines": {"igs": files["centerline.igs"], "csv": files["centerline.csv"]}},
        "lumen": str(LIDC / "LIDC0066_airway_gen0-4_mm.stl"),
        "centerlines": {"csv": str(LIDC / "LIDC0066_centerline_mm.csv"),
                        "vtk": str(LIDC / "LIDC0066_centerline_mm.vtk")},
        "bad_lumen": str(SHARED / "data" / "bad" / "trachea_patch_open_cm.stl.gz"),
    }
    return run_freecad("app_airway.py", args, tmp_path_factory.mktemp("fc-app")).result


@pytest.mark.shared_data
def test_lumen_object(airway):
    b = airway["before"]
    assert b["lumen_type"] == "Mesh::FeaturePython" and b["lumen_proxy"] == "LumenProxy"
    assert b["facets"] == b["triangles"] == b["report"]["triangles"] == 44_316  # data README
    assert b["watertight"] and b["mesh_solid"] and b["units"] == "mm"
    assert b["volume"] == pytest.approx(57_000, rel=0.01)  # 57.0 mL (data README)
    assert b["mesh_volume"] == pytest.approx(b["volume"], rel=1e-4)
    assert b["lumen_editor_modes"] == {"Triangles": ["ReadOnly"], "Volume": ["ReadOnly"], "Watertight": ["ReadOnly"]}


@pytest.mark.shared_data
def test_centerline_object(airway):
    b = airway["before"]
    tree = json.loads(b["tree_json"])
    assert b["centerline_type"] == "Part::FeaturePython" and b["centerline_proxy"] == "CenterlineProxy"
    assert b["branch_count"] == len(tree["branches"]) == b["wires"]
    assert 5 <= b["branch_count"] <= 61  # gen0-4 of the 61-branch skeleton, beyond-mesh parts trimmed
    assert b["max_generation"] == max(br["generation"] for br in tree["branches"])
    assert b["root"] == pytest.approx(tree["root_point"])
    # one polyline per branch, one edge per segment
    assert b["wire_vertex_counts"] == [len(br["points"]) for br in tree["branches"]]
    assert b["edges"] == sum(len(br["points"]) - 1 for br in tree["branches"])
    assert b["bifurcations"] >= 1 and b["endpoints"] == sum(1 for br in tree["branches"] if not br["children"])
    assert b["linked_lumen"] is not None
    assert b["editor_modes"]["BranchCount"] == ["ReadOnly"] and b["editor_modes"]["Root"] == ["ReadOnly"]
    assert "Hidden" in b["editor_modes"]["TreeJson"]


@pytest.mark.shared_data
def test_csv_and_vtk_give_the_same_tree(airway):
    imports = airway["imports"]
    assert imports["csv"]["branches"] == imports["vtk"]["branches"] == airway["before"]["branch_count"]


@pytest.mark.slow
@pytest.mark.shared_data
def test_sample_iges_and_csv(airway, sample):
    """The built-in sample (~200k triangles), its IGES curves read by OCP inside FreeCAD."""
    n_true = len(sample["truth"]["branches"])
    for fmt in ("igs", "csv"):
        r = airway["sample"][fmt]
        assert r["facets"] == r["triangles"] and 100_000 <= r["triangles"] <= 300_000
        assert r["branches"] == n_true, fmt
        assert r["max_generation"] == max(b["generation"] for b in sample["truth"]["branches"])
    assert airway["sample"]["igs"]["root"] == pytest.approx(airway["sample"]["csv"]["root"], abs=0.5)


@pytest.mark.shared_data
def test_bad_input_is_refused_before_anything_is_added(airway):
    assert airway["bad_input"] is not None and "trachea_patch_open_cm.stl.gz" in airway["bad_input"]
    assert "Traceback" not in airway["bad_input"]
    assert airway["objects_after_bad_input"] == 0


@pytest.mark.shared_data
def test_reopened_document_is_intact(airway):
    before, after = airway["before"], airway["after"]
    for key in ("tree_json", "branch_count", "bifurcations", "endpoints", "points", "max_generation",
                "root", "wires", "edges", "wire_vertex_counts", "facets", "triangles", "volume",
                "watertight", "lumen_proxy", "centerline_proxy", "linked_lumen", "editor_modes"):
        assert after[key] == before[key], key
    assert after["shape_length"] == pytest.approx(before["shape_length"], rel=1e-12)
    assert after["mesh_volume"] == pytest.approx(before["mesh_volume"], rel=1e-9)
    # "Warnings" was removed before saving (an older file): onDocumentRestored adds it back
    # (empty, read-only) and the next recompute fills it again
    assert after["warnings"] == [] and after["warnings_mode"] == ["ReadOnly"]


@pytest.mark.shared_data
def test_recompute_after_reopen(airway):
    r = airway["after_recompute"]
    assert r["valid"] and r["edges"] == airway["before"]["edges"]
    assert r["branch_count"] == airway["before"]["branch_count"]
    assert r["warnings"] == airway["before"]["warnings"]


@pytest.mark.shared_data
def test_trimmed_beyond_mesh_is_reported(airway):
    # the LIDC centerline covers more generations than the gen0-4 mesh (data README)
    assert airway["before"]["warnings"]
