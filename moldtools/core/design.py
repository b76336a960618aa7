"""The whole mold design (paper 2.2, 3.2-3.3, 4.2-4.4) as one pure function, and its output.

`run_design` chains the steps of `moldtools.core` in the paper's order, times each one and
runs the self-checks; `write_design` writes the parts, the TBT part, `report.json` and the
exploded-view picture, all-or-nothing. The CLI (`moldtools design`, `moldtools demo`) and the
benchmark call these; the FreeCAD objects call the steps one by one.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from moldtools.core.body import BodyParams, BodyResult, build_main_body
from moldtools.core.case import AirwayCase
from moldtools.core.centerline_tree import simplify_tree
from moldtools.core.checks import ChecksParams, ChecksReport, DemoldCheck, LumenDistance, check_demold, run_checks
from moldtools.core.criticality import CriticalEdge, CriticalityParams, evaluate_theta
from moldtools.core.cutting_mesh import CuttingMesh, CuttingMeshParams, build_cutting_mesh, split_body
from moldtools.core.cutting_planes import CuttingPlane, apply_cuts, plan_cuts, plane_for_edge
from moldtools.core.errors import GeometryError, InputError
from moldtools.core.frame import MainFrame, fit_main_frame
from moldtools.core.io.mesh_io import equal_point_groups, weld_vertices, write_stl
from moldtools.core.io.staging import staged_output
from moldtools.core.mesh import TriMesh
from moldtools.core.parts import CleanParams, clean_parts
from moldtools.core.render import View, render, write_png
from moldtools.core.pull import PullParams, PullResult, part_pull_direction
from moldtools.core.tbt import TBTParams, TBTResult, build_tbt
from moldtools.core.tree import CenterlineTree

REPORT_VERSION = 1


@dataclass
class DesignParams:
    """Every parameter of the design, with the paper's values as defaults."""

    simplify_tol_mm: float = 0.5
    tbt: TBTParams = field(default_factory=TBTParams)
    body: BodyParams = field(default_factory=BodyParams)
    cutting: CuttingMeshParams = field(default_factory=CuttingMeshParams)
    criticality: CriticalityParams = field(default_factory=CriticalityParams)
    clean: CleanParams = field(default_factory=CleanParams)
    pull: PullParams = field(default_factory=PullParams)
    checks: ChecksParams = field(default_factory=ChecksParams)
    # theta is checked only at centerline edges: a part that still fails (no pull cone, or it
    # comes too close to the cast when pulled) is cut again through the centerline edge
    # nearest to where it fails, at most this many extra cuts in all
    max_extra_cuts: int = 6

    def validate(self) -> None:
        if not (np.isfinite(self.simplify_tol_mm) and self.simplify_tol_mm >= 0):
            raise InputError(f"simplify tolerance {self.simplify_tol_mm} mm must be >= 0",
                             fix="give --simplify-mm 0.5 (the paper's value) or another non-negative number")
        self.tbt.validate()
        self.body.validate()

    def to_dict(self) -> dict:
        return asdict(self)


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
    tbt = build_tbt(case.lumen, tree, frame, params.tbt)
    warnings += tbt.warnings
    clock.lap("tbt_part")
    body = build_main_body(tbt, frame, params.body)
    clock.lap("main_body")
    cut = build_cutting_mesh(tree, frame, body, params.cutting)
    warnings += cut.warnings
    clock.lap("cutting_mesh")
    split = split_body(body.body, cut, frame)
    warnings += split.warnings
    clock.lap("split_ab")
    theta = evaluate_theta(cut, tree, frame, params.criticality)
    critical = theta.critical
    warnings += theta.warnings
    clock.lap("criticality")
    planes = plan_cuts(critical, frame)
    sub_parts, plane_records = apply_cuts({"A": split[0], "B": split[1]}, planes)
    warnings += [p.warning for p in planes if p.warning]
    clock.lap("cutting_planes")
    cleaned, clean_notes = clean_parts(sub_parts, params.clean)
    warnings += clean_notes
    cleaned, tbt, fill_notes = _fill_enclosed_islands(cleaned, tbt, body, frame)
    warnings += fill_notes
    clock.lap("clean_parts")
    lumen_distance = LumenDistance(case.lumen)
    refined = _refine_failing_parts(cleaned, tbt, frame, tree, lumen_distance, params)
    plane_records += refined.records
    warnings += refined.warnings
    # checked as they will be written (see _printable)
    parts = [MoldPart(name, _printable(name, mesh), refined.pulls[name]) for name, mesh in refined.parts.items()]
    tbt = replace(tbt, part=_printable("tbt_part", tbt.part))
    clock.lap("pull_and_refine")
    # the refinement already moved every final part along its pull: reuse that unless
    # _printable changed the mesh
    demolded = {p.name: refined.demolds[p.name] for p in parts
                if p.mesh is refined.parts[p.name] and p.name in refined.demolds}
    checks = run_checks(body, tbt, case.lumen, [(p.name, p.mesh, p.pull.direction) for p in parts], params.checks,
                        lumen_distance, demolded)
    clock.lap("checks")
    clock.total()
    return DesignResult(params, tree, simplify_report, frame, tbt, body, cut, critical, plane_records,
                        parts, checks, warnings, clock.timings)


