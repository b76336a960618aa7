"""STEP files of the mold for CAD users, written with the OCCT 7.9 of the venv's OCP (never
FreeCAD's older OCCT, which cannot write tessellated STEP).

Two kinds, both made from the STL files as written (the same float32 triangles the printer
gets; OCCT's `RWStl` reads them into a `Poly_Triangulation` in C++, far faster than filling
one node by node from Python):

- "tessellated" (default): AP242 (OCCT 7.8+ writes tessellated geometry only with the schema
  AP242DIS) with `write.step.tessellated` on: each solid is one TESSELLATED_SOLID holding
  one TRIANGULATED_FACE, built as a face that carries the triangulation and no surface.
  Measured on the 200k sample: ~8 MB and ~1 s (written and read back) per 100k triangles;
  the whole design (14 parts and the core, then all again in assembly.step) 45 MB in 5-9 s.
- "brep": a faceted B-rep in AP214 (planar faces, shared edges: a valid closed shell), with
  coplanar facets merged into one planar face each (`moldtools.core.io.step_brep`), so a
  CAD user gets a few big faces on the flat sides of a part. The curved cavity stays one face
  per triangle, so it is big and slow: ~1.4 ms and ~2.2 KB per face (B5 of the 200k sample,
  22,922 triangles -> 20,138 faces: 32 s, 51 MB): only when asked.

Every solid is named (XDE product names: `A1`, ..., `core`); `assembly.step` holds all of
them as named components of one assembly. Every file is read back with OCCT before the
folder is committed: the names and the solid count must be as written, and each solid's
volume (from the read-back triangulation for the tessellated kind, from the exact planes
for the B-rep) within 0.1 % of the mesh's.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from moldtools.core.errors import GeometryError, InputError
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.io.occt_quiet import occt_quiet

STEP_KINDS = ("tessellated", "brep")
# read-back volume against the mesh's: 0.1 % (the figure); float32 corners move a
# volume by ~1e-7 of itself and merging coplanar facets by less, so more means a broken file
_VOLUME_REL = 1e-3
# schema and tessellation switch of each kind (Interface_Static names, OCCT 7.9)
_SETTINGS = {"tessellated": ("AP242DIS", 1), "brep": ("AP214IS", 0)}


@dataclass
class StepFile:
    """One STEP file as written and read back: its solids' read-back volumes by name (mm3),
    the faces it holds, its size and the seconds spent building, writing and reading it."""

    path: Path
    volumes_mm3: dict[str, float]
    faces: int
    bytes: int
    seconds: float

    def to_dict(self) -> dict:
        return {"file": self.path.name, "solids": len(self.volumes_mm3), "faces": self.faces,
                "bytes": self.bytes, "time_s": round(self.seconds, 3)}


def export_step(folder: Path, stl_files: dict[str, Path], meshes: dict[str, TriMesh],
                kind: str = "tessellated") -> dict[str, StepFile]:
    """Write `part_<name>.step` (or `<name>.step` for the core) per solid and `assembly.step`
    with all of them, into `folder`, from the STL files written there; read each back and
    check it (GeometryError naming the file otherwise). Returns the files by solid name, and
    the assembly under "assembly"."""
    if kind not in STEP_KINDS:
        raise InputError(f"STEP kind {kind!r} is not one of {', '.join(STEP_KINDS)}",
                         fix="write tessellated STEP (the default) or give --step-brep")
    shapes: dict[str, object] = {}
    built_s: dict[str, float] = {}
    for name, stl in stl_files.items():
        t0 = time.perf_counter()
        shapes[name] = _solid_from_stl(stl, kind)
        built_s[name] = time.perf_counter() - t0
    out: dict[str, StepFile] = {}
    for name, shape in shapes.items():
        fname = f"{name}.step" if name == "core" else f"part_{name}.step"
        out[name] = _write_checked(folder / fname, {name: shape}, {name: meshes[name]}, kind, None, built_s[name])
    out["assembly"] = _write_checked(folder / "assembly.step", shapes, meshes, kind, "MoldTools mold", 0.0)
    return out


def _write_checked(path: Path, shapes: dict, meshes: dict[str, TriMesh], kind: str, assembly: str | None,
                   built_s: float) -> StepFile:
    t0 = time.perf_counter()
    write_step(path, shapes, kind, assembly)
    back = read_step(path)
    if sorted(back) != sorted(shapes):
        raise GeometryError(f"{path.name} reads back with solids {sorted(back)}, not {sorted(shapes)}; nothing written")
    volumes, faces = {}, 0
    for name, shape in back.items():
        volumes[name] = solid_volume(shape)
        faces += count_shapes(shape, "FACE")
        want = meshes[name].volume()
        if abs(volumes[name] - want) > _VOLUME_REL * abs(want):
            raise GeometryError(f"{path.name}: {name} reads back with {volumes[name]:.3f} mm3, not the mesh's "
                                f"{want:.3f} mm3; nothing written")
    return StepFile(path, volumes, faces, path.stat().st_size, built_s + time.perf_counter() - t0)


def _solid_from_stl(stl: Path, kind: str):
    """A TopoDS_Solid of the closed STL: one face carrying the triangulation (tessellated),
    or planar faces with coplanar facets merged (brep)."""
    if kind == "brep":
        from moldtools.core.io.mesh_io import read_mesh
        from moldtools.core.io.step_brep import faceted_solid

        return faceted_solid(read_mesh(stl), stl.stem)
    from OCP.RWStl import RWStl

    triangulation = RWStl.ReadFile_s(str(stl))
    if triangulation is None or triangulation.NbTriangles() == 0:
        raise GeometryError(f"{stl.name} could not be read by OCCT for the STEP export; nothing written")
    from OCP.BRep import BRep_Builder
    from OCP.TopoDS import TopoDS_Face, TopoDS_Shell, TopoDS_Solid

    builder = BRep_Builder()
    face, shell, solid = TopoDS_Face(), TopoDS_Shell(), TopoDS_Solid()
    builder.MakeFace(face, triangulation)
    builder.MakeShell(shell)
    builder.Add(shell, face)
    shell.Closed(True)
    builder.MakeSolid(solid)
    builder.Add(solid, shell)
    return solid


@contextlib.contextmanager
def _step_settings(kind: str) -> Iterator[None]:
    """The kind's schema and tessellation switch for one write; the process-wide values are
    put back after (other OCCT users in the process, cadquery's exporters, keep theirs)."""
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_Controller

    STEPControl_Controller.Init_s()  # registers the write.step.* parameters
    schema, tessellated = _SETTINGS[kind]
    before = (Interface_Static.CVal_s("write.step.schema"), Interface_Static.IVal_s("write.step.tessellated"),
              Interface_Static.CVal_s("write.step.unit"))
    ok = (Interface_Static.SetCVal_s("write.step.schema", schema)
          and Interface_Static.SetIVal_s("write.step.tessellated", tessellated)
          and Interface_Static.SetCVal_s("write.step.unit", "MM"))
    if not ok:
        raise GeometryError(f"this OCCT does not accept the STEP settings {schema}/tessellated={tessellated}")
    try:
        yield
    finally:
        Interface_Static.SetCVal_s("write.step.schema", before[0])
        Interface_Static.SetIVal_s("write.step.tessellated", before[1])
        Interface_Static.SetCVal_s("write.step.unit", before[2])


def _new_document():
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFApp import XCAFApp_Application

    doc = TDocStd_Document(TCollection_ExtendedString("MDTV-XCAF"))
    XCAFApp_Application.GetApplication_s().InitDocument(doc)
    return doc


def write_step(path: Path, shapes: dict, kind: str = "tessellated", assembly: str | None = None) -> None:
    """Write named OCCT solids (mm) as one STEP file: one product per solid, or, with
    `assembly`, one assembly of that name with each solid a named component."""
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TopLoc import TopLoc_Location
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    doc = _new_document()
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    root = None
    if assembly is not None:
        root = tool.NewShape()
        TDataStd_Name.Set_s(root, TCollection_ExtendedString(assembly))
    for name, shape in shapes.items():
        label = tool.AddShape(shape, False)
        TDataStd_Name.Set_s(label, TCollection_ExtendedString(name))
        if root is not None:
            TDataStd_Name.Set_s(tool.AddComponent(root, label, TopLoc_Location()), TCollection_ExtendedString(name))
    if root is not None:
        tool.UpdateAssemblies()
    with _step_settings(kind), occt_quiet():
        writer = STEPCAFControl_Writer()
        writer.SetNameMode(True)
        if not writer.Perform(doc, str(path)):
            raise GeometryError(f"OCCT could not write {path.name}; nothing written")


def read_step(path: Path) -> dict[str, object]:
    """The solids of a STEP file by product name (components of an assembly, or the file's
    top-level shapes); InputError for a file OCCT cannot read."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TDF import TDF_Label, TDF_LabelSequence
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    reader = STEPCAFControl_Reader()
    reader.SetNameMode(True)
    doc = _new_document()
    with occt_quiet():
        if reader.ReadFile(str(path)) != IFSelect_RetDone or not reader.Transfer(doc):
            raise InputError("OCCT cannot read this STEP file", path=path, fix="write it again")
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    free = TDF_LabelSequence()
    tool.GetFreeShapes(free)
    solids: dict[str, object] = {}
    for i in range(1, free.Length() + 1):
        label = free.Value(i)
        if tool.IsAssembly_s(label):
            comps = TDF_LabelSequence()
            tool.GetComponents_s(label, comps)
            for j in range(1, comps.Length() + 1):
                ref = TDF_Label()
                tool.GetReferredShape_s(comps.Value(j), ref)
                _add_solids(solids, _label_name(ref), tool.GetShape_s(ref))
        else:
            _add_solids(solids, _label_name(label), tool.GetShape_s(label))
    return solids


def _add_solids(solids: dict, name: str, shape) -> None:
    """One entry per solid: the name alone for one solid, name#k for more (a broken file)."""
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    found = []
    explorer = TopExp_Explorer(shape, TopAbs_SOLID)
    while explorer.More():
        found.append(explorer.Current())
        explorer.Next()
    for k, s in enumerate(found):
        solids[name if len(found) == 1 else f"{name}#{k + 1}"] = s


def _label_name(label) -> str:
    from OCP.TDataStd import TDataStd_Name

    attr = TDataStd_Name()
    return attr.Get().ToExtString() if label.FindAttribute(TDataStd_Name.GetID_s(), attr) else ""


def solid_volume(shape) -> float:
    """Volume (mm3) of a solid: from its faces' triangulations where a face has no surface
    (tessellated STEP), from the exact surfaces otherwise."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    # OnlyClosed=False: a tessellated shell read back is not flagged closed; SkipShared=False;
    # UseTriangulation=True is used only by faces that have no surface
    BRepGProp.VolumeProperties_s(shape, props, False, False, True)
    return float(props.Mass())


def count_shapes(shape, kind: str) -> int:
    """How many sub-shapes of a kind ("FACE", "SOLID", ...) the shape holds."""
    from OCP import TopAbs
    from OCP.TopExp import TopExp_Explorer

    n, explorer = 0, TopExp_Explorer(shape, getattr(TopAbs, f"TopAbs_{kind}"))
    while explorer.More():
        n += 1
        explorer.Next()
    return n
