"""Write a design's files: one STL per part, the core, the TBT part, the 3MF, STEP when asked,
report.json, the pictures and report.html."""

from __future__ import annotations

import json
from collections.abc import Collection
from pathlib import Path

from moldtools.core.design import DesignResult
from moldtools.core.errors import GeometryError, InputError
from moldtools.core.geometry.exploded import assembled_view, exploded_view, planes_view
from moldtools.core.io.mesh_io import read_mesh, write_stl
from moldtools.core.io.report_html import write_report_html
from moldtools.core.io.step_write import export_step
from moldtools.core.io.threemf import read_3mf, write_3mf
from moldtools.core.io.staging import staged_output
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.printable import READ_BACK_REL, printable
from moldtools.core.geometry.render import write_png



def write_design(outdir: str | Path, result: DesignResult, picture: bool = True,
                 step: str | None = None, only: Collection[str] | None = None) -> dict[str, Path]:
    """Write one binary STL per part (`part_<name>.stl`), `core.stl`, `tbt_part.stl`, one
    `mold.3mf` with every part and the core (named, mm), `report.json`, the pictures
    (`exploded.png`, `assembled.png`, `cutting_planes.png`; not with picture=False) and
    `report.html`. `step` ("tessellated" or "brep", see `moldtools.core.io.step_write`):
    also `part_<name>.step`, `core.step` and `assembly.step`, each read back and checked.

    Every solid is checked watertight before anything is written, and read back and checked
    again after (watertight, same volume); the folder is replaced all-or-nothing. A design
    that failed its checks is written too (for inspection), with the failures in report.json:
    callers must look at `result.checks.passed`. `only`: the parts (and "core") to write, the
    others left out of the files and the 3MF (the report still has them all, without a file);
    InputError for a name the design does not have.
    """
    made = {p.name: p.mesh for p in result.parts} | {"core": result.core.core}
    if only is not None:
        unknown = sorted(set(only) - set(made))
        if unknown:
            raise InputError(f"no part named {', '.join(unknown)} in the design (it has {', '.join(made)})",
                             fix="choose among the design's parts and core")
        made = {n: m for n, m in made.items() if n in only}
        if not made:
            raise InputError("no part chosen to write", fix="choose at least one part or the core")
    made["tbt_part"] = result.tbt.part  # the cast: what every part is made for
    # back where the input has the airway, and float32-exact there (a float32 step at the
    # scanner's coordinates may be coarser than at the design's, where the steps made them so);
    # printable checks each is watertight as its STL reads (GeometryError, nothing written)
    solids = {name: printable(name, TriMesh(mesh.vertices + result.origin_mm, mesh.faces))
              for name, mesh in made.items()}
    written: dict[str, Path] = {}
    with staged_output(outdir) as tmp:
        files = {}
        for name, mesh in solids.items():
            fname = f"{name}.stl" if name in ("core", "tbt_part") else f"part_{name}.stl"
            write_stl(tmp / fname, mesh, name=f"MoldTools {name} (mm)")
            back = read_mesh(tmp / fname)
            if not back.is_watertight() or abs(back.volume() - mesh.volume()) > READ_BACK_REL * abs(mesh.volume()):
                raise GeometryError(f"{fname} does not read back as the solid written; nothing written")
            files[name] = fname
        printed = {n: m for n, m in solids.items() if n != "tbt_part"}
        write_3mf(tmp / "mold.3mf", printed, title="MoldTools mold parts and core")
        back3 = read_3mf(tmp / "mold.3mf")
        if list(back3) != list(printed) or any(
                not m.is_watertight() or abs(m.volume() - printed[n].volume()) > READ_BACK_REL * abs(printed[n].volume())
                for n, m in back3.items()):
            raise GeometryError("mold.3mf does not read back as the solids written; nothing written")
        files["3mf"] = "mold.3mf"
        steps = None
        if step is not None:
            steps = export_step(tmp, {n: tmp / files[n] for n in printed}, printed, step)
            files |= {f"step_{n}": f.path.name for n, f in steps.items()}
        pictures = {}
        if picture:
            for fname, caption, draw in _PICTURES:
                write_png(tmp / fname, draw(result))
                pictures[caption] = files[f"picture_{fname[:-4]}"] = fname
        report = result.report(files)
        if steps is not None:
            report["step"] = {"kind": step, "files": {n: f.to_dict() for n, f in steps.items()}}
        (tmp / "report.json").write_text(json.dumps(report, indent=1))
        files["report"] = "report.json"
        files["html"] = "report.html"
        write_report_html(tmp / "report.html", report, pictures, files)
    outdir = Path(outdir).resolve()
    for key, fname in files.items():
        written[key] = outdir / fname
    return written


# the pictures of report.html: file, caption, how it is drawn
_PICTURES = (("assembled.png", "the mold assembled, with the core's plate in its recess", assembled_view),
             ("exploded.png", "exploded: each part moved along its pull, the core lifted out of the silicone",
              exploded_view),
             ("cutting_planes.png", "critical edges (red) and cutting planes (as in the table) on the silicone piece",
              planes_view))
