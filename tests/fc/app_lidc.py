"""freecadcmd: a MoldProject built from LIDC0066 gen0-4 made child-sized (scale 0.6) and
recomputed, its searches bounded as the headless case test had them (CI's time); what the
document objects hold, the design behind them (its checks), and the export."""

from __future__ import annotations

import json
import time

import harness


def main(args: dict) -> dict:
    import FreeCAD as App

    from moldtools.core.geometry.lumen import load_lumen
    from moldtools.fc import make_project, session
    from moldtools.fc.mesh_bridge import from_fc_mesh
    from moldtools.fc.mold_part import part_objects
    from moldtools.fc.project import export_project, project_result

    out: dict = {"freecad_version": App.Version()[:3]}
    doc = App.newDocument("LIDC")
    t = time.perf_counter()
    project = make_project(doc, args["lumen"], args["centerline"], scale=0.6, **args["params"])
    doc.recompute()
    out["build_s"] = time.perf_counter() - t
    lumen = project.Lumen
    out["lumen"] = {"scale": lumen.Scale, "volume": lumen.Volume.Value, "mesh_volume": lumen.Mesh.Volume,
                    "file_volume": load_lumen(args["lumen"])[1].volume_mm3}
    steps = session.step_objects(project)
    out["steps"] = {k: {"status": o.Status, "touched": "Touched" in o.State or "Invalid" in o.State}
                    for k, o in steps.items()}
    out["touched"] = sorted(o.Name for o in doc.Objects if "Touched" in o.State or "Invalid" in o.State)
    out["objects"] = {o.PartName: {"watertight": from_fc_mesh(o.Mesh).is_watertight(), "fc_solid": o.Mesh.isSolid(),
                                   "volume": o.Volume.Value, "has_pull": o.HasPull}
                      for o in part_objects(project)}
    out["checks_object"] = {"passed": steps["checks"].Passed, "failures": list(steps["checks"].Failures)}

    # the design as the objects hold it: the headless case test's assertions, on it
    r = project_result(project)
    c = r.checks
    out["design"] = {
        "failures": list(c.failures), "assembly_failures": list(c.assembly.failures),
        "trapped_before": r.vents.before.trapped_mm3, "trapped_after": r.vents.after.trapped_mm3,
        "volume_rel_error": c.volumes.rel_error,
        "min_wall": min(w.min_distance_mm for w in c.walls),
        "demolded": sorted(d.part for d in c.demolding), "min_clearance": min(d.min_clearance_mm for d in c.demolding),
        "sources": [p.source for p in r.cutting_planes],
        "made_by_extra_cuts": sorted({n for p in r.cutting_planes if p.source in ("refinement", "assembly")
                                      for n in p.into}),
        "parts": {p.name: {"watertight": p.mesh.is_watertight(), "pieces": len(p.mesh.to_manifold().decompose()),
                           "volume": p.mesh.volume(), "has_pull": p.pull.direction is not None} for p in r.parts},
        "merges": len(r.merge.merges),
    }
    t = time.perf_counter()
    files = export_project(project, f"{args['tmp']}/export", picture=False)
    out["export_s"] = time.perf_counter() - t
    report = json.loads(files["report"].read_text())
    out["export"] = {"files": sorted(p.name for p in files.values()),
                     "report_parts": sorted(p["name"] for p in report["parts"])}
    return out


harness.run(main)
