"""freecadcmd: a MoldProject built from the sample and recomputed; one plane moved; saved,
closed, reopened and recomputed; the wall changed; exported. Records which objects each
recompute ran (a document observer) and what the parts are after each stage."""

from __future__ import annotations

import json
import math
import time

import harness


class Recomputed:
    """Names of the objects FreeCAD recomputed (DocumentObserver.slotRecomputedObject)."""

    def __init__(self) -> None:
        self.names: list[str] = []

    def slotRecomputedObject(self, obj) -> None:
        self.names.append(obj.Name)


def parts(project) -> dict:
    from moldtools.fc.mesh_bridge import from_fc_mesh
    from moldtools.fc.mold_part import part_objects

    out = {}
    for o in part_objects(project):
        mesh = from_fc_mesh(o.Mesh)
        out[o.PartName] = {"name": o.Name, "volume": o.Volume.Value, "mesh_volume": mesh.volume(),
                           "watertight": mesh.is_watertight(), "fc_solid": o.Mesh.isSolid(),
                           "fc_nonmanifold": o.Mesh.hasNonManifolds(), "digest": o.Digest,
                           "triangles": o.Mesh.CountFacets, "has_pull": o.HasPull,
                           "pull": list(o.PullDirection), "order": o.RemovalOrder}
    return out


def state(doc, project) -> dict:
    from moldtools.fc import session
    from moldtools.core.steps.s10_refine import AssessmentCache
    from moldtools.fc.mesh_bridge import from_fc_mesh

    steps = session.step_objects(project)
    planes = [o for o in steps["parts"].Planes]
    out = {
        "parts": parts(project),
        "steps": {k: {"name": o.Name, "type": o.TypeId, "status": o.Status, "seconds": o.Seconds,
                      "stamp": o.ResultStamp, "touched": "Touched" in o.State or "Invalid" in o.State}
                  for k, o in steps.items()},
        "planes": [{"name": o.Name, "source": o.Source, "side": o.Side, "splits": o.Splits, "into": list(o.Into),
                    "note": o.Note, "merged_across": o.MergedAcross, "normal": list(o.Normal), "origin": list(o.Origin),
                    "shape_area": o.Shape.Area, "shape_valid": o.Shape.isValid(),
                    "edge_start": list(o.EdgeStart), "edge_end": list(o.EdgeEnd)} for o in planes],
        "checks_passed": steps["checks"].Passed, "failures": list(steps["checks"].Failures),
        "critical_edges": steps["criticality"].CriticalEdges,
        "criticality_edges": len(steps["criticality"].Shape.Edges),
        "assembly_order": list(steps["assembly"].Order),
        "merge": {"before": steps["pulls"].PartsBeforeMerge, "merges": list(steps["pulls"].Merges),
                  "headless": session.result(project, "pulls").merge.to_dict()},
        "core": {"volume": steps["core"].Volume.Value, "watertight": from_fc_mesh(steps["core"].Mesh).is_watertight()},
        "tbt": {"volume": steps["tbt"].Volume.Value, "watertight": steps["tbt"].Watertight},
        "body_volume": steps["body"].Volume.Value,
        # the body the final parts fill: less the vent channels, the bolts' holes and the pins' clearances
        "final_body_volume": float(session.result(project, "pins").body.body.volume()),
        # the parts before their pins (the assembly's), and the pairs the pins join
        "unpinned": {p.name: AssessmentCache.digest(p.mesh).hex() for p in session.result(project, "assembly").parts},
        "pin_pairs": [p.parts for p in session.result(project, "pins").report.registered],
        "registered": {"object": list(steps["pins"].Registered),
                       "headless": [[*p.parts, p.pin_part if p.pins else p.first, len(p.pins or p.keys),
                                     "pin" if p.pins else "key"]
                                    for p in session.result(project, "pins").report.registered]},
        "unheld": {"object": list(steps["pins"].Unheld), "headless": session.result(project, "pins").report.unheld,
                   "parts": sorted({n for p in session.result(project, "pins").report.pairs for n in p.parts})},
        # the applied planes no two merged parts meet on (headless, from the pulls step's parts)
        "merged_across_headless": merged_across(project, planes),
        "touched": sorted(o.Name for o in doc.Objects if "Touched" in o.State),
        "invalid": sorted(o.Name for o in doc.Objects if "Invalid" in o.State),
        "group": [o.Name for o in project.Group],
        "core_shapes": core_shapes(project),
    }
    return out


def merged_across(project, planes) -> list[str]:
    from moldtools.core.steps.s13_merge import parts_meet_on
    from moldtools.fc import session

    pulls, applied = session.result(project, "pulls"), session.result(project, "parts").planes
    records = applied + pulls.extra_planes
    meet = parts_meet_on({p.name: p.mesh for p in pulls.parts}, records)
    return [o.Name for o, rec, m in zip(planes, records, meet) if rec.into is not None and not m]


