"""freecadcmd: FreeCAD's own parser reads package.xml (what the Addon Manager uses)."""

from __future__ import annotations

import harness


def main(args: dict) -> dict:
    import FreeCAD

    md = FreeCAD.Metadata(args["package_xml"])
    workbenches = md.Content.get("workbench", [])
    return {
        "name": md.Name, "version": md.Version, "licenses": [lic["name"] for lic in md.License],
        "depends": [d["package"] for d in md.Depend],
        "workbenches": [{"classname": w.Classname, "subdirectory": w.Subdirectory, "icon": w.Icon}
                        for w in workbenches],
    }


harness.run(main)
