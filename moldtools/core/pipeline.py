"""The design as data: the paper's procedure as one ordered list of steps (`STEPS`).

Each step is a pure function of named inputs (the airway case, the parameters, the given
cutting planes, and earlier steps' results) to one result record. The order is written
here once; `run_steps` runs them, `moldtools.core.design.run_design` (the CLI and the bench)
and the FreeCAD document objects use it. A step whose inputs are the same as in a previous
run is not run again (`run_steps(..., previous=...)`): moving a cutting plane re-runs only
the steps from the cutting planes on, and within them only the parts it touches are cut,
pulled and checked again (`moldtools.core.steps.s10_refine` keeps each part's assessment by its mesh).

Paper sections: tree 3.3.1 (the centerline as a tree, Douglas-Peucker), frame 3.2.1 (main
plane), tbt 2.2 (TBT part), body 3.2.2 (main body), cutting_mesh 3.3.1 (cutting mesh, parts A
and B), criticality 3.3.1 (theta, Eq. 1), cutting_planes 3.3.1 and Fig. 13 (selective
planes, ordered), parts 3.3.1 (sub-parts), pulls (the parts' pull directions, and the extra
cuts where one does not come off), core 3.4 (complete lumen and plate, with the pouring basin
and the bolts' holes), vents 3.3.2 (the trapped air while casting, and vent channels cut from
the parts and the core plate), bolts (their tapped holes in the parts below the plate): from
here on the parts, the core and the body are the vented and drilled ones, assembly 3.3.2
(pulls and a removal order found together; reported), pins 3.3.2 and 5 (the knife edges away
from the cast cut off, then registration pins on the shared parting faces, along the pull of
the part that comes off first; from here on the parts are the trimmed and pinned ones), checks (watertight, volumes, walls, demolding, the core against the
parts, the pins' moves).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from moldtools.core.steps.s04_main_body import BodyResult, body_without, build_main_body
from moldtools.core.cancel import watching
from moldtools.core.case import AirwayCase
from moldtools.core.steps.s01_centerline_tree import simplify_tree
from moldtools.core.steps.s11_checks import LumenDistance, run_checks
from moldtools.core.steps.s11_thickness import thin_warning
from moldtools.core.steps.s06_criticality import ThetaReport, evaluate_theta
from moldtools.core.steps.s05_cutting_mesh import CuttingMesh, build_cutting_mesh, split_body
from moldtools.core.steps.s07_cutting_planes import PlaneRecord, apply_cuts, plan_cuts
from moldtools.core.design_params import DesignParams
from moldtools.core.geometry.placement import input_origin, point_text
from moldtools.core.steps.s02_main_plane import fit_main_frame
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.steps.s08_mold_parts import clean_parts, fill_enclosed_islands, split_rims
from moldtools.core.errors import GeometryError
from moldtools.core.geometry.printable import printable
from moldtools.core.steps.s09_pull import CavitySurface, PullResult, part_pull_cone
from moldtools.core.steps.s12_core import CoreResult, build_core
from moldtools.core.steps.s12_plate_features import Bolt, drill_parts
from moldtools.core.steps.s13_assembly import PLATE, AssemblyReport
from moldtools.core.steps.s13_disassembly import RemovalPlanner, plan_disassembly
from moldtools.core.steps.s13_merge import MergeReport, merge_parts, replay_merges
from moldtools.core.steps.s13_unlock import Unlocked, unlock_parts
from moldtools.core.steps.s14_vents import VentReport, vent_mold
from moldtools.core.steps.s15_pins import PinReport, pin_mold
from moldtools.core.steps.s10_refine import AssessmentCache, refine_parts, replay_cuts
from moldtools.core.steps.s15_knife_edges import Trim, Trimmed, trim_notes, trim_parts
from moldtools.core.steps.s03_tbt_part import TBTResult, build_tbt
from moldtools.core.geometry.tree import CenterlineTree


@dataclass
class TreeStep:
    """The simplified centerline tree (Douglas-Peucker) and what simplifying did."""

    tree: CenterlineTree
    report: dict
    warnings: list[str]


@dataclass
class CutStep:
    """The lifted cutting mesh and the two parts A and B it splits the main body into."""

    mesh: CuttingMesh
    a: TriMesh
    b: TriMesh
    warnings: list[str]


@dataclass
class PartsStep:
    """The sub-parts after the cutting planes (and the given extra cuts), one solid each; the
    TBT result with any enclosed mold island given to the silicone; the planes as applied."""

    parts: dict[str, TriMesh]
    tbt: TBTResult
    planes: list[PlaneRecord]
    warnings: list[str]
    # the theta stage by its planes, and each extra cut by its record and part (see
    # replay_cuts), for the next run after a plane edit
    memo: dict = field(default_factory=dict, repr=False)


@dataclass
class MoldPart:
    """One printed mold part with the way it comes off the cast."""

    name: str
    mesh: TriMesh
    pull: PullResult


@dataclass
class PullsStep:
    """The final mold parts (printable as float32 STL) with their pull directions, the TBT
    result as cast, the extra cuts the refinement made, and the assessments for reuse."""

    parts: list[MoldPart]
    tbt: TBTResult
    extra_planes: list[PlaneRecord]
    demolds: dict
    warnings: list[str]
    lumen_distance: LumenDistance = field(repr=False)
    assessments: AssessmentCache = field(repr=False)
    merge: MergeReport
    # the parts as the cuts made them, before merging: what a plane record names (a user's
    # plane splits one of these; the merges are then made again by name)
    unmerged: dict[str, TriMesh] = field(repr=False)
    # the cavity surface, cones and removal plans by content the searches made (unlocking,
    # merging): the assembly step's memo to start from, and the next run's after a plane edit
    plans: dict = field(default_factory=dict, repr=False)


@dataclass(frozen=True)
class Step:
    """One step: its name, the names of its inputs (other steps, or "case", "params",
    "planes", "previous"), and the pure function that makes its result from them."""

    name: str
    inputs: tuple[str, ...]
    run: Callable[..., Any]


def _tree(case: AirwayCase, params: DesignParams) -> TreeStep:
    tree, report = simplify_tree(case.tree, params.simplify_tol_mm)
    return TreeStep(tree, report, list(case.tree.warnings))


def _frame(tree: TreeStep):
    return fit_main_frame(tree.tree)


def _tbt(case: AirwayCase, tree: TreeStep, frame, params: DesignParams) -> TBTResult:
    return build_tbt(case.lumen, tree.tree, frame, params.tbt, params.wall)


def _body(tbt: TBTResult, frame, params: DesignParams):
    return build_main_body(tbt, frame, params.body)


def _cutting_mesh(tree: TreeStep, frame, body, params: DesignParams) -> CutStep:
    mesh = build_cutting_mesh(tree.tree, frame, body, params.cutting, params.wall)
    split = split_body(body.body, mesh, frame)
    return CutStep(mesh, split[0], split[1], list(mesh.warnings) + list(split.warnings))


def _criticality(cutting_mesh: CutStep, tree: TreeStep, frame, params: DesignParams) -> ThetaReport:
    return evaluate_theta(cutting_mesh.mesh, tree.tree, frame, params.criticality, params.wall)


def _cutting_planes(criticality: ThetaReport, frame, planes: list[PlaneRecord] | None) -> list[PlaneRecord]:
    """The given plane records (those that split a part as merged after the others: they are
    applied after the merges), or else one theta plane per run of critical edges (Fig. 13 order)."""
    if planes is not None:
        return [p for p in planes if not p.after_merging] + [p for p in planes if p.after_merging]
    return [PlaneRecord.from_plane(p, "theta") for p in plan_cuts(criticality.critical, frame)]


def _parts(cutting_mesh: CutStep, cutting_planes: list[PlaneRecord], tbt: TBTResult, body, frame,
           params: DesignParams, previous: dict | None) -> PartsStep:
    """Theta planes cut A and B; islands are merged or given to the silicone; then the given
    extra cuts (refinement, user) are made one by one as the refinement made them. What a
    previous run of the same case cut from the same planes and parts is taken from it."""
    memo = previous["parts"].memo if previous is not None and "parts" in previous else {}
    theta = [p for p in cutting_planes if p.source == "theta"]
    extra = [p for p in cutting_planes if p.source != "theta" and not p.after_merging]
    keys = tuple(p.key() for p in theta)
    done = memo.get("theta")
    if done is None or done[0] != keys or done[1] is not cutting_mesh or done[2] is not tbt:
        halves = split_rims({"A": cutting_mesh.a, "B": cutting_mesh.b}, body, frame, params.body.plate_thickness_mm,
                            params.body.rim_depth_mm)
        sub, applied = apply_cuts(halves, theta)
        warnings = [p.warning for p in applied if p.warning]
        parts, notes = clean_parts(sub, params.clean)
        warnings += notes
        parts, grown, notes = fill_enclosed_islands(parts, tbt, body, frame)
        memo["theta"] = done = (keys, cutting_mesh, tbt, (parts, grown, applied, warnings + notes))
    parts, tbt, applied, warnings = done[3]
    applied, warnings = list(applied), list(warnings)
    if extra:
        parts, done, notes = replay_cuts(parts, extra, params, memo)
        applied += done
        warnings += notes
    return PartsStep(parts, tbt, applied, warnings, memo)


def _pulls(parts: PartsStep, frame, tree: TreeStep, body, case: AirwayCase, params: DesignParams,
           planes: list[PlaneRecord] | None, merges: list[tuple[str, str]] | None, previous: dict | None) -> PullsStep:
    """Each part's pull; the refinement's extra cuts where a part does not come off (only when
    the planes were not given: given planes are the design); neighbours merged (the given
    `merges` replayed, else searched); the parts made printable."""
    before = (previous or {}).get("pulls")
    lumen = before.lumen_distance if before is not None else LumenDistance(case.lumen)
    cache = before.assessments if before is not None else AssessmentCache()
    refined = refine_parts(parts.parts, parts.tbt, frame, tree.tree, lumen, params, search=planes is None,
                           cache=cache)
    # an extra cut can leave an enclosed island too (it touches no part: no pull is affected)
    final, tbt, notes = fill_enclosed_islands(refined.parts, parts.tbt, body, frame)
    found_pulls, found_demolds, records, warnings = refined.pulls, refined.demolds, refined.records, refined.warnings
    planner = _planner(tbt, body, frame, tree, lumen, params, cache, before)
    unlocked = None
    # the cuts that free parts holding each other, searched like the refinement's, when asked for
    if planes is None and params.max_unlock_cuts > 0:
        unlocked = unlock_parts(final, refined.pulls, refined.demolds, frame, tree.tree, params, planner)
        if unlocked.records:
            final, tbt, more = fill_enclosed_islands(unlocked.parts, tbt, body, frame)
            notes += more
            planner = _planner(tbt, body, frame, tree, lumen, params, cache, before, planner)
        found_pulls, found_demolds = unlocked.pulls, unlocked.demolds
        records, warnings = records + unlocked.records, warnings + unlocked.warnings
    # merged with the design's planes (given or found): a user's plane is never merged across
    users = [p for p in (planes or []) if p.source == "user" and p.enabled and not p.after_merging]
    if merges is None or not params.merge_parts:
        merged = merge_parts(final, found_pulls, found_demolds, planner, users, params)
    else:
        merged = replay_merges(final, found_pulls, found_demolds, merges, planner, users, params)
    if unlocked is not None and unlocked.still_locked:
        warnings.append(_still_locked(unlocked, merged.report))
    unmerged = final
    final, found_pulls, found_demolds = merged.parts, merged.pulls, merged.demolds
    late = [p for p in (planes or []) if p.after_merging]
    if late:
        final, found_pulls, found_demolds, more, notes_late = _cut_merged(final, found_pulls, found_demolds, late,
                                                                          set(unmerged), params, planner)
        records, notes = records + more, notes + notes_late
    # checked as they will be written (see moldtools.core.geometry.printable)
    mold = [MoldPart(name, printable(name, mesh), found_pulls[name]) for name, mesh in final.items()]
    tbt = replace(tbt, part=printable("tbt_part", tbt.part))
    # the refinement already moved every final part along its pull: reuse that unless
    # printable changed the mesh
    demolds = {p.name: found_demolds[p.name] for p in mold if p.mesh is final[p.name] and p.name in found_demolds}
    return PullsStep(mold, tbt, records, demolds, warnings + notes, lumen, cache, merged.report, unmerged,
                     planner.memo)


def _still_locked(unlocked: Unlocked, merges: MergeReport) -> str:
    """The line for the parts the unlock search left locked, as it ended: pairs of them that
    held each other across the cutting mesh may be merged into one part that comes off."""
    locked = unlocked.report.locked
    across = [m for m in merges.merges if m.taken[0] != m.into[0] and m.taken in locked and m.into in locked]
    freed = {n for m in across for n in (m.taken, m.into)}
    left = [n for n in locked if n not in freed]
    line = f"assembly: {len(unlocked.records)} extra cut(s) made for the removal order"
    if across:
        line += ("; " + ", ".join(f"{m.taken} and {m.into}" for m in across) + " held each other across the "
                 "cutting mesh (no cut through where they are held freed them) and were merged into one part "
                 "that comes off")
    if left:
        line += f"; {', '.join(left)} still locked: {unlocked.still_locked}"
    return line


def _cut_merged(parts: dict[str, TriMesh], pulls: dict, demolds: dict, planes: list[PlaneRecord],
                unmerged: set[str], params: DesignParams, planner: RemovalPlanner
                ) -> tuple[dict[str, TriMesh], dict, dict, list[PlaneRecord], list[str]]:
    """The user's planes that split a part as merged (`after_merging`), applied to the merged
    parts as the extra cuts are (`replay_cuts`; new halves are named apart from the parts as
    cut, `unmerged`), each part they changed assessed again: (parts, pulls, lumen moves, the
    records as applied, the report lines). A half that does not come off is said (the
    checks then fail for it)."""
    cut, applied, notes = replay_cuts(parts, planes, params, planner.memo.setdefault("merged cuts", {}),
                                      frozenset(unmerged))
    pulls = {n: p for n, p in pulls.items() if n in cut and cut[n] is parts.get(n)}
    demolds = {n: d for n, d in demolds.items() if n in pulls}
    for n in sorted(set(cut) - set(pulls)):
        assessed = planner.assess(n, cut[n])
        pulls[n] = assessed.pull
        if assessed.demold is not None:
            demolds[n] = assessed.demold
        if assessed.failure is not None:
            notes.append(f"part {n}, made by a plane added on the merged parts, does not come off "
                         f"(stopped near {point_text(assessed.failure)}): move or delete that plane")
    return cut, pulls, demolds, applied, notes


def _planner(tbt: TBTResult, body, frame, tree: TreeStep, lumen: LumenDistance, params: DesignParams,
             cache: AssessmentCache, before: PullsStep | None, current: RemovalPlanner | None = None) -> RemovalPlanner:
    """The removal planner on the cavity of `tbt`: `current`'s, or the previous run's (its plans
    by content), while that cavity is the same."""
    for known in (current.memo if current is not None else None, before.plans if before is not None else None):
        if known is not None and known.get("cavity") is not None and known["cavity"].mesh is tbt.gross:
            return RemovalPlanner(known["cavity"], body.plate_gross, frame, tree.tree, lumen, params, cache, known)
    cavity = CavitySurface(tbt.gross)
    return RemovalPlanner(cavity, body.plate_gross, frame, tree.tree, lumen, params, cache, {"cavity": cavity})


def _core(tbt: TBTResult, body, tree: TreeStep, frame, params: DesignParams) -> CoreResult:
    """The core, printable as float32 STL (checked against the parts as it will be written).
    It depends on the TBT step, not on the parts: a mold island given to the silicone grows
    the cavity, never the lumen, so a plane edit does not make the core again."""
    core = build_core(tbt, body, tree.tree, frame, params.core)
    mesh = printable("core", core.core)
    return core if mesh is core.core else replace(core, core=mesh, solid=mesh.to_manifold())


@dataclass
class VentsStep:
    """The pulls result with the vented parts, the vented core and the main body less the
    vent channels (what the assembly, the checks and the files use), and the vents report."""

    pulls: PullsStep
    core: CoreResult
    body: BodyResult
    report: VentReport
    changed: frozenset[str] = frozenset()  # the parts a vent crosses


def _vents(pulls: PullsStep, core: CoreResult, body, frame, params: DesignParams) -> VentsStep:
    """Vents from every pocket of trapped air, cut from the parts and the core plate. Each part
    keeps its lumen move: a vent only takes material away, so a move that cleared the lumen
    still clears it, by as much or more: a bound the assembly's plan starts from (the checks
    move the final parts again, `changed`). Dropping it made the assembly look for a new pull
    for a vented part among its neighbours, which on sample seed 6 at 100k found none: four
    parts were locked that had come apart before."""
    vented = vent_mold({p.name: p.mesh for p in pulls.parts}, core.core, pulls.tbt, body, frame, params.vents,
                       params.wall, {p.name: p.pull.direction for p in pulls.parts})
    parts = [replace(p, mesh=vented.parts[p.name]) for p in pulls.parts]
    if vented.core is not core.core:
        core = replace(core, core=vented.core, volume_mm3=vented.core.volume(), solid=vented.core.to_manifold())
    changed = frozenset(p.name for p in pulls.parts if vented.parts[p.name] is not p.mesh)
    return VentsStep(replace(pulls, parts=parts), core, vented.body, vented.report, changed)


@dataclass
class BoltsStep:
    """The vented parts with the bolts' tapped holes, the vented core, the main body less the
    vents and the holes (what the assembly, the checks and the files use), and each bolt with
    the parts it enters."""

    pulls: PullsStep
    core: CoreResult
    body: BodyResult
    bolts: list[Bolt]
    changed: frozenset[str] = frozenset()  # the parts a vent crosses or a bolt enters


def _bolts(vents: VentsStep, core: CoreResult) -> BoltsStep:
    """Every part keeps its lumen move, as after the vents: a hole only takes material away
    (the checks move the final parts again). The holes are those of the core step's plate
    (`core.features`)."""
    pulls = vents.pulls
    meshes = {p.name: p.mesh for p in pulls.parts}
    drilled, bolts = drill_parts(meshes, core.features)
    parts = [p if drilled[p.name] is p.mesh else replace(p, mesh=printable(p.name, drilled[p.name]))
             for p in pulls.parts]
    changed = vents.changed | {n for n in meshes if drilled[n] is not meshes[n]}
    return BoltsStep(replace(pulls, parts=parts), vents.core,
                     body_without(vents.body, core.features.tap_holes), bolts, changed)


@dataclass
class AssemblyStep:
    """The removal order, the final parts with each one's pull as it comes off (the
    refinement's where no order frees it), their lumen moves, and the answers by content for
    reuse after a plane edit."""

    report: AssemblyReport
    parts: list[MoldPart]
    demolds: dict
    memo: dict = field(default_factory=dict, repr=False)


def _assembly(bolts: BoltsStep, frame, tree: TreeStep, params: DesignParams, previous: dict | None) -> AssemblyStep:
    """The rigid obstacle of the core is its plate: the rest of the core (the lumen, the loft)
    lies inside the silicone, which keeps every mold part >= the wall away from it. The bolts
    are out before the mold is opened."""
    pulls, body = bolts.pulls, bolts.body
    memo = previous["assembly"].memo if previous is not None and "assembly" in previous else dict(pulls.plans)
    meshes = {p.name: p.mesh for p in pulls.parts}
    cavity = memo.get("cavity")
    if cavity is None or cavity.mesh is not pulls.tbt.gross:
        cavity = memo["cavity"] = CavitySurface(pulls.tbt.gross)
        memo["cones"] = {}  # a part's cone is its facets on this cavity
    keys = {n: AssessmentCache.digest(m) for n, m in meshes.items()} | {PLATE: AssessmentCache.digest(body.plate_gross)}
    # a part a plane edit left as it was keeps its cone (cavity facets, smoothing, slacks)
    known = memo["cones"]
    cones = {n: known.get((n, keys[n])) or part_pull_cone(n, m, cavity, frame, tree.tree, params.pull, params.wall)
             for n, m in meshes.items()}
    memo["cones"] = {(n, keys[n]): c for n, c in cones.items()}
    report, removed = plan_disassembly(meshes, cones, {p.name: p.pull for p in pulls.parts}, pulls.demolds,
                                       body.plate_gross, pulls.lumen_distance, params, keys,
                                       memo.setdefault("disassembly", {}))
    parts = [MoldPart(p.name, p.mesh, removed[p.name].pull) if p.name in removed else p for p in pulls.parts]
    demolds = {n: d for n, d in pulls.demolds.items() if n not in removed}
    demolds.update({n: r.demold for n, r in removed.items() if r.demold is not None})
    # a vented or drilled part's move may be its move before (a bound): its own is the checks'
    demolds = {n: d for n, d in demolds.items() if n not in bolts.changed}
    return AssemblyStep(report, parts, demolds, memo)


@dataclass
class PinsStep:
    """The final parts (the assembly's, with the registration pins and their holes; pulls as
    they come off), the main body less the pins' clearances (what parts and cavity fill), the
    parts' lumen moves (a pinned or holed part's is made again by the checks), the pins."""

    parts: list[MoldPart]
    body: BodyResult
    demolds: dict
    report: PinReport
    memo: dict = field(default_factory=dict, repr=False)
    trims: list[Trim] = field(default_factory=list)  # the knife edges cut off, part by part


def _pins(assembly: AssemblyStep, bolts: BoltsStep, params: DesignParams, previous: dict | None) -> PinsStep:
    """The knife edges away from the cast cut off, if asked (`s15_knife_edges`: only material is taken, so the
    removal order holds; before, their faces by a neighbour's would be contact rows), then pins
    (or keys) on every shared parting face, along the pull of the part that comes off first
    (the assembly's order); a pair whose parts did not change keeps its pins."""
    memo = previous["pins"].memo if previous is not None and "pins" in previous else {}
    before = {p.name: p.mesh for p in assembly.parts}
    trimmed = (trim_parts(before, assembly.memo["cavity"].distance, params.checks.min_mold_feature_mm,
                          memo) if params.trim_knife_edges else Trimmed(before, []))
    meshes = {n: m if m is before[n] else printable(n, m) for n, m in trimmed.parts.items()}
    pinned = pin_mold(meshes, {p.name: p.pull.direction for p in assembly.parts}, assembly.report.order,
                      assembly.memo["cavity"].distance, params.pins, params.assembly, memo,
                      bolts.body.solid("plate_gross"), sorted({n for b in bolts.bolts for n in b.parts}))
    parts = [p if pinned.parts[p.name] is p.mesh else replace(p, mesh=pinned.parts[p.name]) for p in assembly.parts]
    demolds = {n: d for n, d in assembly.demolds.items() if pinned.parts[n] is before[n]}
    return PinsStep(parts, body_without(bolts.body, pinned.clearances + trimmed.removed), demolds,
                    replace(pinned.report, warnings=trim_notes(trimmed.trims) + pinned.report.warnings), memo,
                    trimmed.trims)


def _same_direction(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    """Whether two pulls are the same direction to the bit (a lumen move is kept only then)."""
    return a is not None and b is not None and np.array_equal(a, b)


def _checks(bolts: BoltsStep, assembly: AssemblyStep, pins: PinsStep, case: AirwayCase, params: DesignParams,
            previous: dict | None):
    """The self-checks (of the final parts, core and body) and the pins' moves; for a part the
    previous run had exactly so, its walls check and its overlap with the same core are kept,
    and its lumen move too where it comes off along the same pull."""
    pulls, core, body = bolts.pulls, bolts.core, pins.body
    walled, core_known, thinned, demolded = {}, {}, {}, dict(pins.demolds)
    if previous is not None and "checks" in previous:
        old = {p.name: p for p in previous["pins"].parts}
        before = previous["checks"]
        moved = {c.part: c for c in before.demolding}
        for part in pins.parts:
            was = old.get(part.name)
            if was is not None and AssessmentCache.digest(was.mesh) == AssessmentCache.digest(part.mesh):
                walled[part.name] = next(w for w in before.walls if w.part == part.name)
                thinned.update((t.part, t) for t in before.thinnest if t.part == part.name)
                if before.core is not None and previous["bolts"].core is core:
                    core_known[part.name] = before.core.overlaps.get(part.name, 0.0)
                if part.name in moved and _same_direction(was.pull.direction, part.pull.direction):
                    demolded.setdefault(part.name, moved[part.name])
    report = run_checks(body, pulls.tbt, case.lumen, [(p.name, p.mesh, p.pull.direction) for p in pins.parts],
                        params.checks, params.wall, pulls.lumen_distance, demolded, walled, core.solid, core_known,
                        assembly.report, assembly.memo.get("cavity"), thinned)
    return replace(report, failures=report.failures + pins.report.failures)


def step_warnings(results: dict) -> list[str]:
    """The warnings of the steps in `results`, in the order they ran: all of them, or those
    that ran before one failed."""
    # a locked part is a failed check (said once, as an error), not also a warning
    own = {"vents": lambda r: r.report.warnings,
           "assembly": lambda r: [w for w in r.report.warnings if w not in r.report.failures],
           "pins": lambda r: r.report.warnings,
           "checks": lambda r: thin_warning(r.thinnest)}
    return [w for name in ("tree", "tbt", "cutting_mesh", "criticality", "parts", "pulls", "core", "vents", "assembly",
                           "pins", "checks")
            if name in results for w in own.get(name, lambda r: r.warnings)(results[name])]


STEPS: tuple[Step, ...] = (
    Step("tree", ("case", "params"), _tree),
    Step("frame", ("tree",), _frame),
    Step("tbt", ("case", "tree", "frame", "params"), _tbt),
    Step("body", ("tbt", "frame", "params"), _body),
    Step("cutting_mesh", ("tree", "frame", "body", "params"), _cutting_mesh),
    Step("criticality", ("cutting_mesh", "tree", "frame", "params"), _criticality),
    Step("cutting_planes", ("criticality", "frame", "planes"), _cutting_planes),
    Step("parts", ("cutting_mesh", "cutting_planes", "tbt", "body", "frame", "params", "previous"), _parts),
    Step("pulls", ("parts", "frame", "tree", "body", "case", "params", "planes", "merges", "previous"), _pulls),
    Step("core", ("tbt", "body", "tree", "frame", "params"), _core),
    Step("vents", ("pulls", "core", "body", "frame", "params"), _vents),
    Step("bolts", ("vents", "core"), _bolts),
    Step("assembly", ("bolts", "frame", "tree", "params", "previous"), _assembly),
    Step("pins", ("assembly", "bolts", "params", "previous"), _pins),
    Step("checks", ("bolts", "assembly", "pins", "case", "params", "previous"), _checks),
)
STEP_NAMES: tuple[str, ...] = tuple(s.name for s in STEPS)

def run_steps(case: AirwayCase, params: DesignParams, planes: list[PlaneRecord] | None = None,
              previous: dict | None = None, until: str | None = None,
              cancelled: Callable[[], bool] | None = None,
              merges: list[tuple[str, str]] | None = None) -> tuple[dict, dict[str, float]]:
    """Run the steps in order (up to and including `until`); returns (results by step name,
    seconds by step name). `previous`: the results of an earlier run of the same case and
    parameters; each step whose inputs are all unchanged is taken from it instead of run
    (the case and params must be the same objects; the planes change only the steps that
    depend on them). `merges`: (taken, into) part names to merge again, as a previous design
    merged them (`MergeReport.pairs()`; None: searched). `cancelled`: asked before each step and at the running step's
    checkpoints (`moldtools.core.cancel`); KeyboardInterrupt when it says so (a user's Ctrl-C
    or the workbench's Cancel)."""
    if until is not None and until not in STEP_NAMES:
        raise ValueError(f"no step {until!r}; the steps are {', '.join(STEP_NAMES)}")
    same_case = previous is not None and previous.get("case") is case and previous.get("params") is params
    # a previous run is used only for the same case and parameters
    given = {"case": case, "params": params, "planes": planes, "merges": merges,
             "previous": previous if same_case else None}
    results: dict[str, Any] = {}
    # plane and merge lists are compared as objects: an edit makes a new list
    changed: set[str] = {k for k in ("planes", "merges") if previous is None or previous.get(k) is not given[k]}
    if not same_case:
        changed |= {"case", "params"}
    timings: dict[str, float] = {}
    with input_origin(case.origin_mm):  # messages name points where the input files have them
        for step in STEPS:
            if cancelled is not None and cancelled():
                raise KeyboardInterrupt(f"cancelled before the {step.name} step")
            t0 = time.perf_counter()
            deps = [i for i in step.inputs if i != "previous"]
            if same_case and step.name in previous and not any(d in changed for d in deps):
                results[step.name] = previous[step.name]
            else:
                try:
                    with watching(cancelled, step.name):  # its checkpoints ask `cancelled` too
                        results[step.name] = step.run(*(results[i] if i in results else given[i] for i in step.inputs))
                except GeometryError as exc:  # the user gets what the steps before it found, too
                    exc.step, exc.warnings = exc.step or step.name, step_warnings(results)
                    raise
                changed.add(step.name)
            timings[step.name] = time.perf_counter() - t0
            if step.name == until:
                break
    results.update(case=case, params=params, planes=planes, merges=merges)
    return results, timings
