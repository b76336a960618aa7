"""Centerline import: IGES curves, VTK legacy and XML polydata, Slicer markups JSON, CSV.

Every reader returns a `RawCenterline`: unordered polylines in mm, as the file holds them,
possibly reversed, split at arbitrary points or overlapping (VMTK writes one line per
inlet->outlet path). Turning them into a rooted tree is `moldtools.core.steps.s01_centerline_tree`'s job.
A file that cannot be read raises `InputError` naming the file, the problem and the fix.
"""

from __future__ import annotations

import csv
import io
import json
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from moldtools.core.errors import InputError
from moldtools.core.io.occt_quiet import occt_quiet

# IGES curves are discretised at this arc-length step (OCCT works in mm after unit conversion)
IGES_SPACING_MM = 0.25

FORMATS = ".igs/.iges, .vtk, .vtp, .mrk.json/.json (3D Slicer markups), .csv/.txt"
_RADIUS_NAMES = ("radius", "radius_mm", "maximuminscribedsphereradius", "r")
_BRANCH_NAMES = ("branch", "branch_id", "branchid", "id", "segment", "segment_id", "label")
_PARENT_NAMES = ("parent", "parent_id", "parentid")
_INDEX_NAMES = ("point_index", "pointindex", "index", "point_id")


@dataclass
class RawCenterline:
    """Polylines (each (n, 3), mm) as read, with the file's own ids and radii where it has them."""

    polylines: list[np.ndarray]
    branch_ids: list[int] | None = None
    parent_ids: list[int] | None = None
    radii: list[np.ndarray] | None = None  # per point, mm, aligned with `polylines`
    source: str = ""  # the file it came from

    @property
    def n_points(self) -> int:
        return int(sum(len(p) for p in self.polylines))


def read_centerline(path: str | Path) -> RawCenterline:
    """Read a centerline file; the format follows the file name's extension."""
    p = Path(path)
    if not p.is_file():
        raise InputError("centerline file not found", path=p, fix="check the path")
    name = p.name.lower()
    if name.endswith((".igs", ".iges")):
        raw = _read_iges(p)
    elif name.endswith(".vtk"):
        raw = _read_vtk(p, xml=False)
    elif name.endswith(".vtp"):
        raw = _read_vtk(p, xml=True)
    elif name.endswith(".json"):
        raw = _read_slicer_json(p)
    elif name.endswith((".csv", ".txt")):
        raw = _read_csv(p)
    else:
        raise InputError(f"unknown centerline format '{p.suffix}'", path=p,
                         fix=f"give one of {FORMATS}")
    return _cleaned(raw, p)


def _cleaned(raw: RawCenterline, path: Path) -> RawCenterline:
    """Drop repeated consecutive points and polylines shorter than two distinct points."""
    keep_lines, keep_ids, keep_par, keep_rad = [], [], [], []
    for i, line in enumerate(raw.polylines):
        line = np.asarray(line, dtype=np.float64).reshape(-1, 3)
        if not np.isfinite(line).all():
            raise InputError(f"polyline {i} has non-numeric or infinite coordinates", path=path,
                             fix="re-export the centerline")
        step = np.linalg.norm(np.diff(line, axis=0), axis=1)
        keep = np.concatenate([[True], step > 1e-9])
        if keep.sum() < 2:
            continue
        keep_lines.append(line[keep])
        if raw.branch_ids is not None:
            keep_ids.append(raw.branch_ids[i])
        if raw.parent_ids is not None:
            keep_par.append(raw.parent_ids[i])
        if raw.radii is not None:
            keep_rad.append(np.asarray(raw.radii[i], dtype=np.float64)[keep])
    if not keep_lines:
        raise InputError("no polyline with two or more distinct points", path=path,
                         fix="export the centerline as curves or polylines, not single points")
    return RawCenterline(
        keep_lines,
        keep_ids if raw.branch_ids is not None else None,
        keep_par if raw.parent_ids is not None else None,
        keep_rad if raw.radii is not None else None,
        raw.source,
    )


