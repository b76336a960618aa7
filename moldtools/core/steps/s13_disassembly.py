"""Pull directions and a removal order found together (paper 3.3.2, made automatic).

The refinement (s10) gives each part a pull that clears the compliant cast, part by part, as
if the other parts were not there. They are: the mold parts are rigid against each other and
against the core's plate, which stays in the body's pocket while the cast is demolded. So
the order is searched round by round: every part still in place gets a pull from its cone LP
with one more row per face it shares with a rigid neighbour still in place (the part may
slide along that face, never press into it: `s09_pull` rigid rows), checked by moving it
past the lumen (s11 demolding, learning a failed approach as in s10) and past everything
still in place (`s13_assembly.first_block`). Every part that comes off so is removed; then
the next round. The parts left when none comes off are locked, with what holds them.

Removing a part only takes rows away from the others, so the parts found free in one round
come off in any order among themselves, and a part is solved again only when a part it
touched or ran into has come off since (its LP and moves are otherwise the same).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from moldtools.core.cancel import checkpoint
from moldtools.core.design_params import DesignParams
from moldtools.core.geometry.distance import MeshDistance
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.tree import CenterlineTree
from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.steps.s09_pull import RIGID_TOL, CavitySurface, PartCone, PullResult, part_pull_cone
from moldtools.core.steps.s10_refine import LEARN_ROUNDS, Assessed, AssessmentCache, approach_limit, assess_part
from moldtools.core.steps.s11_checks import DemoldCheck, LumenDistance, check_demold
from moldtools.core.steps.s13_assembly import (PLATE, AssemblyReport, Blocking, apart_travel, boxes_near, solid_box,
                                               first_block, sampled_travels, contact_normals)



@dataclass
class Removal:
    """How one part comes off: its pull with the parts in place then, and its lumen move."""

    pull: PullResult
    demold: DemoldCheck | None
    round: int


@dataclass
class _Trial:
    """One part's answer for one set of rigid neighbours in place (reused while they stay)."""

    pull: PullResult
    demold: DemoldCheck | None
    blockers: set[str]  # what its move ran into (empty: it comes off)
    touching: set[str]  # the neighbours whose faces gave it rigid rows
    blocking: list[Blocking] = field(default_factory=list)
    # where it is held (a part that does not come off): its first contact with what it runs
    # into, or its closest approach to the lumen on its last pull tried, or the cast facet
    # that binds its cone; None if none of these is known
    held_at: np.ndarray | None = None
    tried: list[np.ndarray] = field(default_factory=list)  # the failed approaches learnt from


def _pull_among(name: str, mesh: TriMesh, cone: PartCone, refined: PullResult, known: DemoldCheck | None,
                rigid_rows: dict[str, np.ndarray], touching: set[str], moved: Callable[[np.ndarray], DemoldCheck]
                ) -> _Trial:
    """The part's pull with the rigid rows of the `touching` neighbours in place (the
    refinement's own, with its lumen move `known`, where it slides along them all) and its lumen
    move along a direction (`moved`), learning from a failed one as s10 does; not yet moved
    past the obstacles."""
    rigid = np.vstack([rigid_rows[n] for n in sorted(touching)]) if touching else np.zeros((0, 3))
    pull, demold = refined, known
    slides = refined.direction is not None and (not len(rigid) or float((rigid @ refined.direction).max()) <= RIGID_TOL)
    if not (slides and known is not None and known.passed):
        start = refined.direction if refined.direction is not None else refined.best_direction
        limits = []
        for _ in range(LEARN_ROUNDS + 1):
            pull = cone.solve(limits, rigid, nominal=start)
            if pull.direction is None:
                # held by its rigid neighbours if the cast alone lets it go (the refinement's pull)
                held = set(touching) if refined.direction is not None and touching else {"cast"}
                # the rigid rows alone leave no direction: the cast facet that binds its own cone
                where = (pull.worst_point if pull.worst_point is not None else refined.worst_point) \
                    if demold is None or demold.passed else np.asarray(demold.location, float)
                if where is None:  # no cavity facet binds it either: the part itself
                    where = mesh.vertices.mean(axis=0)
                return _Trial(pull, None, held, touching, held_at=where, tried=[lim.point for lim in limits])
            demold = moved(pull.direction)
            if demold.passed:
                break
            limits.append(approach_limit(pull.direction, demold))
        if not demold.passed:
            return _Trial(pull, demold, {"cast"}, touching, held_at=np.asarray(demold.location, float),
                          tried=[lim.point for lim in limits])
    return _Trial(pull, demold, set(), touching)


