"""The whole procedure in the real FreeCAD GUI under Xvfb, through the workbench's own
commands and task panels (tests/fc/gui_workbench.py): every command greyed out until its
inputs exist, every panel opens, cancels (document unchanged) and accepts (its steps run,
one undo step), fits the default combo view; a bad parameter gives one message and no
traceback; Run all, Explode and Export. A screenshot per step."""

from __future__ import annotations


import numpy as np
import pytest
from PIL import Image

from fc.freecad_process import run_freecad

pytestmark = [pytest.mark.freecad, pytest.mark.gui, pytest.mark.slow]
COMBO_VIEW_PX = 264  # FreeCAD's default combo view width


@pytest.fixture(scope="module")
def gui(tmp_path_factory):
    from moldtools.core.sample import SampleParams, write_sample

    files = write_sample(tmp_path_factory.mktemp("sample"), SampleParams(target_triangles=60_000))
    args = {"lumen": str(files["lumen.stl"]), "centerline": str(files["centerline.csv"])}
    return run_freecad("gui_workbench.py", args, tmp_path_factory.mktemp("fc-wb"), gui=True, timeout_s=900)


def test_no_traceback(gui):
    report = gui.result["report_view"]
    assert "MoldTools GUI test: report view capture" in report
    assert "Traceback" not in report, report[-3000:]
    assert "Traceback" not in gui.log, gui.log[-3000:]


def test_toolbar_in_procedure_order(gui):
    r = gui.result
    assert r["toolbar"][:10] == ["Import airway", "Main plane", "TBT part", "Main body", "Cutting mesh and criticality",
                                 "Cutting planes", "Mold parts", "Core", "Finishing", "Assembly check",
                                 "Export"][:len(r["toolbar"][:10])]
    assert {"Run all steps", "Explode", "Export"} <= set(r["toolbar"])
    assert r["toolbar_shown"] == len(r["toolbar"])  # on a row of its own, every button (the README's picture)
    assert all(r["toolbar_icons"])
    assert all(len(t) > 20 for t in r["tooltips"].values())


def test_the_inputs_cannot_be_moved_away_from_each_other(gui):
    """FreeCAD's Transform edit is refused on the lumen and the centerline, and their
    placements are read-only: the centerline cannot drift off its lumen."""
    for label, state in gui.result["inputs_locked"].items():
        assert not state["edit"] and "ReadOnly" in state["placement"], label


def test_commands_greyed_out_until_inputs_exist(gui):
    r = gui.result
    assert [n for n, on in r["active_empty"].items() if on] == ["MoldTools_ImportAirway"]
    after = r["active_after_import"]
    assert after["MoldTools_MainPlane"] and after["MoldTools_RunAll"]
    assert not any(after[n] for n in ("MoldTools_TBTPart", "MoldTools_MoldParts", "MoldTools_Export",
                                      "MoldTools_Explode"))
    assert all(s["active_before"] for s in r["steps"])  # each enabled once the one before ran


def test_panels_open_cancel_accept(gui):
    for s in gui.result["steps"]:
        assert s["opened"] and s["closed_on_cancel"] and s["unchanged_on_cancel"], s["command"]
        assert s["closed_on_ok"] and all(s["results"].values()), s["command"]
        assert s["undo"] and s["undo"][0] != "", s["command"]  # one undo step named for it


def test_a_step_shows_its_results_and_apply_previews_them(gui):
    """OK shows what the step made (the main plane, the box, the cutting mesh are hidden
    until their step runs); Apply runs the step with the panel open, Cancel then undoes it."""
    for s in gui.result["steps"]:
        assert all(s["shown"].values()), (s["command"], s["shown"])
    a, c = gui.result["apply"], gui.result["apply_cancelled"]
    assert a["open"] and a["restamped"] and a["status"] == "" and a["shown"]
    assert c["closed"] and c["same"] and c["stamp_back"] and c["disk"] == pytest.approx(a["disk"] - 1.0)
    assert c["touched"] == []


def test_panels_fit_the_combo_view(gui):
    assert gui.result["import_panel_width"] <= COMBO_VIEW_PX
    for s in gui.result["steps"]:
        assert s["panel_width"] <= COMBO_VIEW_PX, s["command"]


