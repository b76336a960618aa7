"""freecadcmd: import LIDC0066 (and the built-in sample, IGES included) as Lumen +
Centerline objects, with timings; save, close, reopen, compare."""

from __future__ import annotations

import json
import time

import harness


def summary(lumen, centerline) -> dict:
    """What the test compares before and after the save/reopen."""
    shape = centerline.Shape
    return {
        "lumen_type": lumen.TypeId, "lumen_proxy": type(lumen.Proxy).__name__,
        "lumen_object_type": lumen.ObjectType,
        "facets": lumen.Mesh.CountFacets, "mesh_volume": lumen.Mesh.Volume, "mesh_solid": lumen.Mesh.isSolid(),
        "triangles": lumen.Triangles, "volume": lumen.Volume.Value, "watertight": lumen.Watertight,
        "units": lumen.Units, "lumen_source": lumen.SourceFile, "report": json.loads(lumen.Report),
        "centerline_type": centerline.TypeId, "centerline_proxy": type(centerline.Proxy).__name__,
        "tree_json": centerline.TreeJson, "branch_count": centerline.BranchCount,
        "bifurcations": centerline.Bifurcations, "endpoints": centerline.Endpoints, "points": centerline.Points,
        "max_generation": centerline.MaxGeneration, "root": list(centerline.Root),
        "warnings": list(centerline.Warnings), "warnings_mode": centerline.getEditorMode("Warnings"),
        "centerline_source": centerline.SourceFile,
        "linked_lumen": centerline.Lumen.Name if centerline.Lumen else None,
        "wires": len(shape.Wires), "edges": len(shape.Edges), "shape_length": shape.Length,
        "wire_vertex_counts": [len(w.Vertexes) for w in shape.Wires],
        "editor_modes": {p: centerline.getEditorMode(p) for p in ("BranchCount", "Root", "MaxGeneration", "TreeJson")},
        "lumen_editor_modes": {p: lumen.getEditorMode(p) for p in ("Triangles", "Volume", "Watertight")},
    }


def main(args: dict) -> dict:
    import FreeCAD as App

    from moldtools.core.errors import InputError
    from moldtools.core.case import load_case
    from moldtools.fc.airway import make_airway
    from moldtools.fc.centerline import make_centerline
    from moldtools.fc.lumen import make_lumen

    out: dict = {"imports": {}, "sample": {}}
    if "sample" in args:
        sample_doc = App.newDocument("Sample")
        for fmt, path in args["sample"]["centerlines"].items():
            # timed apart: reading/validating (core) and making the document objects (fc)
            t = time.perf_counter()
            case = load_case(args["sample"]["lumen"], path)
            t_case = time.perf_counter() - t
            t = time.perf_counter()
            lumen = make_lumen(sample_doc, case.lumen, case.lumen_report, args["sample"]["lumen"], case.origin_mm)
            centerline = make_centerline(sample_doc, case.tree, path, lumen=lumen)
            out["sample"][fmt] = {"load_case_s": t_case, "objects_s": time.perf_counter() - t,
                                  "triangles": lumen.Triangles,
                                  "facets": lumen.Mesh.CountFacets, "branches": centerline.BranchCount,
                                  "max_generation": centerline.MaxGeneration, "root": list(centerline.Root)}
        App.closeDocument(sample_doc.Name)
    doc = App.newDocument("Airway")
    for fmt, path in args["centerlines"].items():
        t = time.perf_counter()
        lumen, centerline = make_airway(doc, args["lumen"], path)
        out["imports"][fmt] = {"seconds": time.perf_counter() - t, "branches": centerline.BranchCount,
                               "lumen": lumen.Name, "centerline": centerline.Name}
    first = out["imports"][next(iter(args["centerlines"]))]
    lumen, centerline = doc.getObject(first["lumen"]), doc.getObject(first["centerline"])
    out["before"] = summary(lumen, centerline)

    n_objects = len(doc.Objects)
    try:
        make_airway(doc, args["bad_lumen"], next(iter(args["centerlines"].values())))
        out["bad_input"] = None
    except InputError as exc:
        out["bad_input"] = exc.message()
    out["objects_after_bad_input"] = len(doc.Objects) - n_objects

    # An older file lacks a property added later: onDocumentRestored must add it back.
    centerline.removeProperty("Warnings")
    path = f"{args['tmp']}/airway.FCStd"
    doc.saveAs(path)
    App.closeDocument(doc.Name)

    t = time.perf_counter()
    doc = App.openDocument(path)
    out["reopen_seconds"] = time.perf_counter() - t
    lumen, centerline = doc.getObject(first["lumen"]), doc.getObject(first["centerline"])
    out["after"] = summary(lumen, centerline)
    centerline.touch()
    doc.recompute()
    out["after_recompute"] = {"edges": len(centerline.Shape.Edges), "valid": centerline.isValid(),
                              "branch_count": centerline.BranchCount, "warnings": list(centerline.Warnings)}
    return out


harness.run(main)