def _moved_past(trial: _Trial, name: str, solid, in_place: dict[str, object], boxes: dict, params: DesignParams,
                hit_of) -> _Trial:
    """`trial` (a pull that clears the cast) with its move past each obstacle in place: sampled
    at travels from `first_travel_mm` doubling while the part's box meets that obstacle's
    (`hit_of(other, compute)` runs or recalls `first_block` for the pair)."""
    d = trial.pull.direction
    blocking = []
    for other in in_place:
        # at the travel where the boxes part they only touch: nothing to share there
        apart = apart_travel(*boxes[name], d, [boxes[other]])
        travels = [t for t in sampled_travels(params.assembly.first_travel_mm, apart) if t < apart]
        hit = hit_of(other, lambda: first_block(solid, d, boxes[name], in_place[other], boxes[other], travels,
                                                params.assembly))
        if hit is not None:
            blocking.append(Blocking(name, other, *hit))
    return replace(trial, blockers={b.by for b in blocking}, blocking=blocking,
                   held_at=min(blocking, key=lambda b: b.travel_mm).at if blocking else None)


def plan_disassembly(parts: dict[str, TriMesh], cones: dict[str, PartCone], pulls: dict[str, PullResult],
                     demolds: dict[str, DemoldCheck], plate: TriMesh, lumen: LumenDistance,
                     params: DesignParams, keys: dict[str, bytes] | None = None, memo: dict | None = None
                     ) -> tuple[AssemblyReport, dict[str, Removal]]:
    """The removal order of `parts` (final meshes) with each part's pull as it comes off;
    `cones` their pull LPs, `pulls`/`demolds` the refinement's (the start direction, and its
    move reused when the direction stays), `plate` the core's plate, in place throughout.
    `keys` (a content digest per part and for PLATE) and `memo` let a later call (a plane
    edit) reuse each pair's contact faces and each part's answer for the same part among the
    same neighbours."""
    memo = {} if memo is None else memo
    pulls_memo, hits_memo = memo.setdefault("pulls", {}), memo.setdefault("hits", {})
    moves_memo = memo.setdefault("moves", {})
    contacts = memo.setdefault("contacts", {})
    t0 = time.perf_counter()
    solids = {n: m.to_manifold() for n, m in parts.items()} | {PLATE: plate.to_manifold()}
    boxes = {n: solid_box(s) for n, s in solids.items()}
    meshes = dict(parts) | {PLATE: plate}
    distance: dict[str, MeshDistance] = {}  # built only for a pair not known from a previous call
    # faces each part shares with each neighbour, found once (their union changes per round)
    rows: dict[str, dict[str, np.ndarray]] = {}
    for name, mesh in parts.items():
        checkpoint()
        rows[name] = {}
        for other in meshes:
            if other == name or not boxes_near(boxes[name], boxes[other]):
                continue
            key = None if keys is None else (keys[name], keys[other], params.assembly.min_holding_face_mm2)
            found = contacts.get(key) if key is not None else None
            if found is None:
                if other not in distance:
                    distance[other] = MeshDistance(meshes[other])
                found = contact_normals(mesh, distance[other], params.assembly.min_holding_face_mm2)
                if key is not None:
                    contacts[key] = found
            if len(found):
                rows[name][other] = found
    left = set(parts)
    order: list[str] = []
    removed: dict[str, Removal] = {}
    trials: dict[str, _Trial] = {}
    gone_since: dict[str, set[str]] = {n: set() for n in parts}
    blocking: list[Blocking] = []
    round_no = 0
    while left:
        round_no += 1
        free = []
        for name in sorted(left):
            old = trials.get(name)
            if old is None or gone_since[name] & (old.touching | old.blockers):
                checkpoint()
                in_place = {n: solids[n] for n in (left - {name}) | {PLATE}}
                touching = {n for n in in_place if n in rows[name]}
                # a pull depends on the part and the neighbours whose faces hold it; a move past
                # an obstacle on the pair and the pull: each is recalled by content
                key = None if keys is None else (name, keys[name], frozenset(keys[n] for n in touching))
                trial = pulls_memo.get(key) if key is not None else None
                if trial is None:
                    def moved(d, name=name):
                        # the same move is asked again among other neighbours (the LP often
                        # lands on the same direction): recalled by the part and the direction
                        if keys is None:
                            return check_demold(name, parts[name], d, lumen, params.checks, params.wall)
                        k = (name, keys[name], d.tobytes())
                        if k not in moves_memo:
                            moves_memo[k] = check_demold(name, parts[name], d, lumen, params.checks, params.wall)
                        return moves_memo[k]
                    trial = _pull_among(name, parts[name], cones[name], pulls[name], demolds.get(name), rows[name],
                                        touching, moved)
                    if key is not None:
                        pulls_memo[key] = trial
                if not trial.blockers:
                    d = trial.pull.direction

                    def hit_of(other, compute, name=name, d=d):
                        if keys is None:
                            return compute()
                        k = (keys[name], keys[other], d.tobytes())
                        if k not in hits_memo:
                            hits_memo[k] = compute()
                        return hits_memo[k]
                    trial = _moved_past(trial, name, solids[name], in_place, boxes, params, hit_of)
                trials[name] = trial
                gone_since[name] = set()
            if not trials[name].blockers:
                free.append(name)
        if not free:
            break
        for name in free:
            t = trials[name]
            removed[name] = Removal(t.pull, t.demold, round_no)
            blocking += t.blocking
        order += free
        left -= set(free)
        for name in left:
            gone_since[name] |= set(free)
    locked = sorted(left)
    warnings = []
    for name in locked:
        t = trials[name]
        blocking += t.blocking
        held = sorted(t.blockers - {"cast"})
        if t.pull.direction is not None:
            why = f"along its pull it runs into {', '.join(held)}"
        elif held:
            why = f"no pull slides clear of {', '.join(held)} (in place) and the cast"
        else:
            why = "no pull clears the cast"
        warnings.append(f"assembly: part {name} cannot be taken off: {why}")
    report = AssemblyReport(order, locked, blocking, time.perf_counter() - t0, warnings,
                            {n: trials[n].held_at for n in locked if trials[n].held_at is not None},
                            {n: trials[n].tried for n in locked}, {n: trials[n].pull for n in locked})
    return report, removed


