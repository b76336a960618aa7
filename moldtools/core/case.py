"""An airway case: the lumen surface and the centerline tree of one patient, loaded together."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from moldtools.core.cancel import checkpoint
from moldtools.core.steps.s01_centerline_tree import TreeParams, build_tree
from moldtools.core.errors import InputError
from moldtools.core.io.centerline_io import RawCenterline, read_centerline
from moldtools.core.geometry.lumen import LumenReport, load_lumen
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.placement import design_origin, input_origin
from moldtools.core.geometry.tree import CenterlineTree

# formats whose coordinates carry no unit of their own: they follow the lumen's --units
_UNITLESS = (".csv", ".txt", ".vtk", ".vtp")


@dataclass
class AirwayCase:
    """Lumen (mm, validated), its load report, and the centerline tree built against it.
    Lumen and tree are in the design's place: moved by `-origin_mm` from the input's
    coordinates (see `moldtools.core.geometry.placement`); the report is the file's."""

    lumen: TriMesh
    lumen_report: LumenReport
    tree: CenterlineTree
    origin_mm: np.ndarray = field(default_factory=lambda: np.zeros(3))


def load_case(lumen_path: str | Path, centerline_path: str | Path, units: str | None = None,
              root_mm: tuple[float, float, float] | None = None,
              params: TreeParams | None = None, scale: float = 1.0, centerline_lps: bool = False) -> AirwayCase:
    """Load and check both files; the centerline is trimmed to the lumen and its branch radii
    measured from it (InputError if what is left does not fit the lumen). `units` is the lumen
    file's unit; a CSV/VTK centerline (no unit of its own) is scaled with it, IGES and Slicer
    files carry their units. `centerline_lps`: the centerline is in LPS and the lumen in RAS
    (or the reverse, a common mix-up with 3D Slicer): its x and y are negated. `scale` then
    sizes both about the origin (an adult CT made child-sized: about 0.6 for a child of ~110 cm).
    `root_mm` is in the input's coordinates, as the files are (read off the scan: it is sized
    with them)."""
    if not (np.isfinite(scale) and 0.1 <= scale <= 10.0):
        raise InputError(f"scale factor {scale} is outside 0.1-10", path=lumen_path,
                         fix="give --scale 0.6 to make an adult airway child-sized, or leave it out (1)")
    lumen, report = load_lumen(lumen_path, units)
    checkpoint()  # a Cancel while the files are read (the workbench's import) stops here
    raw = read_centerline(centerline_path)
    checkpoint()
    if report.scale != 1.0 and Path(centerline_path).name.lower().endswith(_UNITLESS):
        raw = _scaled(raw, report.scale)
    if centerline_lps:
        raw = _scaled(raw, np.array([-1.0, -1.0, 1.0]))
    if scale != 1.0:
        lumen = TriMesh(lumen.vertices * scale, lumen.faces)
        report = replace(report, volume_mm3=report.volume_mm3 * scale**3,
                         bbox_mm=tuple(np.asarray(b) * scale for b in report.bbox_mm))
        raw = _scaled(raw, scale)
    origin = design_origin(lumen.vertices)
    lumen = _in_design_place(lumen, origin)
    raw = _moved(raw, -origin)
    base = params if params is not None else TreeParams()
    root = root_mm if root_mm is not None else base.root_mm
    tree_params = TreeParams(base.gap_mm, None if root is None else tuple(np.asarray(root, float) * scale - origin),
                             base.overlap_factor, base.piece_fraction)
    checkpoint()
    with input_origin(origin):
        tree = build_tree(raw, lumen, tree_params)
    # the tree as its JSON form holds it (points to 1e-6 mm), as FreeCAD's Centerline object
    # gives it back: the CLI and the document make the same design
    return AirwayCase(lumen, report, CenterlineTree.from_dict(tree.to_dict()), origin)


def _in_design_place(lumen: TriMesh, origin: np.ndarray) -> TriMesh:
    """The lumen moved by `-origin`, float32 (as FreeCAD holds a mesh, and an STL: the Lumen
    object gives back this lumen), its vertices in the order of their coordinates there. The
    reader welds corners in an order that hashes their bits, so the same airway moved gets
    its vertices in another order, and the booleans and samples that follow differ in their
    last digits (a demolding check counted a ray more on Debian 13)."""
    v = (lumen.vertices - origin).astype(np.float32).astype(np.float64)
    order = np.lexsort((v[:, 2], v[:, 1], v[:, 0]))
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    return TriMesh(v[order], rank[lumen.faces])


# a CSV's decimal digits parse to float64 with ~1e-13 mm of rounding that depends on where the
# airway lies; rounded to 1e-6 mm (the digits a tree keeps in JSON: the FreeCAD Centerline's),
# the same centerline moved by an offset almost always gets the same design coordinates, as
# its lumen does exactly (see design_origin)
_CENTERLINE_DIGITS = 6


def _moved(raw: RawCenterline, offset: np.ndarray) -> RawCenterline:
    """The centerline moved by `offset`, its points rounded to _CENTERLINE_DIGITS."""
    return RawCenterline([np.round(np.asarray(p, float) + offset, _CENTERLINE_DIGITS) for p in raw.polylines],
                         raw.branch_ids, raw.parent_ids, raw.radii, raw.source)


def _scaled(raw: RawCenterline, factor: float | np.ndarray) -> RawCenterline:
    """The centerline with its coordinates multiplied by `factor` (a number, or one per axis:
    a mirror); radii by its linear size."""
    size = float(np.abs(np.prod(np.broadcast_to(factor, 3)))) ** (1.0 / 3.0)
    return RawCenterline([p * factor for p in raw.polylines], raw.branch_ids, raw.parent_ids,
                         None if raw.radii is None else [r * size for r in raw.radii], raw.source)


def case_summary(case: AirwayCase) -> dict:
    """The `inspect` summary: lumen figures and the tree's counts."""
    r, t = case.lumen_report, case.tree
    return {
        "lumen": {
            "triangles": int(r.triangles),
            "watertight": bool(r.watertight),
            "volume_mm3": round(float(r.volume_mm3), 3),
            "bbox_mm": [[round(float(v), 3) for v in r.bbox_mm[0]],
                        [round(float(v), 3) for v in r.bbox_mm[1]]],
        },
        "centerline": {
            "branches": len(t.branches),
            "bifurcations": int(sum(1 for b in t.branches if len(b.children) >= 2)),
            "endpoints": int(len(t.endpoints)),
            "root": [round(float(v), 3) for v in np.asarray(t.root_point) + case.origin_mm],
            "max_generation": int(t.max_generation),
            "points": int(t.n_points),
            "warnings": list(t.warnings),
        },
    }