def core_shapes(project) -> dict:
    """The core plate and the connection disk as Part shapes, with their mesh counterparts'
    volumes (the plate: its gross box less the basin and the clearance holes)."""
    from moldtools.fc import session

    out = {}
    for o in project.Group:
        kind = getattr(o, "ObjectType", "")
        if kind in ("MoldTools::CorePlate", "MoldTools::ConnectionDisk"):
            out[kind] = {"type": o.TypeId, "volume": o.Shape.Volume, "valid": o.Shape.isValid(),
                         "solids": len(o.Shape.Solids), "faces": len(o.Shape.Faces),
                         "touched": "Touched" in o.State}
        if kind in ("MoldTools::Pins", "MoldTools::BoltHoles"):
            out[kind] = {"type": o.TypeId, "volumes": sorted(x.Volume for x in o.Shape.Solids),
                         "valid": o.Shape.isNull() or o.Shape.isValid(), "touched": "Touched" in o.State,
                         "centres": [list(x.CenterOfMass) for x in o.Shape.Solids]}
    # where each bolt hole's solid stands along the plate's normal, from its bolt's point on the
    # plate's underside: half the plate above (the clearance hole), half the depth below (tapped)
    import numpy as np

    frame = session.result(project, "frame")
    up = frame.to_world(np.array([0.0, 0.0, 1.0])) - frame.to_world(np.zeros(3))
    bolts = session.result(project, "bolts").bolts
    heights = []
    for c in out["MoldTools::BoltHoles"]["centres"]:
        bolt = min(bolts, key=lambda b: np.linalg.norm(np.cross(np.subtract(c, b.at), up)))
        heights.append([float(np.subtract(c, bolt.at) @ up), bolt.depth_mm])
    out["bolt_hole_heights"] = heights
    # the pins' and the bolt holes' cylinders as the design has them: volumes pi r^2 length
    pins = session.result(project, "pins").report.pairs
    out["pin_volumes"] = sorted(math.pi * p.radius_mm**2 * (p.tip_mm - p.base_mm)
                                for pair in pins for p in pair.pins + pair.keys)
    from moldtools.fc.step_params import params_from_objects

    params = params_from_objects(session.step_objects(project))
    out["bolt_hole_volumes"] = sorted(
        v for b in session.result(project, "bolts").bolts
        for v in (math.pi * (params.core.bolt_tap_mm / 2) ** 2 * b.depth_mm,
                  math.pi * (params.core.bolt_clearance_mm / 2) ** 2 * params.body.plate_thickness_mm))
    features = session.result(project, "core").features
    plate = session.result(project, "body").plate_gross.to_manifold()
    out["plate_mesh_volume"] = (plate - features.basin - features.plate_holes).volume()
    out["disk_mesh_volume"] = session.result(project, "tbt").disk.volume()
    return out


def recompute(doc, watch: Recomputed) -> dict:
    watch.names.clear()
    t = time.perf_counter()
    doc.recompute()
    return {"seconds": time.perf_counter() - t, "recomputed": list(watch.names)}


def main(args: dict) -> dict:
    import FreeCAD as App

    from moldtools.core.errors import InputError
    from moldtools.fc import make_project, session
    from moldtools.fc.project import export_project, projects

    watch = Recomputed()
    App.addDocumentObserver(watch)
    out: dict = {"freecad_version": App.Version()[:3]}
    doc = App.newDocument("Mold")
    try:
        make_project(doc, args["lumen"], args["centerline"], wall_mm=-1.0)
        out["bad_param"] = None
    except InputError as exc:
        out["bad_param"] = exc.message()
    out["objects_after_bad_param"] = len(doc.Objects)

    t = time.perf_counter()
    project = make_project(doc, args["lumen"], args["centerline"])
    out["make_s"] = time.perf_counter() - t
    out["build"] = recompute(doc, watch)
    out["built"] = state(doc, project)

    # one theta plane moved 1.5 mm along its normal and turned 2 deg about its critical edge
    steps = session.step_objects(project)
    plane = next(p for p in steps["parts"].Planes if p.Source == "theta" and p.Splits)
    out["moved_plane"] = {"name": plane.Name, "side": plane.Side, "splits": plane.Splits, "into": list(plane.Into)}
    plane.Offset = args["offset_mm"]
    plane.Tilt = args["tilt_deg"]
    out["edit"] = recompute(doc, watch)
    out["edited"] = state(doc, project)

    path = f"{args['tmp']}/mold.FCStd"
    doc.saveAs(path)
    names = {"project": project.Name}
    App.closeDocument(doc.Name)
    out["sessions_after_close"] = len(session._SESSIONS)
    t = time.perf_counter()
    doc = App.openDocument(path)
    out["reopen_s"] = time.perf_counter() - t
    project = doc.getObject(names["project"])
    out["reopened"] = state(doc, project)
    for obj in session.step_objects(project).values():
        obj.touch()
    out["recompute_reopened"] = recompute(doc, watch)
    out["recomputed_after_reopen"] = state(doc, project)

    steps = session.step_objects(project)
    steps["tbt"].Wall = args["wall_mm"]
    out["wall"] = recompute(doc, watch)
    out["walled"] = state(doc, project)

    t = time.perf_counter()
    files = export_project(projects(doc)[0], f"{args['tmp']}/export", picture=False)
    out["export_s"] = time.perf_counter() - t
    out["export"] = {k: str(v) for k, v in files.items()}
    report = json.loads(files["report"].read_text())
    out["report"] = {"parts": {p["name"]: p["volume_mm3"] for p in report["parts"]},
                     "params_wall": report["params"]["wall"]["wall_mm"], "planes": len(report["cutting_planes"])}
    # the same design headless (what `moldtools design --wall-mm` computes)
    from moldtools.core.case import load_case
    from moldtools.core.design import run_design
    from moldtools.fc.step_params import build_params

    t = time.perf_counter()
    headless = run_design(load_case(args["lumen"], args["centerline"]),
                          build_params({("wall", "wall_mm"): args["wall_mm"]}))
    out["headless_s"] = time.perf_counter() - t
    out["headless"] = {p.name: p.mesh.volume() for p in headless.parts}
    return out


harness.run(main)