# Part colours of the picture (RGB 0..1): A side warm, B side cool, the silicone piece yellow.
_COLOURS = {"A": [(0.90, 0.45, 0.20), (0.95, 0.62, 0.30), (0.80, 0.35, 0.25), (0.98, 0.75, 0.45)],
            "B": [(0.45, 0.35, 0.75), (0.30, 0.55, 0.85), (0.55, 0.50, 0.90), (0.35, 0.70, 0.80)]}
_SILICONE = (0.95, 0.85, 0.30)


def exploded_view(result: DesignResult, width_px: int = 1400, height_px: int = 1000) -> np.ndarray:
    """Picture of the parts moved apart along their pull directions around the TBT part."""
    size = float(np.linalg.norm(result.body.local_max - result.body.local_min))
    rot = result.frame.rotation  # world -> local
    nominal = {"A": result.frame.normal, "B": -result.frame.normal}
    items = [(result.tbt.part, _SILICONE)]
    used = {"A": 0, "B": 0}
    for part in result.parts:
        side = part.name[0] if part.name[0] in nominal else "A"
        d = part.pull.direction if part.pull.direction is not None else nominal[side]
        centre = part.mesh.vertices.mean(axis=0) - result.tbt.part.vertices.mean(axis=0)
        # move along the pull, and a little away from the middle so sub-parts separate
        shift = 0.45 * size * d + 0.15 * centre
        colour = _COLOURS[side][used[side] % len(_COLOURS[side])]
        used[side] += 1
        items.append((TriMesh(part.mesh.vertices + shift, part.mesh.faces), colour))
    view = View(toward_viewer=rot.T @ np.array([0.9, 1.0, 0.45]), up=rot.T @ np.array([0.0, 0.0, 1.0]),
                width_px=width_px, height_px=height_px)
    return render(items, view)


def _fill_enclosed_islands(parts: dict[str, TriMesh], tbt: TBTResult, body: BodyResult,
                           frame: MainFrame) -> tuple[dict[str, TriMesh], TBTResult, list[str]]:
    """Mold islands that touch no other part and not the box are enclosed by the cast (the
    offset walls of neighbouring branches meet around them): no pull frees them, so they
    are given to the silicone: cavity and TBT part grow by the island, the cast gets a thin
    web there. `clean_parts` names such pieces "<part>_island<k>"."""
    import manifold3d as m3d

    enclosed = {}
    for name, mesh in parts.items():
        local = frame.to_local(mesh.vertices)
        inside = np.all(local.min(axis=0) > body.local_min + 1e-3) and np.all(local.max(axis=0) < body.local_max - 1e-3)
        if "_island" in name and inside:
            enclosed[name] = mesh
    if not enclosed:
        return parts, tbt, []
    fill = m3d.Manifold.batch_boolean([m.to_manifold() for m in enclosed.values()], m3d.OpType.Add)
    gross = tbt.solids.get("gross", tbt.gross.to_manifold()) + fill
    part = tbt.solids.get("part", tbt.part.to_manifold()) + fill
    tbt = replace(tbt, gross=TriMesh.from_manifold(gross), part=TriMesh.from_manifold(part),
                  solids={**tbt.solids, "gross": gross, "part": part})
    notes = [f"mold island {name} ({m.volume():.2f} mm3 at {np.round(m.vertices.mean(axis=0), 1).tolist()}) is "
             "enclosed by the cast and cannot be pulled: filled with silicone (a web between the branches there)"
             for name, m in enclosed.items()]
    return {n: m for n, m in parts.items() if n not in enclosed}, tbt, notes


