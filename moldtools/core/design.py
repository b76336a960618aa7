"""The whole mold design (paper 2.2, 3.2-3.3, 4.2-4.4) as one pure function.

`run_design` runs the steps of `moldtools.core.pipeline` (the paper's order, written there
once), times each one, and gathers what they made into one `DesignResult`. Given a list of
cutting-plane records (a user's edit of an earlier design's `cutting_planes`), it makes
exactly the design those planes give; given the earlier design too, it re-runs only what the
edit touched. Its parts: the parameters (`design_params`), the refinement search (`refine`),
the float32-safe solids (`printable`); the files are written by
`moldtools.core.io.design_output`, the picture drawn by `exploded`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from moldtools.core.steps.s04_main_body import BodyResult
from moldtools.core.case import AirwayCase
from moldtools.core.steps.s11_checks import ChecksReport
from moldtools.core.steps.s06_criticality import CriticalEdge
from moldtools.core.steps.s05_cutting_mesh import CuttingMesh
from moldtools.core.steps.s07_cutting_planes import PlaneRecord
from moldtools.core.design_params import DesignParams
from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.pipeline import MoldPart, run_steps, step_warnings
from moldtools.core.steps.s03_tbt_part import TBTResult
from moldtools.core.steps.s12_core import CoreResult
from moldtools.core.steps.s12_plate_features import Bolt
from moldtools.core.steps.s13_assembly import AssemblyReport
from moldtools.core.steps.s13_merge import MergeReport
from moldtools.core.steps.s15_knife_edges import Trim
from moldtools.core.steps.s14_vents import VentReport
from moldtools.core.steps.s15_pins import PinReport
from moldtools.core.geometry.placement import input_origin
from moldtools.core.geometry.tree import CenterlineTree
from moldtools.core.materials import materials_report

REPORT_VERSION = 1


@dataclass
class DesignResult:
    """Everything `write_design` writes, the intermediate steps for inspection, and the steps'
    results (`steps`) for a later `run_design(..., previous=...)`."""

    params: DesignParams
    tree: CenterlineTree  # simplified
    simplify_report: dict
    frame: MainFrame
    tbt: TBTResult
    body: BodyResult  # as made: less the vent channels, the bolts' holes and the pins' clearances (what parts and cavity fill)
    cutting: CuttingMesh
    critical_edges: list[CriticalEdge]
    cutting_planes: list[PlaneRecord]  # as applied, in order: theta planes, then extra cuts
    parts: list[MoldPart]
    core: CoreResult
    assembly: AssemblyReport
    bolts: list[Bolt]  # with the parts each enters
    checks: ChecksReport
    warnings: list[str]
    timings_s: dict[str, float]
    steps: dict = field(default_factory=dict, repr=False, compare=False)
    vents: VentReport | None = None  # casting_up, the trapped air before and after, the vents
    pins: PinReport | None = None  # the registration pins of each pair sharing a parting face
    # where the design's origin lies in the input's coordinates (geometry.placement): every
    # geometry above is in the design's place, the files and the report are moved back by it
    origin_mm: np.ndarray = field(default_factory=lambda: np.zeros(3))
    merge: MergeReport | None = None  # the part counts before and after merging neighbours
    trims: list[Trim] = field(default_factory=list)  # the knife edges cut off the parts (s15_knife_edges)

    def report(self, files: dict[str, str] | None = None) -> dict:
        """The `report.json` content (version 1 keys; later versions only add keys), its
        points in the input's coordinates."""
        files = files or {}
        thinnest = {t.part: t for t in self.checks.thinnest}
        return _in_input_coordinates({
            "version": REPORT_VERSION,
            "params": self.params.to_dict(),
            "centerline": {"branches": len(self.tree.branches), **self.simplify_report},
            "main_plane": {"origin": _r(self.frame.origin), "normal": _r(self.frame.normal)},
            "body": {"volume_mm3": round(self.body.body.volume(), 3),
                     "local_min_mm": _r(self.body.local_min), "local_max_mm": _r(self.body.local_max)},
            "cavity": {"volume_mm3": round(self.tbt.gross.volume(), 3)},
            "tbt_part": {"file": files.get("tbt_part"), "volume_mm3": round(self.tbt.part.volume(), 3),
                         "watertight": self.tbt.part.is_watertight()},
            "cast_changes": list(self.tbt.cast_changes),
            "knife_edges": [t.to_dict() for t in self.trims],
            "cutting_mesh": {"vertices": len(self.cutting.surface.vertices), "faces": self.cutting.surface.n_faces,
                             "threshold_mm": round(self.cutting.threshold_mm, 4),
                             "centerline_edges": self.cutting.n_centerline_edges},
            "parts": [
                {"name": p.name, "file": files.get(p.name), "volume_mm3": round(p.mesh.volume(), 3),
                 "pull_direction": None if p.pull.direction is None else _r(p.pull.direction),
                 "watertight": p.mesh.is_watertight(), "triangles": p.mesh.n_faces,
                 "thinnest": thinnest[p.name].to_dict() if p.name in thinnest else None,
                 "pull": p.pull.to_dict()}
                for p in self.parts
            ],
            "core": {"file": files.get("core"), **self.core.to_dict()},
            "basin": self.core.features.basin_dict() if self.core.features is not None else None,
            "bolts": [b.to_dict() for b in self.bolts],
            "assembly": self.assembly.to_dict(),
            "merge": self.merge.to_dict() if self.merge is not None else None,
            **({"pins": self.pins.pins_list(), "registration": self.pins.to_dict()} if self.pins is not None else {}),
            **(self.vents.to_dict() if self.vents is not None else {}),
            "materials": self.materials(),
            "critical_edges": [e.to_dict() for e in self.critical_edges],
            "cutting_planes": [p.to_dict() for p in self.cutting_planes],
            "checks": self.checks.to_dict(),
            "warnings": list(self.warnings),
            "timings_s": {k: round(v, 4) for k, v in self.timings_s.items()},
        }, self.origin_mm)

    def materials(self) -> dict:
        """`report.json["materials"]` (see `moldtools.core.materials`)."""
        return materials_report(self.tbt.part, self.core.core, {p.name: p.mesh for p in self.parts},
                                self.params.materials)


