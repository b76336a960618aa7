"""The whole mold design (paper 2.2, 3.2-3.3, 4.2-4.4) as one pure function.

`run_design` chains the steps of `moldtools.core` in the paper's order, times each one and
runs the self-checks. Its parts: the parameters (`design_params`), the refinement search
(`refine`), the float32-safe solids (`printable`); the files are written by
`moldtools.core.io.design_output`, the picture drawn by `exploded`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from moldtools.core.body import BodyResult, build_main_body
from moldtools.core.case import AirwayCase
from moldtools.core.centerline_tree import simplify_tree
from moldtools.core.checks import ChecksReport, LumenDistance, run_checks
from moldtools.core.criticality import CriticalEdge, evaluate_theta
from moldtools.core.cutting_mesh import CuttingMesh, build_cutting_mesh, split_body
from moldtools.core.cutting_planes import apply_cuts, plan_cuts
from moldtools.core.design_params import DesignParams
from moldtools.core.frame import MainFrame, fit_main_frame
from moldtools.core.mesh import TriMesh
from moldtools.core.parts import clean_parts, fill_enclosed_islands
from moldtools.core.printable import printable
from moldtools.core.pull import PullResult
from moldtools.core.refine import refine_parts
from moldtools.core.tbt import TBTResult, build_tbt
from moldtools.core.tree import CenterlineTree

REPORT_VERSION = 1


@dataclass
class MoldPart:
    """One printed mold part with the way it comes off the cast."""

    name: str
    mesh: TriMesh
    pull: PullResult


@dataclass
class DesignResult:
    """Everything `write_design` writes, and the intermediate steps for inspection."""

    params: DesignParams
    tree: CenterlineTree  # simplified
    simplify_report: dict
    frame: MainFrame
    tbt: TBTResult
    body: BodyResult
    cutting: CuttingMesh
    critical_edges: list[CriticalEdge]
    cutting_planes: list[dict]
    parts: list[MoldPart]
    checks: ChecksReport
    warnings: list[str]
    timings_s: dict[str, float]

    def report(self, files: dict[str, str] | None = None) -> dict:
        """The `report.json` content (version 1 keys; later versions only add keys)."""
        files = files or {}
        return {
            "version": REPORT_VERSION,
            "params": self.params.to_dict(),
            "centerline": {"branches": len(self.tree.branches), **self.simplify_report},
            "main_plane": {"origin": _r(self.frame.origin), "normal": _r(self.frame.normal)},
            "body": {"volume_mm3": round(self.body.body.volume(), 3),
                     "local_min_mm": _r(self.body.local_min), "local_max_mm": _r(self.body.local_max)},
            "cavity": {"volume_mm3": round(self.tbt.gross.volume(), 3)},
            "tbt_part": {"file": files.get("tbt_part"), "volume_mm3": round(self.tbt.part.volume(), 3),
                         "watertight": self.tbt.part.is_watertight()},
            "cutting_mesh": {"vertices": len(self.cutting.surface.vertices), "faces": self.cutting.surface.n_faces,
                             "threshold_mm": round(self.cutting.threshold_mm, 4),
                             "centerline_edges": self.cutting.n_centerline_edges},
            "parts": [
                {"name": p.name, "file": files.get(p.name), "volume_mm3": round(p.mesh.volume(), 3),
                 "pull_direction": None if p.pull.direction is None else _r(p.pull.direction),
                 "watertight": p.mesh.is_watertight(), "triangles": p.mesh.n_faces,
                 "pull": p.pull.to_dict()}
                for p in self.parts
            ],
            "critical_edges": [e.to_dict() for e in self.critical_edges],
            "cutting_planes": self.cutting_planes,
            "checks": self.checks.to_dict(),
            "warnings": list(self.warnings),
            "timings_s": {k: round(v, 4) for k, v in self.timings_s.items()},
        }


def _r(v: np.ndarray, nd: int = 6) -> list[float]:
    return [round(float(x), nd) for x in np.asarray(v).reshape(-1)]


class _Clock:
    """Wall time per step, in the order the steps ran."""

    def __init__(self) -> None:
        self.timings: dict[str, float] = {}
        self._t0 = time.perf_counter()
        self._last = self._t0

    def lap(self, step: str) -> None:
        now = time.perf_counter()
        self.timings[step] = now - self._last
        self._last = now

    def total(self) -> None:
        self.timings["total"] = time.perf_counter() - self._t0


def run_design(case: AirwayCase, params: DesignParams | None = None) -> DesignResult:
    """Mold parts for an airway case; raises GeometryError if a part fails its checks."""
    params = params or DesignParams()
    params.validate()
    clock = _Clock()
    warnings: list[str] = list(case.tree.warnings)

    tree, simplify_report = simplify_tree(case.tree, params.simplify_tol_mm)
    clock.lap("simplify")
    frame = fit_main_frame(tree)
    clock.lap("main_plane")
    tbt = build_tbt(case.lumen, tree, frame, params.tbt, params.wall)
    warnings += tbt.warnings
    clock.lap("tbt_part")
    body = build_main_body(tbt, frame, params.body)
    clock.lap("main_body")
    cut = build_cutting_mesh(tree, frame, body, params.cutting, params.wall)
    warnings += cut.warnings
    clock.lap("cutting_mesh")
    split = split_body(body.body, cut, frame)
    warnings += split.warnings
    clock.lap("split_ab")
    theta = evaluate_theta(cut, tree, frame, params.criticality, params.wall)
    critical = theta.critical
    warnings += theta.warnings
    clock.lap("criticality")
    planes = plan_cuts(critical, frame)
    sub_parts, plane_records = apply_cuts({"A": split[0], "B": split[1]}, planes)
    warnings += [p.warning for p in planes if p.warning]
    clock.lap("cutting_planes")
    cleaned, clean_notes = clean_parts(sub_parts, params.clean)
    warnings += clean_notes
    cleaned, tbt, fill_notes = fill_enclosed_islands(cleaned, tbt, body, frame)
    warnings += fill_notes
    clock.lap("clean_parts")
    lumen_distance = LumenDistance(case.lumen)
    refined = refine_parts(cleaned, tbt, frame, tree, lumen_distance, params)
    plane_records += refined.records
    warnings += refined.warnings
    # an extra cut can leave an enclosed island too (it touches no part: no pull is affected)
    refined.parts, tbt, fill_notes = fill_enclosed_islands(refined.parts, tbt, body, frame)
    warnings += fill_notes
    # checked as they will be written (see moldtools.core.printable)
    parts = [MoldPart(name, printable(name, mesh), refined.pulls[name]) for name, mesh in refined.parts.items()]
    tbt = replace(tbt, part=printable("tbt_part", tbt.part))
    clock.lap("pull_and_refine")
    # the refinement already moved every final part along its pull: reuse that unless
    # printable changed the mesh
    demolded = {p.name: refined.demolds[p.name] for p in parts
                if p.mesh is refined.parts[p.name] and p.name in refined.demolds}
    checks = run_checks(body, tbt, case.lumen, [(p.name, p.mesh, p.pull.direction) for p in parts], params.checks, params.wall,
                        lumen_distance, demolded)
    clock.lap("checks")
    clock.total()
    return DesignResult(params, tree, simplify_report, frame, tbt, body, cut, critical, plane_records,
                        parts, checks, warnings, clock.timings)


