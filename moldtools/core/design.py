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
from moldtools.core.io.mesh_io import write_stl
from moldtools.core.io.staging import staged_output
from moldtools.core.mesh import TriMesh
from moldtools.core.params import WallParams, check_numbers
from moldtools.core.parts import CleanParams, boxes_touch, clean_parts, merge_islands
from moldtools.core.printable import as_written, printable
from moldtools.core.render import View, render, write_png
from moldtools.core.pull import ApproachLimit, CavitySurface, PullParams, PullResult, part_pull_cone
from moldtools.core.tbt import TBTParams, TBTResult, build_tbt
from moldtools.core.tree import CenterlineTree

REPORT_VERSION = 1


@dataclass
class DesignParams:
    """Every parameter of the design, with the paper's values as defaults: one set for all
    the steps (the wall, which several steps use, is held once, in `wall`)."""

    wall: WallParams = field(default_factory=WallParams)
    simplify_tol_mm: float = 0.5
    tbt: TBTParams = field(default_factory=TBTParams)
    body: BodyParams = field(default_factory=BodyParams)
    cutting: CuttingMeshParams = field(default_factory=CuttingMeshParams)
    criticality: CriticalityParams = field(default_factory=CriticalityParams)
    clean: CleanParams = field(default_factory=CleanParams)
    pull: PullParams = field(default_factory=PullParams)
    checks: ChecksParams = field(default_factory=ChecksParams)
    # theta is checked only at centerline edges: a part that still fails (no pull cone, or it
    # comes too close to the cast when pulled) is cut again through where it fails
    # (`_fix_planes`), at most this many extra cuts in all
    max_extra_cuts: int = 10
    # an extra cut must not leave a crumb: both halves at least this big (a piece of a few mm3
    # is hard to print, to find and to place)
    min_extra_part_mm3: float = 100.0

    def validate(self) -> None:
        """InputError naming the first parameter, of any step, that makes no sense."""
        check_numbers(self, "design", non_negative=("simplify_tol_mm", "min_extra_part_mm3"))
        if not (isinstance(self.max_extra_cuts, int) and self.max_extra_cuts >= 0):
            raise InputError(f"design parameter max_extra_cuts = {self.max_extra_cuts!r} must be a whole number >= 0",
                             fix="give max_extra_cuts as 0 or more (its default: 10)")
        for step in (self.wall, self.tbt, self.body, self.cutting, self.criticality, self.clean, self.pull, self.checks):
            step.validate()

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
    cleaned, tbt, fill_notes = _fill_enclosed_islands(cleaned, tbt, body, frame)
    warnings += fill_notes
    clock.lap("clean_parts")
    lumen_distance = LumenDistance(case.lumen)
    refined = _refine_failing_parts(cleaned, tbt, frame, tree, lumen_distance, params)
    plane_records += refined.records
    warnings += refined.warnings
    # an extra cut can leave an enclosed island too (it touches no part: no pull is affected)
    refined.parts, tbt, fill_notes = _fill_enclosed_islands(refined.parts, tbt, body, frame)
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
    gross = (tbt.solids.get("gross") or tbt.gross.to_manifold()) + fill
    part = (tbt.solids.get("part") or tbt.part.to_manifold()) + fill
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


def _nearest_centerline(tree: CenterlineTree, where: np.ndarray) -> tuple[float, int, int, np.ndarray, np.ndarray, np.ndarray]:
    """(distance, branch, edge, closest point, edge start, edge end) of the centerline edge nearest to `where`."""
    best = None
    for branch, k, p0, p1 in tree.edges():
        e = p1 - p0
        t = np.clip((where - p0) @ e / max(e @ e, 1e-12), 0.0, 1.0)
        c = p0 + t * e
        dist = float(np.linalg.norm(c - where))
        if best is None or dist < best[0]:
            best = (dist, branch, k, c, p0, p1)
    return best


