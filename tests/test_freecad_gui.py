"""The workbench in the real FreeCAD GUI under Xvfb: toolbar, menu, the import task panel
driven like a user would (fields filled, OK clicked), screenshots, save and reopen.
Fails on any Traceback in FreeCAD's output or Report view."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from conftest import LIDC, SHARED
from fc.freecad_process import REPO, run_freecad
from moldtools.gui.view_providers import GENERATION_COLOURS

pytestmark = [pytest.mark.freecad, pytest.mark.gui, pytest.mark.slow]
ROOT_MM = (-1.3, 171.5, 465.0)  # typed into the panel: near the upper end of the LIDC0066 trachea
SCALE = 0.6  # typed into the panel: the adult airway made child-sized


@pytest.fixture(scope="module")
def gui(tmp_path_factory):
    args = {
        "lumen": str(LIDC / "LIDC0066_airway_gen0-4_mm.stl"),
        "centerline": str(LIDC / "LIDC0066_centerline_mm.vtk"),
        "bad_lumen": str(SHARED / "data" / "bad" / "trachea_patch_open_cm.stl.gz"),
        "root_mm": ROOT_MM,
        "scale": SCALE,
    }
    return run_freecad("gui_import.py", args, tmp_path_factory.mktemp("fc-gui"), gui=True)


@pytest.mark.shared_data
def test_no_traceback(gui):
    # FreeCAD 1.0's GUI keeps the script's print() and Python errors in its own Report view,
    # not on stdout (0.20 writes both): the Report view, captured by the script and proved
    # to work by its marker line, is the channel checked on both versions; the process log
    # still shows what FreeCAD itself prints (a crash, a Qt error).
    assert "MoldTools GUI test: report view capture" in gui.result["report_view"]
    assert "Traceback" not in gui.result["report_view"], gui.result["report_view"][-3000:]
    assert "Traceback" not in gui.log, gui.log[-3000:]


@pytest.mark.shared_data
def test_venv_packages_in_gui(gui):
    venv = str(REPO / ".venv" / "lib")
    for key in ("numpy_file", "scipy_file", "manifold3d_file"):
        assert gui.result[key].startswith(venv), (key, gui.result[key])


@pytest.mark.shared_data
def test_workbench_toolbar_menu(gui):
    r = gui.result
    assert r["workbench"] == "MoldToolsWorkbench"
    # the whole procedure's commands (tests/test_freecad_workbench.py drives them)
    assert "MoldTools_ImportAirway" in r["commands"] and len(r["commands"]) >= 10
    toolbar = r["toolbar"]
    assert toolbar["visible"] and toolbar["actions"][0] == "Import airway" and all(toolbar["icons"])
    assert len(toolbar["actions"]) == len(r["commands"])
    assert r["menu"] == toolbar["actions"]
    assert r["dialog_open"] and r["command_active_with_dialog"] is False  # IsActive: one panel at a time


@pytest.mark.shared_data
def test_bad_input_message_box(gui):
    r = gui.result
    assert len(r["bad_messages"]) == 1
    message = r["bad_messages"][0]
    assert "trachea_patch_open_cm.stl.gz" in message and "fix" in message and "Traceback" not in message
    assert r["dialog_open_after_bad"]  # the panel stays open to correct the input
    assert r["documents_after_bad"] == []  # the document it had to create is gone again


@pytest.mark.shared_data
def test_import_cancelled_while_reading(gui):
    """OK shows a progress dialog while the files are read and checked; its Cancel imports
    nothing (no document made) and leaves the panel open with the files as typed."""
    c = gui.result["import_cancel"]
    assert c["label"] and "reading and checking the files" in c["label"]
    assert c["documents"] == [] and c["dialog_open"] and "import cancelled" in c["status"]


@pytest.mark.shared_data
def test_import_through_panel(gui):
    r = gui.result
    assert r["good_messages"] == [] and not r["dialog_open_after_good"]
    assert r["undo_names"] == ["Import airway"]
    assert (r["objects_after_import"], r["objects_after_undo"]) == (2, 0)  # one undo step; redone after
    v = r["view"]
    assert v["facets"] == 44_316 and v["units"] == "mm"
    # sized as typed: the lumen's volume by the scale cubed, the root given off the file sized with it
    # (the root in the file's coordinates times the scale; the document holds the design's place)
    from moldtools.core.geometry.lumen import load_lumen

    assert v["scale"] == SCALE
    assert v["volume"] == pytest.approx(SCALE**3 * load_lumen(LIDC / "LIDC0066_airway_gen0-4_mm.stl")[1].volume_mm3,
                                        rel=1e-6)
    assert np.linalg.norm(np.subtract(v["root"], np.multiply(ROOT_MM, SCALE))) < 2.0 * SCALE
    assert v["lumen_vp"] == "ViewProviderLumen" and v["centerline_vp"] == "ViewProviderCenterline"
    assert len(v["line_colours"]) == v["edges"]
    expected = {tuple(round(c * 255) for c in GENERATION_COLOURS[g % len(GENERATION_COLOURS)])
                for g in v["generations"]}
    assert {tuple(c) for c in v["line_colours"]} == expected and len(expected) >= 4


@pytest.mark.shared_data
def test_reopened_in_gui(gui):
    before, after = gui.result["view"], gui.result["view_reopened"]
    assert after == before


def _pixels(path: str) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"), dtype=np.float64)


@pytest.mark.shared_data
def test_screenshots_not_blank(gui):
    for key in ("shot_all", "shot_centerline"):
        img = _pixels(gui.result[key])
        assert img.shape == (800, 1000, 3)
        assert img.std() > 10.0, key
        assert (img.min(axis=2) < 200).mean() > 0.005, key  # a real drawing, not a few stray pixels


@pytest.mark.shared_data
def test_centerline_drawn_in_generation_colours(gui):
    img = _pixels(gui.result["shot_centerline"])
    found = 0
    for g in gui.result["view"]["generations"]:
        colour = 255 * np.array(GENERATION_COLOURS[g % len(GENERATION_COLOURS)])
        near = (np.abs(img - colour).max(axis=2) < 40).sum()
        found += near > 30
    assert found >= 3, "fewer than 3 generation colours visible in the screenshot"