def test_parameters_as_quantity_spin_boxes(gui):
    by = {s["command"]: s for s in gui.result["steps"]}
    tbt = by["MoldTools_TBTPart"]
    assert "MoldTools_Wall" in tbt["spin_boxes"] and "MoldTools_DiskDiameter" in tbt["spin_boxes"]
    assert tbt["units"] and all(u == "mm" for u in tbt["units"])
    assert "°" in by["MoldTools_CuttingMesh"]["units"]  # the theta threshold is an angle


def test_a_step_runs_only_what_it_needs(gui):
    by = {s["command"]: s for s in gui.result["steps"]}
    # the main plane's panel does not run the slow steps after it
    assert by["MoldTools_MainPlane"]["later_results"] == []
    assert "core" not in by["MoldTools_MoldParts"]["later_results"]


def test_bad_parameter_one_message(gui):
    r = gui.result
    assert r["bad_open"]  # the panel stays open to correct it
    assert "squeezed wall" in r["bad_error"] and "fix" in r["bad_error"] and "Traceback" not in r["bad_error"]
    assert r["after_bad"]["squeezed"] == pytest.approx(0.8)  # Cancel restored it
    assert not any(r["after_bad"]["status"]) and r["after_bad"]["touched"] == []


def test_critical_edges_red_and_labelled(gui):
    """The critical edges are drawn red, one label each in the view, giving its theta and
    threshold (Eq. 1) as the Criticality object holds them."""
    c = gui.result["critical"]
    assert c["colour"] == pytest.approx([1.0, 0.0, 0.0]) and c["count"] > 0 and c["edges"] == c["count"]
    assert len(c["labels"]) == c["count"]
    for label, theta, low in zip(c["labels"], c["thetas"], c["mins"]):
        assert f"{theta:.1f}" in label and f"{low:.1f}" in label, label


def test_run_all_and_parts(gui):
    r = gui.result
    assert all(r["run_all"].values()) and r["run_all_touched"] == []
    assert r["part_vps"] == ["ViewProviderMoldPart"] and r["arrows"] and all(r["arrows"])
    assert len(r["parts"]) >= 4 and all(v > 0 for v in r["parts"].values())


def test_explode_moves_parts_along_their_pulls(gui):
    r = gui.result
    for name, offset in r["exploded"].items():
        pull = np.array(r["pulls"][name])
        off = np.array(offset)
        if np.linalg.norm(pull) > 0:
            assert np.linalg.norm(off) > 1.0
            assert off @ pull / np.linalg.norm(off) == pytest.approx(1.0, abs=1e-5)  # along the pull
    # farther the later the part comes off in the assembly check's order (1, 2, ...)
    order = r["removal_order"]
    assert sorted(order.values()) == list(range(1, len(order) + 1))
    by_order = sorted(order, key=order.get)
    distances = [np.linalg.norm(r["exploded"][n]) for n in by_order if np.linalg.norm(r["pulls"][n]) > 0]
    assert distances == sorted(distances) and distances[0] < distances[-1]
    assert all(np.allclose(v, 0) for v in r["unexploded"].values())
    assert r["parts_unchanged_by_explode"]


def test_export_files(gui):
    """Export with the first part unticked and tessellated STEP chosen: every other part's
    STL and STEP, the core's, the assembly's, the 3MF and the report; nothing of the part
    left out."""
    r = gui.result
    files, out = set(r["export_files"]), r["export_left_out"]
    assert r["export_listed"] == list(r["parts"]) + ["core"] and r["export_panel_width"] <= COMBO_VIEW_PX
    assert {"mold.3mf", "report.json", "core.stl", "tbt_part.stl", "core.step", "assembly.step"} <= files
    kept = set(r["parts"]) - {out}
    assert {f"part_{n}.stl" for n in kept} | {f"part_{n}.step" for n in kept} <= files
    assert f"part_{out}.stl" not in files and f"part_{out}.step" not in files


def _pixels(path: str) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"), dtype=np.float64)


def test_screenshots(gui):
    shots = [s["shot"] for s in gui.result["steps"]] + [gui.result["shot_parts"], gui.result["shot_exploded"]]
    for path in shots:
        img = _pixels(path)
        assert img.shape == (600, 800, 3)
        assert (img.min(axis=2) < 200).mean() > 0.01, path  # a drawing, not a blank view