def _r(v: np.ndarray, nd: int = 6) -> list[float]:
    return [round(float(x), nd) for x in np.asarray(v).reshape(-1)]


# the report's keys whose values are points (x, y, z in mm), or lists or maps of points; every
# other number is a size, a direction or a count and does not move with the airway
POINT_KEYS = frozenset({"origin", "at_mm", "held_at_mm", "location_mm", "lumen_point_mm", "worst_point_mm",
                        "point_mm", "points", "start", "end", "top", "bbox_min_mm", "bbox_max_mm"})


def _in_input_coordinates(node, origin: np.ndarray):
    """`node` (the report's JSON form) with the points under POINT_KEYS moved by `origin`."""
    if isinstance(node, dict):
        return {k: _moved_points(v, origin) if k in POINT_KEYS else _in_input_coordinates(v, origin)
                for k, v in node.items()}
    if isinstance(node, list):
        return [_in_input_coordinates(v, origin) for v in node]
    return node


def _moved_points(value, origin: np.ndarray):
    if isinstance(value, dict):
        return {k: _moved_points(v, origin) for k, v in value.items()}
    if isinstance(value, list) and len(value) == 3 and all(isinstance(x, (int, float)) for x in value):
        return [round(float(x) + float(o), 6) for x, o in zip(value, origin)]
    if isinstance(value, list):
        return [_moved_points(v, origin) for v in value]
    return value


def run_design(case: AirwayCase, params: DesignParams | None = None, planes: list[PlaneRecord] | None = None,
               previous: DesignResult | None = None, cancelled=None,
               merges: list[tuple[str, str]] | None = None) -> DesignResult:
    """Mold parts for an airway case. `planes`: cutting-plane records to use instead of those
    found from theta and the refinement (an edited `result.cutting_planes`; the design is the
    one they give, with no extra cut searched). `previous`: an earlier result of the same case
    and parameters, whose unchanged steps are reused. A part that fails its checks is
    reported in `.checks`, not raised. `cancelled()` is asked before each step and at the
    long steps' checkpoints (see run_steps). `merges`: the neighbours to merge again by name
    (an earlier result's `merge.pairs()`, so an edit changes only the parts it touches);
    None: searched."""
    params = params or (previous.params if previous is not None else DesignParams())
    params.validate()
    t0 = time.perf_counter()
    steps, timings = run_steps(case, params, planes, previous.steps if previous is not None else None,
                               cancelled=cancelled, merges=merges)
    timings["total"] = time.perf_counter() - t0
    return design_result(steps, timings)


def design_result(steps: dict, timings: dict[str, float]) -> DesignResult:
    """The DesignResult of a complete set of step results (`run_steps`' first value, or the
    FreeCAD document's, which runs the steps one object at a time)."""
    params = steps["params"]
    tree, cut, theta, parts, vents, bolts = (steps[k] for k in ("tree", "cutting_mesh", "criticality", "parts", "vents",
                                                                 "bolts"))
    pulls, pins = bolts.pulls, steps["pins"]  # the parts vented, drilled and pinned (their pulls: the assembly's)
    assembly = steps["assembly"].report
    with input_origin(steps["case"].origin_mm):  # the warnings name points where the input has them
        warnings = step_warnings(steps)
    return DesignResult(params, tree.tree, tree.report, steps["frame"], pulls.tbt, pins.body, cut.mesh,
                        theta.critical, parts.planes + pulls.extra_planes, pins.parts, bolts.core,
                        assembly, bolts.bolts, steps["checks"], warnings, timings, steps, vents.report,
                        pins.report, steps["case"].origin_mm, pulls.merge, pins.trims)
