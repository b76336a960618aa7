"""LIDC0066 gen0-4 made child-sized in real freecadcmd (issue 10's App-side test: a project
built from it and recomputed): imported at scale 0.6, designed through the document objects
with the searches bounded (12 assembly cuts, no merging: CI's time; with the defaults the
headless design passes every check, measured at 4f4ad28 in 358 s), and exported. Every part
comes off the cast and the parts fill the body; the assembly's failures are the only ones
allowed; the objects hold what the design made."""

from __future__ import annotations

import pytest

from conftest import LIDC
from fc.freecad_process import run_freecad
from moldtools.core.design_params import DesignParams

pytestmark = [pytest.mark.freecad, pytest.mark.slow, pytest.mark.shared_data]
BOUNDED = {"max_unlock_cuts": 12, "merge_parts": False}


@pytest.fixture(scope="module")
def fc_run(tmp_path_factory):
    args = {"lumen": str(LIDC / "LIDC0066_airway_gen0-4_mm.stl"),
            "centerline": str(LIDC / "LIDC0066_centerline_mm.csv"), "params": BOUNDED}
    return run_freecad("app_lidc.py", args, tmp_path_factory.mktemp("fc-lidc"), timeout_s=1200)


@pytest.fixture(scope="module")
def run(fc_run):
    return fc_run.result


def test_no_traceback(fc_run):
    assert "Traceback" not in fc_run.log, fc_run.log[-3000:]


def test_imported_child_sized(run):
    lumen = run["lumen"]
    assert lumen["scale"] == 0.6
    # the mesh FreeCAD holds (float32) and the reported volume: the file's, sized by 0.6 cubed
    assert lumen["mesh_volume"] == pytest.approx(0.6**3 * lumen["file_volume"], rel=1e-4)
    assert lumen["volume"] == pytest.approx(0.6**3 * lumen["file_volume"], rel=1e-6)


def test_every_part_comes_off_the_cast_and_the_parts_fill_the_body(run):
    d = run["design"]
    assert set(d["failures"]) <= set(d["assembly_failures"]), d["failures"]
    # cast with the trachea up: air trapped before the vents, none after
    assert d["trapped_before"] > 0.0 and d["trapped_after"] == 0.0
    assert d["volume_rel_error"] <= 1e-4
    assert d["min_wall"] >= 2.0 - 0.05
    assert d["demolded"] == sorted(d["parts"]) and d["min_clearance"] >= 0.8 - 0.05
    assert d["sources"].count("refinement") <= DesignParams().max_extra_cuts
    assert d["sources"].count("assembly") <= BOUNDED["max_unlock_cuts"]
    assert d["merges"] == 0
    assert len(d["parts"]) >= 20  # 34 critical edges
    for name, p in d["parts"].items():
        assert p["watertight"] and p["pieces"] == 1 and p["has_pull"], name
    # extra cuts leave no crumbs
    assert all(d["parts"][n]["volume"] >= DesignParams().min_extra_part_mm3
               for n in d["made_by_extra_cuts"] if n in d["parts"])


def test_the_objects_hold_the_design(run):
    assert run["touched"] == []
    assert all(not s["touched"] for s in run["steps"].values())
    parts, objects = run["design"]["parts"], run["objects"]
    assert sorted(objects) == sorted(parts)
    for name, o in objects.items():
        assert o["watertight"] and o["fc_solid"] and o["has_pull"], name
        assert o["volume"] == pytest.approx(parts[name]["volume"], rel=1e-6), name
    assert run["checks_object"]["failures"] == run["design"]["failures"]
    assert run["checks_object"]["passed"] == (not run["design"]["failures"])


def test_export_writes_every_part(run):
    files, parts = run["export"]["files"], sorted(run["design"]["parts"])
    assert {f"part_{n}.stl" for n in parts} | {"core.stl", "tbt_part.stl", "mold.3mf", "report.json"} <= set(files)
    assert run["export"]["report_parts"] == parts