# --- IGES (OCCT through cadquery's OCP) -------------------------------------------------------
def _edge_points(edge, spacing_mm: float) -> np.ndarray:
    """Points along one edge at equal arc-length steps of at most `spacing_mm`, in the
    edge's own orientation (dense enough to measure radii and to place junctions)."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.GCPnts import GCPnts_AbscissaPoint, GCPnts_UniformAbscissa
    from OCP.TopAbs import TopAbs_REVERSED

    curve = BRepAdaptor_Curve(edge)
    length = GCPnts_AbscissaPoint.Length_s(curve)
    n = max(2, int(np.ceil(length / spacing_mm)) + 1)
    sampler = GCPnts_UniformAbscissa(curve, n)
    if sampler.IsDone() and sampler.NbPoints() >= 2:
        params = [sampler.Parameter(i) for i in range(1, sampler.NbPoints() + 1)]
    else:
        params = [curve.FirstParameter(), curve.LastParameter()]
    pts = [curve.Value(t) for t in params]
    out = np.array([[q.X(), q.Y(), q.Z()] for q in pts])
    return out[::-1] if edge.Orientation() == TopAbs_REVERSED else out


def _read_iges(path: Path, spacing_mm: float = IGES_SPACING_MM) -> RawCenterline:
    """Every curve in the file (any entity type OCCT translates: 100-126, composites, with
    their 124 transforms), one polyline per wire (edges chained in order) or free edge."""
    from OCP.BRepTools import BRepTools_WireExplorer
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.IGESControl import IGESControl_Reader
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_WIRE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    with occt_quiet():
        reader = IGESControl_Reader()
        status = reader.ReadFile(str(path))
        if status != IFSelect_RetDone:
            raise InputError("not a readable IGES file", path=path,
                             fix="export the centerline from your CAD or segmentation tool as IGES "
                                 "curves (or use CSV/VTK)")
        reader.TransferRoots()
        shape = reader.OneShape()
    if shape.IsNull():
        raise InputError("the IGES file holds no curve OCCT can translate", path=path,
                         fix="export the centerline as IGES curves (entity 106, 110, 112 or 126)")
    lines = []
    wires = TopExp_Explorer(shape, TopAbs_WIRE)
    while wires.More():
        chain: list[np.ndarray] = []
        walker = BRepTools_WireExplorer(TopoDS.Wire_s(wires.Current()))
        while walker.More():
            pts = _edge_points(walker.Current(), spacing_mm)
            chain.append(pts if not chain else pts[1:])
            walker.Next()
        if chain:
            lines.append(np.vstack(chain))
        wires.Next()
    free = TopExp_Explorer(shape, TopAbs_EDGE, TopAbs_WIRE)  # edges not inside a wire
    while free.More():
        lines.append(_edge_points(TopoDS.Edge_s(free.Current()), spacing_mm))
        free.Next()
    if not lines:
        raise InputError("the IGES file holds no curves", path=path,
                         fix="export the centerline as IGES curves (entity 106, 110, 112 or 126)")
    return RawCenterline(lines, source=str(path))


# --- VTK legacy (.vtk) and XML PolyData (.vtp), read by VTK itself ----------------------------
def _array(data, names: tuple[str, ...]):
    """The first array whose name matches one of `names` (case-insensitive), else None."""
    from vtkmodules.util.numpy_support import vtk_to_numpy

    wanted = {n.lower() for n in names}
    for i in range(data.GetNumberOfArrays()):
        name = data.GetArrayName(i)
        if name and name.lower() in wanted:
            return vtk_to_numpy(data.GetArray(i))
    return None


@contextmanager
def _vtk_quiet() -> Iterator[None]:
    """Route VTK's own error and warning text (its parsers print to stderr) into a string
    window: bad files are reported once, as an InputError."""
    from vtkmodules.vtkCommonCore import vtkLogger, vtkOutputWindow, vtkStringOutputWindow

    previous = vtkOutputWindow.GetInstance()
    level = vtkLogger.GetCurrentVerbosityCutoff()
    vtkOutputWindow.SetInstance(vtkStringOutputWindow())
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    try:
        yield
    finally:
        vtkLogger.SetStderrVerbosity(vtkLogger.ConvertToVerbosity(level))
        vtkOutputWindow.SetInstance(previous)


def _read_vtk(path: Path, xml: bool) -> RawCenterline:
    """Polylines from the LINES cells; cell data BranchId/ParentId and point data Radius
    (or VMTK's MaximumInscribedSphereRadius) when present. All XML encodings (ascii, base64,
    appended raw/base64, zlib/lz4/lzma) and legacy ascii/binary are VTK's own readers' work."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonCore import vtkCommand

    if xml:
        from vtkmodules.vtkIOXML import vtkXMLPolyDataReader as Reader
    else:
        from vtkmodules.vtkIOLegacy import vtkPolyDataReader as Reader
    errors: list[str] = []
    reader = Reader()
    reader.AddObserver(vtkCommand.ErrorEvent, lambda obj, ev: errors.append(ev))
    if xml:
        reader.GetExecutive().AddObserver(vtkCommand.ErrorEvent, lambda obj, ev: errors.append(ev))
    reader.SetFileName(str(path))
    with _vtk_quiet():
        if not xml and not reader.IsFilePolyData():
            raise InputError("not a VTK legacy POLYDATA file", path=path,
                             fix="save the centerline as polydata (vmtkcenterlines -ofile x.vtk)")
        reader.Update()
    poly = reader.GetOutput()
    if errors or poly is None or poly.GetNumberOfPoints() == 0:
        raise InputError("VTK could not read any points from this file", path=path,
                         fix="check that the file is complete and is VTK PolyData "
                             "(.vtp XML or legacy .vtk)")
    cells = poly.GetLines()
    if cells.GetNumberOfCells() == 0:
        raise InputError("the polydata holds no LINES (polyline) cells", path=path,
                         fix="export the centerline as lines, not as a surface or points")
    points = vtk_to_numpy(poly.GetPoints().GetData()).astype(np.float64)
    offsets = vtk_to_numpy(cells.GetOffsetsArray()).astype(np.int64)
    conn = vtk_to_numpy(cells.GetConnectivityArray()).astype(np.int64)
    index = [conn[offsets[i]:offsets[i + 1]] for i in range(len(offsets) - 1)]
    radius = _array(poly.GetPointData(), _RADIUS_NAMES)
    # the LINES cells come first in the polydata's cell order (verts, lines, polys, strips)
    first = poly.GetVerts().GetNumberOfCells()
    cell_ids = _array(poly.GetCellData(), ("branchid", "branch_id", "branch"))
    cell_par = _array(poly.GetCellData(), _PARENT_NAMES)
    n = len(index)
    return RawCenterline(
        [points[ix] for ix in index],
        [int(v) for v in cell_ids[first:first + n]] if cell_ids is not None else None,
        [int(v) for v in cell_par[first:first + n]] if cell_par is not None else None,
        [radius[ix].astype(np.float64) for ix in index] if radius is not None else None,
        str(path),
    )