def test_plane_dragged_in_the_view(gui):
    """A press, moves and a release on the plane's dragger (the viewer's own event path):
    the plane turns about its critical edge and the parts it cuts are made again."""
    r = gui.result
    assert r["drag_editor"] == "PlaneDragger"
    offset, tilt = r["drag_values"]
    assert abs(tilt) > 0.5 or abs(offset) > 0.1
    before, after = (np.array(v) for v in r["drag_normals"])
    angle = np.degrees(np.arccos(np.clip(before @ after, -1, 1)))
    if offset == 0:
        assert angle == pytest.approx(abs(tilt), abs=1e-6)  # the normal turned by the tilt
    assert r["drag_changed"]  # the parts it cuts were made again
    assert r["drag_undo"] == ["Move cutting plane"] and r["drag_touched"] == []


def test_the_plane_edit_panel(gui):
    """The plane in edit has its task panel: what it splits, the dragged values shown; an
    offset typed and applied moves it; disabled it cuts nothing (its halves are one), enabled
    again the parts are those it made before; Close ends the edit, the draggers gone."""
    r = gui.result
    at_open, after = r["panel_at_open"], r["panel_after_drag"]
    assert at_open is not None and at_open["width"] <= COMBO_VIEW_PX
    assert "splits " in at_open["splits"] and " into " in at_open["splits"]
    assert at_open["enabled"] and after["enabled"]
    # shown as FreeCAD shows quantities (2 decimals by default)
    assert [after["offset"], after["tilt"]] == pytest.approx(r["plane_after_drag"], abs=0.006)
    typed = r["typed"]
    assert typed["offset"] == pytest.approx(typed["target"], abs=1e-9) and typed["fields"]["offset"] == typed["offset"]
    assert typed["tilt"] == r["plane_after_drag"][1]  # not typed: kept to the bit, not as shown
    assert typed["changed"] and typed["undo"] == ["Move cutting plane"] and typed["splits"]
    off = r["disabled"]
    # it cuts nothing: the two halves it made are not both there
    assert not off["enabled"] and len(off["into_before"]) == 2
    cut_before, cut_after = off["cut"]
    assert set(off["into_before"]) <= set(cut_before) and not set(off["into_before"]) <= set(cut_after)
    assert off["fields"]["splits"].endswith("disabled: it cuts nothing") and off["undo"] == ["Move cutting plane"]
    again = r["enabled_again"]
    typed_volumes, again_volumes = again["volumes"]
    assert again["enabled"] and sorted(again_volumes) == sorted(typed_volumes)  # the parts it made before
    assert all(again_volumes[n] == pytest.approx(v, rel=1e-6) for n, v in typed_volumes.items())
    assert r["panel_closed"] and r["drag_editor_after"] and r["plane_touched"] == []


def test_drag_preview_is_the_split_of_the_part_it_splits(gui):
    """Released, the plane first shows the two halves it makes of the part it splits (that
    part as the union of the current parts that came from it), before the recompute."""
    r = gui.result
    p = r["preview"]
    assert p["members"] and p["part"]
    pos, neg = p["halves"]
    assert pos > 0 and neg > 0 and all(p["watertight"])
    assert (pos + neg) == pytest.approx(p["whole"], rel=1e-6)  # the split keeps the volume
    if p["strays"] == 0:  # each half on its own side of the plane as dragged (no piece given back)
        assert p["sides"][0][0] >= -1e-6 and p["sides"][1][1] <= 1e-6
    else:  # the pieces at the plane are on their sides; strays went across
        assert p["sides"][0][1] > 0 and p["sides"][1][0] < 0
    assert set(r["preview_timings"]) == {"preview_s", "parts_s"}
    assert r["preview_timings"]["preview_s"] <= r["preview_timings"]["parts_s"]  # shown before the parts
    before, during, after = r["scene_nodes"]  # the edit's own scene nodes (by name)
    assert before == after == [] and during == ["MoldTools_PlaneDragger"]  # preview and draggers gone with the edit


