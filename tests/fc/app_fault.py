"""freecadcmd: a step that fails by a fault of ours (not a user's error) on a project of the
small sample: one message on the step, later steps waiting, no traceback in FreeCAD's
output, the traceback in MoldTools-errors.log; the step runs again once the fault is gone."""

from __future__ import annotations

import harness


def main(args: dict) -> dict:
    import FreeCAD as App

    import moldtools.core.pipeline as pipeline
    from moldtools.fc.project import make_project
    from moldtools.fc.session import step_objects

    doc = App.newDocument("Fault")
    project = make_project(doc, args["lumen"], args["centerline"])
    objs = step_objects(project)
    real = pipeline.simplify_tree

    def broken(*_args, **_kwargs):
        raise RuntimeError("injected fault")

    pipeline.simplify_tree = broken
    try:
        doc.recompute([objs["tree"], objs["frame"]])
    finally:
        pipeline.simplify_tree = real
    out = {"tree": objs["tree"].Status, "frame": objs["frame"].Status, "stamp": objs["tree"].ResultStamp}
    log = f"{App.getUserAppDataDir()}/MoldTools-errors.log"
    with open(log, encoding="utf-8") as f:
        out["log"] = f.read()
    objs["tree"].touch()
    doc.recompute([objs["tree"], objs["frame"]])
    out["again"] = {"tree": objs["tree"].Status, "frame": objs["frame"].Status,
                    "stamped": bool(objs["tree"].ResultStamp and objs["frame"].ResultStamp)}
    return out


harness.run(main)