class RemovalPlanner:
    """Removal plans of changing sets of parts of one design (the cast, the plate and the lumen
    fixed), for the searches that try many sets differing in a part or two (`s13_unlock`'s
    cuts, `s13_merge`'s merges): each part's cast-alone assessment (the refinement's `cache`),
    its cone and each plan's answers are kept by content, so a set is solved only where it
    differs. `memo` (a previous planner's, for the same cavity and plate) carries them over."""

    def __init__(self, cavity: CavitySurface, plate: TriMesh, frame: MainFrame, tree: CenterlineTree,
                 lumen: LumenDistance, params: DesignParams, cache: AssessmentCache, memo: dict | None = None) -> None:
        self.cavity, self.plate, self.frame, self.tree, self.lumen = cavity, plate, frame, tree, lumen
        self.params, self.cache = params, cache
        self.memo = {} if memo is None else memo
        self.cones: dict[tuple[str, bytes], PartCone] = self.memo.setdefault("cones", {})
        self._cavity_key, self._plate_key = cache.digest(cavity.mesh), cache.digest(plate)

    def assess(self, name: str, mesh: TriMesh) -> Assessed:
        """The part's pull and lumen move with the cast alone (s10's, recalled by content)."""
        return self.cache.get(name, mesh, self._cavity_key,
                              lambda: assess_part(name, mesh, self.cavity, self.frame, self.tree, self.lumen,
                                                  self.params))

    def plan(self, parts: dict[str, TriMesh], pulls: dict[str, PullResult],
             demolds: dict[str, DemoldCheck]) -> AssemblyReport:
        """`plan_disassembly` of `parts` with the plate in place (their pulls and lumen moves as
        the refinement found them: the start directions)."""
        keys = {n: self.cache.digest(m) for n, m in parts.items()}
        for n, m in parts.items():
            if (n, keys[n]) not in self.cones:
                self.cones[(n, keys[n])] = part_pull_cone(n, m, self.cavity, self.frame, self.tree, self.params.pull,
                                                          self.params.wall)
        return plan_disassembly(parts, {n: self.cones[(n, keys[n])] for n in parts}, pulls, demolds, self.plate,
                                self.lumen, self.params, keys | {PLATE: self._plate_key},
                                self.memo.setdefault("disassembly", {}))[0]