def test_add_plane_at_a_centerline_point(gui):
    """MoldTools_AddPlane on a picked centerline edge: one user plane across the centerline,
    one part more; it splits the part as shown, merged from pieces as cut, whole: two halves,
    one each side of the plane, whose union is that part. Before their pins only the two
    halves changed, with them only those and the parts a pin joins to them; the steps before
    the cutting planes and the core not recomputed; one undo step."""
    r = gui.result
    add = r["add"]
    assert r["add_active"] and not r["delete_active_on_centerline"]
    assert add["planes"][1] == add["planes"][0] + 1 and add["parts"][1] == add["parts"][0] + 1
    (plane,) = add["new_plane"]
    assert plane["source"] == "user" and plane["splits"] and len(plane["into"]) == 2 and not plane["note"]
    assert abs(np.dot(plane["normal"], add["branch_direction"])) > 0.7  # across the branch
    halves = set(add["owners"].values())
    assert sorted(add["owners"]) == sorted(plane["into"]) and len(halves) == 2  # the user's face stays
    split = add["split"]
    assert split["pieces"] >= 2  # the picked point is on a part merged from pieces as cut
    assert sum(split["halves"]) == pytest.approx(split["whole"], rel=1e-6)
    (lo0, _), (_, hi1) = split["sides"]
    assert lo0 > -1e-6 and hi1 < 1e-6  # all of it: no piece of it left across the plane
    assert add["unpinned_changed"] == sorted(halves) and add["gone"] == []
    partners = {q for pairs in add["pin_pairs"] for pair in pairs if set(pair) & halves for q in pair}
    assert halves <= set(add["changed"])
    # any other part is the same to float noise: a neighbour of a half whose pull the
    # assembly found again (equal to 1e-9) has its pins made again, their lengths ~1e-15 off
    others = set(add["changed"]) - halves - partners
    assert all(add["moved_mm"][n] is not None and add["moved_mm"][n] < 1e-9 for n in others), \
        {n: add["moved_mm"][n] for n in others}
    assert plane["splits"] in plane["into"]  # the part keeps its name on one side
    assert {"parts", "pulls", "assembly", "pins", "checks"} <= set(add["recomputed"])
    assert not {"tree", "frame", "tbt", "body", "cutting_mesh", "criticality", "cutting_planes",
                "core"} & set(add["recomputed"])
    assert add["undo"] == ["Add cutting plane"] and add["status"] == []


def test_cancel_leaves_the_document_as_it_was(gui):
    """MoldTools_DeletePlane cancelled from its progress dialog while it recomputes: the
    running step stops inside (well before the same step of the delete done later ends), its
    object says "cancelled"; then the plane is back, parts, results and undo steps as they
    were, nothing left touched."""
    c = gui.result["cancel"]
    assert c["dialog"] and "vents" in c["label"]  # cancelled during the vents step
    stopped = [[label, seconds] for label, _, seconds, how in c["ran"] if how == "stopped"]
    assert [label for label, _ in stopped] == ["vents"] and c["ran"][-1][0] == "vents", c["ran"]
    vents_s = next(seconds for label, _, seconds, _ in gui.result["delete_ran"] if label == "vents")
    assert stopped[0][1] < 0.5 * vents_s, (stopped, vents_s)
    assert ["vents", "cancelled"] in c["statuses_during"], c["statuses_during"]
    # the parts had been made again and written to the document (pulls) before the Cancel
    assert {"parts", "pulls"} <= set(c["recomputed"])
    assert c["plane_back"] and c["planes"] == gui.result["add"]["planes"][1]
    assert c["parts_same"] and c["stamps_same"] and c["undo_same"]
    assert c["status"] == [] and c["touched"] == [] and c["deleted_planes"] == []


def test_delete_plane(gui):
    """MoldTools_DeletePlane on the user plane: the parts are those before it was added."""
    d, add = gui.result["delete"], gui.result["add"]
    assert gui.result["delete_active"]
    assert d["plane_gone"] and d["planes"] == add["planes"][0] and d["parts"] == add["parts"][0]
    assert d["same_as_before_add"]
    assert "core" not in d["recomputed"] and "tbt" not in d["recomputed"] and "parts" in d["recomputed"]
    assert d["undo"] == ["Delete cutting plane"] and d["status"] == [] and d["touched"] == []
    assert gui.result["progress_dialogs_left"] == 0  # each recompute's dialog gone with it


def test_the_worker_thread_touches_no_document_object(gui):
    """The steps' functions run in a worker thread (gui/progress.py) during the add, the
    cancelled delete and the delete: every object property was changed in the main thread."""
    ran = gui.result["steps_run"]
    assert {"parts", "pulls", "vents"} <= {label for label, *_ in ran}
    assert all(in_worker for _, in_worker, *_ in ran), ran
    assert gui.result["changed_off_main_thread"] == []