def _fix_planes(tree: CenterlineTree, frame: MainFrame, side: str, where: np.ndarray,
                pull: PullResult, others: list[np.ndarray]) -> list[CuttingPlane]:
    """Candidate extra cuts for a part failing at `where`. theta is only checked at centerline
    edges, in one plane each; where a part still wraps the cast (a crotch, a blind end, a
    short branch) the fix must be local to the failure:
    - first, planes between `where` and each of `others` (the places that limited the pull
      direction: the limiting facet, earlier failed approaches), nearest first: apart, each
      piece can be pulled its own way;
    - then planes containing the line from the nearest centerline point c to `where`, turned
      about it to contain the branch's direction (a lengthwise split), the main-plane normal
      (the paper's kind of plane) or the pull direction, or lying across the branch;
    - then the paper's plane of the centerline edge nearest to `where`;
    - last, planes between `where` and the other places that bind the pull about as much
      (`PullResult.binding_points`: where the cone is empty, facets facing each other).
    Near-duplicates are dropped."""
    planes: list[CuttingPlane] = []

    def add(plane: CuttingPlane) -> None:
        if not any(abs(plane.normal @ q.normal) > 0.98 for q in planes):
            planes.append(plane)

    def between(other: np.ndarray) -> None:
        if np.linalg.norm(other - where) < 1.0:
            return
        mid = 0.5 * (where + other)
        _, branch, k, c, p0, p1 = _nearest_centerline(tree, mid)
        radial = mid - c
        if np.linalg.norm(radial) < 1e-6:
            return
        radial /= np.linalg.norm(radial)
        apart = (other - where) - ((other - where) @ radial) * radial
        if np.linalg.norm(apart) > 1e-6:
            edge = CriticalEdge(branch, k, float("nan"), float("nan"), side, p0, p1, tree.branch(branch).radius_mm)
            add(CuttingPlane(c.copy(), apart / np.linalg.norm(apart), edge, radial, [(branch, k)]))

    for other in sorted(others, key=lambda p: float(np.linalg.norm(p - where))):
        between(other)
    _, branch, k, c, p0, p1 = _nearest_centerline(tree, where)
    edge = CriticalEdge(branch, k, float("nan"), float("nan"), side, p0, p1, tree.branch(branch).radius_mm)
    radial = where - c
    if np.linalg.norm(radial) > 1e-6:
        radial /= np.linalg.norm(radial)
        axis = (p1 - p0) / max(float(np.linalg.norm(p1 - p0)), 1e-12)
        normals = [np.cross(radial, u) for u in (axis, frame.normal, pull.best_direction)]
        normals.append(axis - (axis @ radial) * radial)
        for n in normals:
            if np.linalg.norm(n) > 0.2:  # else the turn direction is nearly the radial line itself
                add(CuttingPlane(c.copy(), n / np.linalg.norm(n), edge, radial, [(branch, k)]))
    try:
        add(plane_for_edge(edge, frame.normal))
    except GeometryError:
        pass  # edge along the main-plane normal: no plane through it contains the normal
    # last, planes between `where` and the other facets that bind the pull about as much (an
    # empty cone: facets facing each other across the part, which no single pull clears)
    for other in pull.binding_points:
        between(other)
    return planes


# rounds of learning from the demolding check before a part is given up to a cut, and how
# much further (a cosine) the pull must turn from an approach that came too close
_LEARN_ROUNDS = 4
_TURN_AWAY = 0.15


def _approach_limit(direction: np.ndarray, demold: DemoldCheck) -> ApproachLimit:
    """The cone is a circular-tube model of Eq. 1; where the part still grazes the cast (a
    bifurcation, a blind end, a non-circular section) the failed move says which way not to
    go: from the failing point, where it was when it came too close, towards its lumen point."""
    d = np.asarray(direction, float)
    moved = np.asarray(demold.location, float) + demold.at_step_mm * d
    toward = np.asarray(demold.lumen_point, float) - moved
    toward /= max(float(np.linalg.norm(toward)), 1e-12)
    return ApproachLimit(np.asarray(demold.location, float), toward, max(float(toward @ d) - _TURN_AWAY, 0.02))


