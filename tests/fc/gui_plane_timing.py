"""FreeCAD GUI under Xvfb, for the figures: a project built by make_project on a given
sample (its lumen and centerline in args), recomputed, then the plane drag, add, cancelled
delete and delete of gui_planes; the result holds their timings and checks. Run it with
tools or by hand: `run_freecad("gui_plane_timing.py", {"lumen": ..., "centerline": ...},
tmp, gui=True)`."""

from __future__ import annotations

import time

import harness


def main(args: dict) -> dict:
    import FreeCAD as App
    import FreeCADGui as Gui

    from gui_planes import drag_plane, plane_commands
    from moldtools.fc import make_project
    from moldtools.fc.session import seconds

    Gui.activateWorkbench("MoldToolsWorkbench")
    Gui.updateGui()
    mw = Gui.getMainWindow()
    doc = App.newDocument("Timing")
    project = make_project(doc, args["lumen"], args["centerline"])
    t = time.perf_counter()
    doc.recompute()
    out: dict = {"design_seconds": time.perf_counter() - t, "lumen_facets": project.Lumen.Mesh.CountFacets}
    Gui.updateGui()
    view = Gui.activeDocument().activeView()

    def shot(name: str) -> str:
        return harness.screenshot(view, args["tmp"], name, (800, 600))

    out.update(drag_plane(doc, project, view, shot, project.Lumen))
    out.update(plane_commands(doc, project, mw, shot))
    out["step_seconds"] = seconds(project)
    return out


harness.run(main, gui=True)
