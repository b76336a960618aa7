"""The MoldProject in real freecadcmd, on the sample (60k triangles): build and recompute,
move and turn one cutting plane, save/close/reopen/recompute, change the wall, export; what each
recompute ran, and the parts against the headless design (run_design)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fc.freecad_process import run_freecad
from moldtools.core.io.mesh_io import read_mesh

pytestmark = [pytest.mark.freecad, pytest.mark.slow]
OFFSET_MM = 1.5
TILT_DEG = 2.0
WALL_MM = 2.5
# objects before the cutting planes: an edit of a plane must not recompute them
UPSTREAM = {"Lumen", "Centerline", "SimplifiedCenterline", "MainPlane", "TBTPart", "MainBody", "CuttingMesh",
            "Criticality", "CuttingPlanes", "Core"}


@pytest.fixture(scope="module")
def fc_run(tmp_path_factory):
    from moldtools.core.sample import SampleParams, write_sample

    files = write_sample(tmp_path_factory.mktemp("sample"), SampleParams(target_triangles=60_000))
    args = {"lumen": str(files["lumen.stl"]), "centerline": str(files["centerline.csv"]),
            "offset_mm": OFFSET_MM, "tilt_deg": TILT_DEG, "wall_mm": WALL_MM}
    return run_freecad("app_project.py", args, tmp_path_factory.mktemp("fc-project"), timeout_s=900)


@pytest.fixture(scope="module")
def run(fc_run):
    return fc_run.result


def test_no_traceback(fc_run):
    assert "Traceback" not in fc_run.log, fc_run.log[-3000:]


def test_bad_parameter_refused_before_anything_is_added(run):
    assert "wall_mm" in run["bad_param"] and "fix" in run["bad_param"]
    assert run["objects_after_bad_param"] == 0


def test_one_object_per_step(run):
    steps = run["built"]["steps"]
    from moldtools.core.pipeline import STEP_NAMES

    assert list(steps) == list(STEP_NAMES)
    names = {k: v["name"] for k, v in steps.items()}
    assert names["frame"] == "MainPlane" and names["tbt"] == "TBTPart" and names["body"] == "MainBody"
    assert names["assembly"] == "AssemblyCheck" and names["core"] == "Core"
    for step in ("tbt", "body", "cutting_mesh", "core"):
        assert steps[step]["type"] == "Mesh::FeaturePython", step
    for step in ("frame", "criticality", "tree"):
        assert steps[step]["type"] == "Part::FeaturePython", step
    assert all(v["status"] == "" and not v["touched"] for v in steps.values())
    assert run["built"]["touched"] == [] and run["built"]["invalid"] == []


def test_build_makes_watertight_parts(run):
    b = run["built"]
    parts = b["parts"]
    assert len(parts) >= 4
    for name, p in parts.items():
        assert p["watertight"] and p["fc_solid"] and not p["fc_nonmanifold"], name
        assert p["volume"] == pytest.approx(p["mesh_volume"], rel=1e-6) and p["volume"] > 0
    # the parts fill the body (the checks' volume balance, through the document objects)
    assert sum(p["volume"] for p in parts.values()) == pytest.approx(b["final_body_volume"], rel=1e-3)
    assert 0.99 * b["body_volume"] < b["final_body_volume"] < b["body_volume"]  # vents and bolt holes are out
    assert b["core"]["watertight"] and b["core"]["volume"] > 0 and b["tbt"]["watertight"]
    assert b["critical_edges"] == b["criticality_edges"] >= 1


def test_the_mold_parts_object_says_what_was_merged(run):
    m = run["built"]["merge"]
    # fewer parts than the cuts made: one MoldPart per part left, each merge named
    assert m["before"] == m["headless"]["parts_before"] == len(run["built"]["parts"]) + len(m["merges"])
    assert m["merges"] and len(m["merges"]) == len(m["headless"]["merges"])
    for line, merge in zip(m["merges"], m["headless"]["merges"]):
        assert line.startswith(f"{merge['taken']} into {merge['into']} (")
        assert merge["taken"] not in run["built"]["parts"]  # gone into its neighbour
    assert m["headless"]["merges"][-1]["into"] in run["built"]["parts"]
    # the planes the merges made go are marked (drawn faint), as the merged parts show them
    applied = [p for p in run["built"]["planes"] if len(p["into"]) == 2]
    across = [p["name"] for p in applied if p["merged_across"]]
    assert across == run["built"]["merged_across_headless"]
    assert across and len(across) < len(applied)  # the sample at 60k: 2 of 14
    assert not [p for p in run["built"]["planes"] if p["merged_across"] and len(p["into"]) != 2]


def test_the_pins_object_names_the_parts_nothing_holds(run):
    # as the headless report does; pins and keys hold most of the parts
    unheld = run["built"]["unheld"]
    assert unheld["object"] == unheld["headless"] and len(unheld["object"]) < len(unheld["parts"]) // 2


def test_the_pins_object_says_which_part_each_pair_s_pins_or_keys_stand_on(run):
    registered = run["built"]["registered"]
    assert len(registered["object"]) == len(registered["headless"]) > 0
    for text, (a, b, on, n, what) in zip(registered["object"], registered["headless"]):
        assert text == f"{a} {b}: {n} {what}{'' if n == 1 else 's'} on {on}"


def test_planes_are_objects_with_faces(run):
    planes = run["built"]["planes"]
    theta = [p for p in planes if p["source"] == "theta"]
    assert theta and len(theta) <= run["built"]["critical_edges"]
    for p in planes:
        assert p["shape_valid"] and p["shape_area"] > 0
        assert p["splits"] and len(p["into"]) == 2 and p["note"] == ""
    for p in theta:
        assert p["edge_start"] != p["edge_end"]  # the critical edge, the tilt axis


def test_plane_edit_recomputes_only_downstream(run):
    recomputed = set(run["edit"]["recomputed"])
    moved = run["moved_plane"]["name"]
    assert {moved, "SubParts", "MoldParts", "AssemblyCheck", "Checks"} <= recomputed
    assert not recomputed & UPSTREAM
    others = {p["name"] for p in run["built"]["planes"]} - {moved}
    assert not recomputed & others


def test_plane_edit_changes_only_its_side(run):
    side = run["moved_plane"]["side"]
    before, after = run["built"]["parts"], run["edited"]["parts"]
    assert set(before) == set(after)
    changed = {n for n in before if before[n]["digest"] != after[n]["digest"]}
    assert run["moved_plane"]["into"][0] in changed  # the half it cut is not what it was
    # before their pins, the other side's parts are untouched
    unpinned = {n for n in run["built"]["unpinned"] if run["built"]["unpinned"][n] != run["edited"]["unpinned"][n]}
    assert unpinned and all(n.startswith(side) for n in unpinned), unpinned
    # with them, a part changes only where a pin or its hole joins it to a part that changed
    partners = {q for pairs in (run["built"]["pin_pairs"], run["edited"]["pin_pairs"])
                for pair in pairs if set(pair) & unpinned for q in pair}
    assert changed <= unpinned | partners, changed
    # they fill the body less the clearances of the pins as edited
    assert sum(p["volume"] for p in after.values()) == pytest.approx(run["edited"]["final_body_volume"], rel=1e-3)
    moved = next(p for p in run["edited"]["planes"] if p["name"] == run["moved_plane"]["name"])
    base = next(p for p in run["built"]["planes"] if p["name"] == run["moved_plane"]["name"])
    # turned by the tilt about its critical edge (projected into the plane), then moved by the offset
    n0, n1 = np.asarray(base["normal"]), np.asarray(moved["normal"])
    assert np.degrees(np.arccos(np.clip(n0 @ n1, -1.0, 1.0))) == pytest.approx(TILT_DEG, abs=1e-6)
    edge = np.subtract(base["edge_end"], base["edge_start"])
    axis = edge - (edge @ n0) * n0
    assert abs(axis @ n1) < 1e-9 * np.linalg.norm(axis)  # the axis lies in both planes
    mid = 0.5 * (np.asarray(base["edge_start"]) + np.asarray(base["edge_end"]))
    axis_point = mid - ((mid - np.asarray(base["origin"])) @ n0) * n0
    assert (np.asarray(moved["origin"]) - axis_point) @ n1 == pytest.approx(OFFSET_MM, abs=1e-9)


def test_save_reopen_recompute_same_parts(run):
    edited, reopened, again = run["edited"]["parts"], run["reopened"]["parts"], run["recomputed_after_reopen"]["parts"]
    assert set(reopened) == set(again) == set(edited)
    for name in edited:
        assert reopened[name]["volume"] == pytest.approx(edited[name]["volume"], rel=1e-6), name
        assert again[name]["volume"] == pytest.approx(edited[name]["volume"], rel=1e-6), name
        assert again[name]["watertight"]
    assert run["sessions_after_close"] == 0  # closing the document dropped its results
    # every step ran again from the file's inputs alone
    assert {"SimplifiedCenterline", "TBTPart", "SubParts", "MoldParts", "Checks"} <= set(run["recompute_reopened"]["recomputed"])


def test_wall_change_recomputes_from_the_tbt_part(run):
    recomputed = set(run["wall"]["recomputed"])
    assert {"TBTPart", "MainBody", "CuttingMesh", "Criticality", "SubParts", "MoldParts", "Core", "Checks"} <= recomputed
    assert not recomputed & {"Lumen", "Centerline", "SimplifiedCenterline", "MainPlane"}
    w = run["walled"]
    assert w["tbt"]["volume"] > run["built"]["tbt"]["volume"]  # a thicker wall, more silicone
    assert w["touched"] == [] and w["invalid"] == []


def test_wall_change_gives_the_headless_design(run):
    """The planes are planned again for the new wall (the edit is dropped): the document's
    parts are those of run_design with that wall."""
    doc = {n: p["volume"] for n, p in run["walled"]["parts"].items()}
    assert set(doc) == set(run["headless"])
    for name, v in run["headless"].items():
        assert doc[name] == pytest.approx(v, rel=1e-6), name


def test_export_writes_the_document_design(run):
    files = {k: Path(v) for k, v in run["export"].items()}
    assert files["3mf"].name == "mold.3mf" and files["3mf"].stat().st_size > 0
    report = json.loads(files["report"].read_text())
    assert report["params"]["wall"]["wall_mm"] == WALL_MM
    walled = run["walled"]["parts"]
    assert {p["name"] for p in report["parts"]} == set(walled)
    for part in report["parts"]:
        stl = files[part["name"]]
        mesh = read_mesh(stl)
        assert mesh.is_watertight()
        assert mesh.volume() == pytest.approx(walled[part["name"]]["volume"], rel=1e-6)


def test_core_plate_and_disk_are_part_shapes(run):
    """The core plate (with its basin and bolt holes) and the connection disk are exact Part
    shapes of the project, the volumes of the meshes cut from the same figures (0.01 mm
    polygons), kept through save and reopen."""
    for stage in ("built", "reopened"):
        shapes = run[stage]["core_shapes"]
        plate, disk = shapes["MoldTools::CorePlate"], shapes["MoldTools::ConnectionDisk"]
        for s in (plate, disk):
            assert s["type"] == "Part::Feature" and s["valid"] and s["solids"] == 1 and not s["touched"]
        assert plate["volume"] == pytest.approx(shapes["plate_mesh_volume"], rel=1e-3)
        assert disk["volume"] == pytest.approx(shapes["disk_mesh_volume"], rel=1e-3)
        assert plate["faces"] > 6 + 4  # the box, the basin's faces, the holes' walls


def test_pins_and_bolt_holes_are_part_shapes(run):
    """The registration pins and keys, and the bolts' holes (tapped in the parts, clear through
    the plate), are exact Part cylinders of the project, one solid each, of the design's
    sizes; kept through save and reopen."""
    for stage in ("built", "reopened"):
        shapes = run[stage]["core_shapes"]
        pins, bolts = shapes["MoldTools::Pins"], shapes["MoldTools::BoltHoles"]
        for s in (pins, bolts):
            assert s["type"] == "Part::Feature" and s["valid"] and not s["touched"]
        assert shapes["pin_volumes"] and len(shapes["bolt_hole_volumes"]) >= 2
        assert pins["volumes"] == pytest.approx(shapes["pin_volumes"], rel=1e-6)
        assert bolts["volumes"] == pytest.approx(shapes["bolt_hole_volumes"], rel=1e-6)
        # per bolt, one hole through the 5 mm plate (its middle 2.5 mm above the underside) and
        # the tapped one below it, into the parts (its middle half its depth down)
        heights = shapes["bolt_hole_heights"]
        above = [h for h, _ in heights if h > 0]
        below = [(h, depth) for h, depth in heights if h < 0]
        assert len(above) == len(below) == len(heights) // 2
        assert above == pytest.approx([2.5] * len(above), abs=1e-6)
        assert all(h == pytest.approx(-depth / 2, abs=1e-6) for h, depth in below)