@dataclass
class _Assessed:
    """A part's pull direction and, if it has one, its demolding check."""

    pull: PullResult
    demold: DemoldCheck | None
    limits: list[ApproachLimit] = field(default_factory=list)  # learnt while finding the pull

    @property
    def others(self) -> list[np.ndarray]:
        """Where the pull direction was limited: its limiting facet and the failed approaches."""
        worst = [self.pull.worst_point] if self.pull.worst_point is not None else []
        return worst + [lim.point for lim in self.limits]

    @property
    def failure(self) -> np.ndarray | None:
        """Where the part fails to come off (its limiting facet, or its closest approach), or None."""
        if self.pull.direction is None:
            return self.pull.worst_point
        if self.demold is not None and not self.demold.passed:
            return np.asarray(self.demold.location, float)
        return None

    @property
    def clearance(self) -> float:
        """How well the part comes off, to compare cuts: its least clearance to the lumen when
        pulled (mm); a part without a pull direction scores below any clearance."""
        if self.pull.direction is None or self.demold is None:
            return -1.0 + self.pull.margin
        return self.demold.min_clearance_mm


def _assess(name: str, part: TriMesh, cavity: CavitySurface, frame: MainFrame, tree: CenterlineTree,
            lumen: LumenDistance, params: DesignParams) -> _Assessed:
    """Pull direction from the cone, checked by moving the part; a failed move adds its
    approach to the cone (`_approach_limit`) and the cone is solved again, up to
    _LEARN_ROUNDS times. The best direction found is kept (a failure is cut later)."""
    cone = part_pull_cone(name, part, cavity, frame, tree, params.pull, params.wall)
    limits: list[ApproachLimit] = []
    best = None
    for _ in range(_LEARN_ROUNDS + 1):
        pull = cone.solve(limits)
        if pull.direction is None:
            return best or _Assessed(pull, None, list(limits))
        demold = check_demold(name, part, pull.direction, lumen, params.checks, params.wall)
        found = _Assessed(pull, demold, list(limits))
        if best is None or found.clearance > best.clearance:
            best = found
        if demold.passed:
            return found
        limits.append(_approach_limit(pull.direction, demold))
    return best


def _next_name(side: str, names) -> str:
    used = [int(n[len(side):]) for n in names if n.startswith(side) and n[len(side):].isdigit()]
    return f"{side}{max(used, default=0) + 1}"


def _cut_part(name: str, part: TriMesh, plane: CuttingPlane, names: set[str], params: DesignParams
              ) -> tuple[dict[str, TriMesh], dict[str, TriMesh], dict, list[str]] | None:
    """`part` cut by `plane` into two cleaned solids named `name` and the next free name of
    its side, pieces touching neither half apart ("<name>_island<k>"), and the plane's record;
    None if the plane misses the part or leaves a half below params.min_extra_part_mm3."""
    side = name[0]
    halves, recs = apply_cuts({name: part}, [plane], [name])
    rec = recs[0]
    if not rec["splits"]:
        return None
    new = _next_name(side, names | {name}) if name != side else None
    renamed = {}
    for child, mesh in halves.items():
        renamed[new if new is not None and child != name else child] = mesh
    rec["splits"]["into"] = list(renamed)
    cleaned, notes = clean_parts(renamed, params.clean)
    halves = {n: m for n, m in cleaned.items() if n in renamed}
    if len(halves) < 2 or min(m.volume() for m in halves.values()) < params.min_extra_part_mm3:
        return None  # one side was only slivers, or a crumb
    return halves, {n: m for n, m in cleaned.items() if n not in renamed}, rec, notes


def _merge_into_neighbours(parts: dict[str, TriMesh], islands: dict[str, TriMesh],
                           params: DesignParams) -> tuple[list[str], list[str]]:
    """Merge pieces a cut left touching neither half into the part they touch most (in place
    in `parts`; one touching none stays a part of its own). Returns the names of the parts that
    changed or were added, and the report lines."""
    notes: list[str] = []
    changed: list[str] = []
    for island, mesh in islands.items():
        solid = mesh.to_manifold()
        mains = {n: m.to_manifold() for n, m in parts.items()}  # kept with the meshes: no rebuild
        mains = {n: m for n, m in mains.items() if boxes_touch(m, solid)}
        before = set(mains)
        merge_islands(mains, [(island.split("_island")[0], solid, solid.volume())], params.clean, notes)
        for n, m in mains.items():
            if n not in before:  # touched nothing: a part of its own, under a name not yet taken
                name, k = island, 1
                while name in parts:
                    k += 1
                    name = f"{island.split('_island')[0]}_island{k}"
                parts[name] = mesh
                changed.append(name)
            elif m.volume() != parts[n].volume():
                parts[n] = TriMesh.from_manifold(m)
                changed.append(n)
    return changed, notes