@dataclass
class _Refined:
    parts: dict[str, TriMesh]
    pulls: dict[str, PullResult]
    demolds: dict[str, DemoldCheck]  # of the final parts with a pull direction
    records: list[dict]
    warnings: list[str]


def _failure_point(pull: PullResult, demold: DemoldCheck | None) -> np.ndarray | None:
    """Where a part fails to come off (its limiting facet, or its closest approach), or None."""
    if pull.direction is None:
        return pull.worst_point
    if demold is not None and not demold.passed:
        return np.asarray(demold.location, float)
    return None


def _edge_plane_near(tree: CenterlineTree, frame: MainFrame, side: str, where: np.ndarray,
                     used: set[tuple[int, int]]) -> CuttingPlane | None:
    """The cutting plane of the centerline edge nearest to `where` not yet used on this part."""
    candidates = []
    for branch, k, p0, p1 in tree.edges():
        e = p1 - p0
        t = np.clip((where - p0) @ e / max(e @ e, 1e-12), 0.0, 1.0)
        candidates.append((float(np.linalg.norm(p0 + t * e - where)), branch, k, p0, p1))
    for _, branch, k, p0, p1 in sorted(candidates, key=lambda c: c[:3]):
        if (branch, k) in used:
            continue
        edge = CriticalEdge(branch, k, float("nan"), float("nan"), side, p0, p1, tree.branch(branch).radius_mm)
        try:
            return plane_for_edge(edge, frame.normal)
        except GeometryError:
            continue  # edge along the main-plane normal: no plane through it contains the normal
    return None


# tilts (deg) tried, in order, when a part's LP pull direction fails the demolding check
_TILTS_DEG = (3.0, 6.0, 10.0)


def _tilt_pull(name: str, part: TriMesh, pull: PullResult, demold: DemoldCheck, lumen: LumenDistance,
               params: DesignParams) -> tuple[PullResult, DemoldCheck]:
    """The cone's direction is a circular-tube model; where a part grazes the cast (at a
    bifurcation, a blind end), tilting the pull a few degrees away from the closest approach
    often clears it. The demolding check decides; the first tilt that passes is kept."""
    d = np.asarray(pull.direction, float)
    away = np.asarray(demold.location, float) - np.asarray(demold.lumen_point, float)
    away -= (away @ d) * d
    if np.linalg.norm(away) < 1e-9:
        return pull, demold
    away /= np.linalg.norm(away)
    for deg in _TILTS_DEG:
        a = np.radians(deg)
        tilted = np.cos(a) * d + np.sin(a) * away
        check = check_demold(name, part, tilted, lumen, params.checks)
        if check.passed:
            note = f"{pull.message}; tilted {deg:g} deg away from the cast at {np.round(demold.location, 1).tolist()} to clear it"
            return replace(pull, direction=tilted, message=note), check
    return pull, demold


def _refine_failing_parts(parts: dict[str, TriMesh], tbt: TBTResult, frame: MainFrame, tree: CenterlineTree,
                          lumen: LumenDistance, params: DesignParams) -> _Refined:
    """Pull directions of all parts; parts that still fail get extra cuts (see DesignParams)."""
    pulls: dict[str, PullResult] = {}
    demolds: dict[str, DemoldCheck] = {}
    used: dict[str, set[tuple[int, int]]] = {name: set() for name in parts}
    records: list[dict] = []
    warnings: list[str] = []
    extra = 0
    while True:
        for name, mesh in parts.items():
            if name not in pulls:
                pulls[name] = part_pull_direction(name, mesh, tbt, frame, tree, params.pull)
                if pulls[name].direction is not None:
                    demolds[name] = check_demold(name, mesh, pulls[name].direction, lumen, params.checks)
                    if not demolds[name].passed:
                        pulls[name], demolds[name] = _tilt_pull(name, mesh, pulls[name], demolds[name], lumen, params)
        failing = {n: w for n in parts if (w := _failure_point(pulls[n], demolds.get(n))) is not None}
        if not failing or extra >= params.max_extra_cuts:
            break
        planes, holders = [], []
        for name, where in sorted(failing.items())[: params.max_extra_cuts - extra]:
            plane = _edge_plane_near(tree, frame, name[0], where, used.get(name, set()))
            if plane is None:
                warnings.append(f"part {name} fails at {np.round(where, 1).tolist()} and no centerline edge is left to cut it")
                continue
            planes.append(plane)
            holders.append(name)
        if not planes:
            break
        parts, recs = apply_cuts(parts, planes, holders)
        for plane, name, rec in zip(planes, holders, recs):
            extra += 1
            rec["reason"] = f"part {name} failed demolding at {np.round(failing[name], 2).tolist()}"
            records.append(rec)
            cut_edge = {(plane.edge.branch, plane.edge.edge)}
            for child in rec["splits"]["into"] if rec["splits"] else [name]:
                used[child] = used.get(name, set()) | cut_edge
                pulls.pop(child, None)
                demolds.pop(child, None)
        for rec in recs:
            if rec["splits"]:  # the two halves as single solids: slivers dropped, strays merged
                halves = {c: parts.pop(c) for c in rec["splits"]["into"]}
                halves, notes = clean_parts(halves, params.clean)
                parts.update(halves)
                warnings += notes
    return _Refined(parts, pulls, demolds, records, warnings)