# --- 3D Slicer markups JSON -------------------------------------------------------------------
def _read_slicer_json(path: Path) -> RawCenterline:
    """Curves of a Slicer markups file (.mrk.json), converted to RAS mm; per-point Radius
    from the 'Radius' measurement (SlicerVMTK writes it) when present."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"not valid JSON ({exc})", path=path,
                         fix="save the curve from 3D Slicer as a markups .mrk.json file") from None
    markups = doc.get("markups") if isinstance(doc, dict) else None
    if not isinstance(markups, list) or not markups:
        raise InputError("no 'markups' list: not a 3D Slicer markups file", path=path,
                         fix="save the curve from 3D Slicer as a markups .mrk.json file")
    lines, radii = [], []
    for m in markups:
        kind = str(m.get("type", ""))
        if kind not in ("Curve", "ClosedCurve", "Line"):
            raise InputError(f"markup of type '{kind}' is not a curve", path=path,
                             fix="export the centerline as a Slicer markups Curve "
                                 "(SlicerVMTK 'Extract centerline' -> curve)")
        units = m.get("coordinateUnits", "mm")
        if units != "mm":
            raise InputError(f"coordinate units '{units}' (only mm is supported)", path=path,
                             fix="set the markup's coordinate units to mm in Slicer")
        system = m.get("coordinateSystem", "LPS")
        if system not in ("LPS", "RAS"):
            raise InputError(f"unknown coordinate system '{system}'", path=path,
                             fix="save the markups in LPS or RAS")
        try:
            pts = np.array([cp["position"] for cp in m.get("controlPoints", [])], dtype=np.float64)
        except (KeyError, TypeError, ValueError):
            raise InputError("a control point has no valid 'position'", path=path,
                             fix="re-save the curve from 3D Slicer") from None
        pts = pts.reshape(-1, 3)
        if system == "LPS":  # RAS = (-L, -P, S)
            pts = pts * np.array([-1.0, -1.0, 1.0])
        lines.append(pts)
        values = next((ms.get("controlPointValues") for ms in m.get("measurements", [])
                       if str(ms.get("name", "")).lower() == "radius"), None)
        radii.append(np.asarray(values, dtype=np.float64).reshape(-1)
                     if values is not None and len(values) == len(pts) else None)
    have_radius = all(r is not None for r in radii)
    return RawCenterline(lines, radii=radii if have_radius else None,
                         source=str(path))


# --- CSV ----------------------------------------------------------------------------------------
def _column(header: list[str], names: tuple[str, ...]) -> int | None:
    for i, h in enumerate(header):
        if h in names:
            return i
    return None


def _read_csv(path: Path) -> RawCenterline:
    """`x,y,z[,branch]` with or without a header, or named columns such as
    branch_id,parent_id,generation,point_index,x_mm,y_mm,z_mm,radius_mm. Comma, semicolon,
    tab or blank separated. Points are grouped per branch in file order (sorted by
    point_index when there is one)."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise InputError("not a text file", path=path,
                         fix="give the centerline as a CSV text file: x,y,z[,branch]") from None
    rows_text = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows_text:
        raise InputError("the file is empty", path=path, fix="give one point per line: x,y,z[,branch]")
    sample = rows_text[0]
    delim = next((d for d in (",", ";", "\t") if d in sample), None)
    if delim is None:
        rows = [re.split(r"\s+", ln.strip()) for ln in rows_text]
    else:
        rows = [[c.strip() for c in r] for r in csv.reader(io.StringIO("\n".join(rows_text)),
                                                               delimiter=delim)]
    header = None
    try:
        [float(c) for c in rows[0]]
    except ValueError:
        header = [re.sub(r"[\s\[\]()]", "", h).lower() for h in rows[0]]
        rows = rows[1:]
    if header is not None:
        cx = _column(header, ("x", "x_mm", "px", "position_x", "xmm"))
        cy = _column(header, ("y", "y_mm", "py", "position_y", "ymm"))
        cz = _column(header, ("z", "z_mm", "pz", "position_z", "zmm"))
        if None in (cx, cy, cz):
            raise InputError(f"no x, y, z columns in the header {rows_text[0]!r}", path=path,
                             fix="name the coordinate columns x,y,z (or x_mm,y_mm,z_mm)")
        cb = _column(header, _BRANCH_NAMES)
        cp = _column(header, _PARENT_NAMES)
        cr = _column(header, _RADIUS_NAMES)
        ci = _column(header, _INDEX_NAMES)
    else:
        width = len(rows[0])
        if width not in (3, 4):
            raise InputError(f"{width} columns without a header", path=path,
                             fix="give x,y,z[,branch] per line, or add a header naming the columns")
        cx, cy, cz, cb, cp, cr, ci = 0, 1, 2, (3 if width == 4 else None), None, None, None
    try:
        table = np.array([[float(r[c]) if c is not None else np.nan
                           for c in (cx, cy, cz, cb, cp, cr, ci)] for r in rows], dtype=np.float64)
    except (ValueError, IndexError) as exc:
        raise InputError(f"a row is not numeric or is short ({exc})", path=path,
                         fix="every line needs the same numeric columns: x,y,z[,branch]") from None
    if len(table) < 2:
        raise InputError("fewer than two points", path=path, fix="give one point per line")
    if cb is None:
        return RawCenterline([table[:, :3]],
                             radii=[table[:, 5]] if cr is not None else None,
                             source=str(path))
    ids = table[:, 3].astype(np.int64)
    order = list(dict.fromkeys(ids.tolist()))  # branches in order of first appearance
    lines, parents, radii = [], [], []
    for b in order:
        sel = np.flatnonzero(ids == b)
        if ci is not None:
            sel = sel[np.argsort(table[sel, 6], kind="stable")]
        lines.append(table[sel, :3])
        parents.append(int(table[sel[0], 4]) if cp is not None else None)
        radii.append(table[sel, 5])
    return RawCenterline(lines, [int(b) for b in order],
                         parents if cp is not None else None,
                         radii if cr is not None else None, str(path))
