"""Pull directions of the mold parts, and extra cuts where a part still does not come off.

theta is checked only at centerline edges, in one plane each (paper 3.3.1); where a part still
wraps the cast (a crotch, a blind end, a short branch) the demolding move of
`moldtools.core.steps.s11_checks` is the truth. Each part's pull is found from its cone LP and checked
by moving the part; a failed move is learnt as one more row of the LP; a part that still
fails is cut through where it fails (`fix_planes`), the first candidate whose halves both
come off being kept (`refine_parts`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from moldtools.core.cancel import checkpoint
from moldtools.core.steps.s11_checks import DemoldCheck, LumenDistance, check_demold
from moldtools.core.steps.s06_criticality import CriticalEdge
from moldtools.core.design_params import DesignParams
from moldtools.core.steps.s07_cutting_planes import CuttingPlane, PlaneRecord, apply_cuts, plane_for_edge
from moldtools.core.errors import GeometryError
from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.steps.s08_mold_parts import boxes_touch, clean_parts, face_contact_mm2, merge_islands
from moldtools.core.steps.s09_pull import ApproachLimit, CavitySurface, PullResult, part_pull_cone
from moldtools.core.steps.s03_tbt_part import TBTResult
from moldtools.core.geometry.tree import CenterlineTree
from moldtools.core.geometry.placement import point_text

REPORT_VERSION = 1




@dataclass
class Refined:
    parts: dict[str, TriMesh]
    pulls: dict[str, PullResult]
    demolds: dict[str, DemoldCheck]  # of the final parts with a pull direction
    records: list[PlaneRecord]  # the extra cuts made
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


def fix_planes(tree: CenterlineTree, frame: MainFrame, side: str, where: np.ndarray,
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
LEARN_ROUNDS = 4
_TURN_AWAY = 0.15


def approach_limit(direction: np.ndarray, demold: DemoldCheck) -> ApproachLimit:
    """The cone is a circular-tube model of Eq. 1; where the part still grazes the cast (a
    bifurcation, a blind end, a non-circular section) the failed move says which way not to
    go: from the failing point, where it was when it came too close, towards its lumen point."""
    d = np.asarray(direction, float)
    moved = np.asarray(demold.location, float) + demold.at_step_mm * d
    toward = np.asarray(demold.lumen_point, float) - moved
    toward /= max(float(np.linalg.norm(toward)), 1e-12)
    return ApproachLimit(np.asarray(demold.location, float), toward, max(float(toward @ d) - _TURN_AWAY, 0.02))


@dataclass
class Assessed:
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


class AssessmentCache:
    """Assessments (`assess_part`) by part name, part mesh and cavity mesh (their contents): a part
    that a plane edit left exactly as it was, beside the same cavity, is not pulled and moved
    again. Valid for one case and one set of parameters (the pipeline hands one run's cache
    to the next run of the same case and parameters only)."""

    def __init__(self) -> None:
        self._done: dict[tuple[str, bytes, bytes], Assessed] = {}

    @staticmethod
    def digest(mesh: TriMesh) -> bytes:
        h = hashlib.blake2b(digest_size=16)
        h.update(mesh.vertices.tobytes())
        h.update(mesh.faces.tobytes())
        return h.digest()

    def get(self, name: str, mesh: TriMesh, cavity: bytes, compute: Callable[[], "Assessed"]) -> "Assessed":
        k = (name, self.digest(mesh), cavity)
        if k not in self._done:
            self._done[k] = compute()
        return self._done[k]


def assess_part(name: str, part: TriMesh, cavity: CavitySurface, frame: MainFrame, tree: CenterlineTree,
            lumen: LumenDistance, params: DesignParams) -> Assessed:
    """Pull direction from the cone, checked by moving the part; a failed move adds its
    approach to the cone (`approach_limit`) and the cone is solved again, up to
    LEARN_ROUNDS times. The best direction found is kept (a failure is cut later)."""
    cone = part_pull_cone(name, part, cavity, frame, tree, params.pull, params.wall)
    limits: list[ApproachLimit] = []
    best = None
    for _ in range(LEARN_ROUNDS + 1):
        pull = cone.solve(limits)
        if pull.direction is None:
            return best or Assessed(pull, None, list(limits))
        demold = check_demold(name, part, pull.direction, lumen, params.checks, params.wall)
        found = Assessed(pull, demold, list(limits))
        if best is None or found.clearance > best.clearance:
            best = found
        if demold.passed:
            return found
        limits.append(approach_limit(pull.direction, demold))
    return best


def _next_name(side: str, names) -> str:
    used = [int(n[len(side):]) for n in names if n.startswith(side) and n[len(side):].isdigit()]
    return f"{side}{max(used, default=0) + 1}"


def cut_part(name: str, part: TriMesh, plane: PlaneRecord, names: set[str], params: DesignParams
              ) -> tuple[dict[str, TriMesh], dict[str, TriMesh], PlaneRecord, list[str]] | None:
    """`part` cut by `plane` into two cleaned solids, named as the record says or else `name`
    and the next free name of its side; pieces touching neither half apart
    ("<name>_island<k>"), and the record as applied; None if the plane misses the part or
    leaves a half below params.min_extra_part_mm3."""
    side = name[0]
    if plane.into is None:
        plane = replace(plane, splits=name, into=(f"{side}1", f"{side}2") if name == side
                        else (name, _next_name(side, names | {name})))
    halves, recs = apply_cuts({name: part}, [plane])
    rec = recs[0]
    if rec.into is None:
        return None
    cleaned, notes = clean_parts(halves, params.clean)
    kept = {n: m for n, m in cleaned.items() if n in halves}
    if len(kept) < 2 or min(m.volume() for m in kept.values()) < params.min_extra_part_mm3:
        return None  # one side was only slivers, or a crumb
    return kept, {n: m for n, m in cleaned.items() if n not in halves}, rec, notes


def joined_part(parts: dict[str, TriMesh], a: str, b: str) -> TriMesh | None:
    """The union of parts `a` and `b` if they share a face (one solid), else None; the operands
    in name order, so a replay makes the union the search made, to the bit."""
    first, second = sorted((a, b))
    contact, union = face_contact_mm2(parts[first].to_manifold(), parts[second].to_manifold())
    return TriMesh.from_manifold(union) if union is not None and contact > 0.0 else None


def merge_into_neighbours(parts: dict[str, TriMesh], islands: dict[str, TriMesh],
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


def replay_cuts(parts: dict[str, TriMesh], planes: list[PlaneRecord], params: DesignParams,
                memo: dict | None = None, taken: frozenset[str] = frozenset()
                ) -> tuple[dict[str, TriMesh], list[PlaneRecord], list[str]]:
    """Apply given extra cuts (refinement or user records, in order) as the refinement does:
    each cuts the part it names (with the part it `joins`: their union), its halves are
    cleaned, and pieces touching neither half go
    to the part they touch. Returns the parts, the records as applied and the report lines.
    A new half is not given a name of `parts` or of `taken`.
    `memo` keeps each cut by its record and its part's mesh: a later replay in which they are
    the same (a plane edit elsewhere) takes the cut from it instead of cutting again."""
    memo = {} if memo is None else memo
    parts = dict(parts)
    applied: list[PlaneRecord] = []
    warnings: list[str] = []
    for plane in planes:
        missing = [n for n in (plane.splits, plane.joins) if n is not None and n not in parts]
        if not plane.enabled or plane.splits is None or missing:
            note = "disabled" if not plane.enabled else f"part {(missing or [plane.splits])[0]} does not exist"
            applied.append(replace(plane, note=note, pieces=None))
            continue
        names = set(parts) | taken
        members = [plane.splits] + ([plane.joins] if plane.joins is not None else [])
        key = (plane.key(), tuple(AssessmentCache.digest(parts[n]) for n in members), tuple(sorted(names)))
        if key not in memo:
            whole = parts[plane.splits] if plane.joins is None else joined_part(parts, plane.splits, plane.joins)
            memo[key] = None if whole is None else cut_part(plane.splits, whole, plane, names, params)
        cut = memo[key]
        if cut is None:
            what = " and ".join(members)
            applied.append(replace(plane, note=f"the plane misses part {what} or leaves a crumb", pieces=None))
            continue
        halves, islands, rec, notes = cut
        applied.append(rec)
        for n in members:
            del parts[n]
        parts.update(halves)
        warnings += notes + merge_into_neighbours(parts, islands, params)[1]
    return parts, applied, warnings


def refine_parts(parts: dict[str, TriMesh], tbt: TBTResult, frame: MainFrame, tree: CenterlineTree,
                 lumen: LumenDistance, params: DesignParams, search: bool = True,
                 cache: AssessmentCache | None = None) -> Refined:
    """Pull directions of all parts; with `search`, a part that still fails is cut through its
    failure point (`fix_planes`): the first candidate whose halves both come off is taken,
    else the one whose worse half comes off best if it improves on the uncut part; at most
    params.max_extra_cuts extra cuts in all."""
    parts = dict(parts)
    cavity = CavitySurface(tbt.gross)
    cache = cache if cache is not None else AssessmentCache()

    cavity_digest = cache.digest(tbt.gross)

    def assess(n: str, mesh: TriMesh) -> Assessed:
        return cache.get(n, mesh, cavity_digest, lambda: assess_part(n, mesh, cavity, frame, tree, lumen, params))
    state = {name: assess(name, mesh) for name, mesh in parts.items()}
    records: list[PlaneRecord] = []
    warnings: list[str] = []
    stuck: set[str] = set()
    extra = 0
    while search and extra < params.max_extra_cuts:
        failing = sorted(n for n in parts if n not in stuck and state[n].failure is not None)
        if not failing:
            break
        for name in failing:
            if extra >= params.max_extra_cuts:
                break
            where = state[name].failure
            best = None
            reason = f"part {name} failed demolding at {point_text(where, 2)}"
            for candidate in fix_planes(tree, frame, name[0], where, state[name].pull, state[name].others):
                checkpoint()
                plane = PlaneRecord.from_plane(candidate, "refinement", name, reason)
                cut = cut_part(name, parts[name], plane, set(parts), params)
                if cut is None:
                    continue
                halves, islands, rec, notes = cut
                # the half holding the failure first: if it fails no better than the best cut
                # so far, the other half cannot make this cut the better one
                order = sorted(halves, key=lambda h: float(np.min(np.linalg.norm(halves[h].vertices - where, axis=1))))
                scored = {}
                for h in order:
                    scored[h] = assess(h, halves[h])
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
                warnings.append(f"part {name} fails at {point_text(where, 1)} and no cut through "
                                "that point lets both halves come off better")
                stuck.add(name)
                continue
            _, _, halves, islands, scored, rec, notes = best
            extra += 1
            records.append(rec)
            warnings += notes
            del parts[name], state[name]
            parts.update(halves)
            state.update(scored)
            changed, notes = merge_into_neighbours(parts, islands, params)
            warnings += notes
            state.update({n: assess(n, parts[n]) for n in changed})
    pulls = {n: state[n].pull for n in parts}
    demolds = {n: state[n].demold for n in parts if state[n].demold is not None}
    return Refined(parts, pulls, demolds, records, warnings)