# Booleans can leave a part touching itself at a point, or vertices closer than float32
# resolution (~1e-5 mm at 100 mm): in an STL these fuse and the solid read back is no longer
# watertight. They are separated by moving the fused corners this far into their own faces.
_STL_SEPARATE_MM = 1e-4


def _as_written(mesh: TriMesh) -> TriMesh:
    """The mesh as a reader of its binary STL gets it: float32 corners, equal ones welded."""
    return weld_vertices(TriMesh(mesh.vertices.astype(np.float32).astype(np.float64), mesh.faces))


def _separate_fused_corners(mesh: TriMesh, step_mm: float) -> TriMesh:
    """Move vertices that share a float32 position `step_mm` towards their own neighbours' centroid."""
    group, _ = equal_point_groups(mesh.vertices.astype(np.float32))
    fused = np.flatnonzero(np.bincount(group)[group] > 1)
    v = mesh.vertices.copy()
    edges = mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    for i in fused:
        nbrs = np.unique(edges[edges[:, 0] == i, 1])
        step = v[nbrs].mean(axis=0) - v[i]
        v[i] += step_mm * step / max(float(np.linalg.norm(step)), 1e-12)
    return TriMesh(v, mesh.faces)


def _printable(name: str, mesh: TriMesh) -> TriMesh:
    """`mesh`, with tiny edges collapsed and fused corners separated if needed so that its STL
    reads back watertight (moves the surface by < 0.01 mm); GeometryError if not."""
    if _as_written(mesh).is_watertight():
        return mesh
    # edges shorter than float32 resolution collapse (manifold3d simplify moves no surface
    # by more than the tolerance); corners of a self-touching point are pulled apart
    fixed = TriMesh.from_manifold(mesh.to_manifold().simplify(_STL_SEPARATE_MM))
    for k in range(4):  # a corner pulled towards a centroid it shares may need a longer step
        fixed = _separate_fused_corners(fixed, _STL_SEPARATE_MM * 4**k)
        if _as_written(fixed).is_watertight():
            return fixed
    raise GeometryError(f"{name} is not watertight once written as STL (float32); nothing written")


def write_design(outdir: str | Path, result: DesignResult, picture: bool = True) -> dict[str, Path]:
    """Write one binary STL per part, `tbt_part.stl`, `report.json` and `exploded.png`.

    Every solid is checked watertight before anything is written; the folder is replaced
    all-or-nothing. A design that failed its checks is written too (for inspection), with
    the failures in report.json: callers must look at `result.checks.passed`.
    """
    solids = {p.name: p.mesh for p in result.parts} | {"tbt_part": result.tbt.part}
    for name, mesh in solids.items():
        if not _as_written(mesh).is_watertight():
            raise GeometryError(f"{name} is not watertight once written as STL; nothing written")
    written: dict[str, Path] = {}
    with staged_output(outdir) as tmp:
        files = {}
        for name, mesh in solids.items():
            fname = f"{name}.stl" if name == "tbt_part" else f"part_{name}.stl"
            write_stl(tmp / fname, mesh, name=f"MoldTools {name} (mm)")
            files[name] = fname
        if picture:
            write_png(tmp / "exploded.png", exploded_view(result))
            files["picture"] = "exploded.png"
        report = result.report(files)
        (tmp / "report.json").write_text(json.dumps(report, indent=1))
        files["report"] = "report.json"
    outdir = Path(outdir).resolve()
    for key, fname in files.items():
        written[key] = outdir / fname
    return written