def _refine_failing_parts(parts: dict[str, TriMesh], tbt: TBTResult, frame: MainFrame, tree: CenterlineTree,
                          lumen: LumenDistance, params: DesignParams) -> _Refined:
    """Pull directions of all parts; a part that still fails is cut through its failure point
    (`_fix_planes`): the first candidate whose halves both come off is taken, else the one
    whose worse half comes off best if it improves on the uncut part; at most
    params.max_extra_cuts extra cuts in all."""
    parts = dict(parts)
    cavity = CavitySurface(tbt.gross)
    state = {name: _assess(name, mesh, cavity, frame, tree, lumen, params) for name, mesh in parts.items()}
    records: list[dict] = []
    warnings: list[str] = []
    stuck: set[str] = set()
    extra = 0
    while extra < params.max_extra_cuts:
        failing = sorted(n for n in parts if n not in stuck and state[n].failure is not None)
        if not failing:
            break
        for name in failing:
            if extra >= params.max_extra_cuts:
                break
            where = state[name].failure
            best = None
            for plane in _fix_planes(tree, frame, name[0], where, state[name].pull, state[name].others):
                cut = _cut_part(name, parts[name], plane, set(parts), params)
                if cut is None:
                    continue
                halves, islands, rec, notes = cut
                # the half holding the failure first: if it fails no better than the best cut
                # so far, the other half cannot make this cut the better one
                order = sorted(halves, key=lambda h: float(np.min(np.linalg.norm(halves[h].vertices - where, axis=1))))
                scored = {}
                for h in order:
                    scored[h] = _assess(h, halves[h], cavity, frame, tree, lumen, params)
                    if best is not None and scored[h].failure is not None and (False, scored[h].clearance) <= best[:2]:
                        break
                if len(scored) < len(halves):
                    continue
                ok = all(a.failure is None for a in scored.values())
                value = min(a.clearance for a in scored.values())
                if best is None or (ok, value) > best[:2]:
                    best = (ok, value, halves, islands, scored, rec, notes)
                if ok:
                    break
            if best is None or (not best[0] and best[1] <= state[name].clearance):
                warnings.append(f"part {name} fails at {np.round(where, 1).tolist()} and no cut through "
                                "that point lets both halves come off better")
                stuck.add(name)
                continue
            _, _, halves, islands, scored, rec, notes = best
            extra += 1
            rec["reason"] = f"part {name} failed demolding at {np.round(where, 2).tolist()}"
            records.append(rec)
            warnings += notes
            del parts[name], state[name]
            parts.update(halves)
            state.update(scored)
            changed, notes = _merge_into_neighbours(parts, islands, params)
            warnings += notes
            state.update({n: _assess(n, parts[n], cavity, frame, tree, lumen, params) for n in changed})
    pulls = {n: state[n].pull for n in parts}
    demolds = {n: state[n].demold for n in parts if state[n].demold is not None}
    return _Refined(parts, pulls, demolds, records, warnings)


def write_design(outdir: str | Path, result: DesignResult, picture: bool = True) -> dict[str, Path]:
    """Write one binary STL per part, `tbt_part.stl`, `report.json` and `exploded.png`.

    Every solid is checked watertight before anything is written; the folder is replaced
    all-or-nothing. A design that failed its checks is written too (for inspection), with
    the failures in report.json: callers must look at `result.checks.passed`.
    """
    solids = {p.name: p.mesh for p in result.parts} | {"tbt_part": result.tbt.part}
    for name, mesh in solids.items():
        if not as_written(mesh).is_watertight():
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
