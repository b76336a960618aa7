"""Fewer, sturdier parts (issue 9): neighbouring parts merged where their union still comes off.

theta is checked at each centerline edge alone, and the refinement and the assembly's search
cut wherever a part fails, so a mold comes out with more parts than it needs: pieces of a few
cm3 that come off the way their neighbour does (the sample: 16 parts, 6 of them under
5,000 mm3). Each one is another part to print, deburr, pin and place. Two parts on the same side
of the cutting mesh that share a parting face are merged when their union comes off the cast
along one pull (the demolding move is the truth, as in the refinement) and the removal order
still holds: the plan of the parts with the union in their place leaves no part locked that was
free (`RemovalPlanner.plan`). Two locked parts on either side are merged, first, when their
union comes off and is free in the plan: they held each other and no cut freed them
(`_across`). Otherwise the smallest part is merged first (a crumb is the least sturdy), into
the neighbour it shares most face with; the union keeps the larger part's name.

A face that a user's plane made is the user's decision and is never merged across. The search
is a function of the parts alone (and the user's planes), so a design replayed from its plane
records merges the same way. An edited design replays the merges it was given instead
(`replay_merges`, by part name, as the cuts replay by record): the removal plan couples every
part, so searching again after one plane moved could merge otherwise far from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from moldtools.core.cancel import checkpoint
from moldtools.core.design_params import DesignParams
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.steps.s07_cutting_planes import PlaneRecord
from moldtools.core.steps.s08_mold_parts import face_contact_mm2
from moldtools.core.steps.s09_pull import PullResult
from moldtools.core.steps.s11_checks import DemoldCheck
from moldtools.core.steps.s13_disassembly import RemovalPlanner

# a vertex within this of a user's plane lies on it (the plane's cut is exact to float64; the
# part was snapped to float32 at most, 1e-5 mm at these sizes)
_ON_PLANE_MM = 1e-3


@dataclass
class Merge:
    """`into` absorbed `taken` across a shared face of `contact_mm2`."""

    into: str
    taken: str
    contact_mm2: float
    volume_mm3: float  # of the union

    def to_dict(self) -> dict:
        return {"into": self.into, "taken": self.taken, "contact_mm2": round(self.contact_mm2, 3),
                "volume_mm3": round(self.volume_mm3, 3)}


@dataclass
class MergeReport:
    """The part counts before and after, the merges in the order made, the pairs tried."""

    parts_before: int
    parts_after: int
    merges: list[Merge] = field(default_factory=list)
    tried: int = 0
    skipped: list[str] = field(default_factory=list)  # given merges not made, and why

    def pairs(self) -> list[tuple[str, str]]:
        """(taken, into) of each merge, in order: what `replay_merges` makes again."""
        return [(m.taken, m.into) for m in self.merges]

    def to_dict(self) -> dict:
        return {"parts_before": self.parts_before, "parts_after": self.parts_after, "tried": self.tried,
                "merges": [m.to_dict() for m in self.merges], "skipped": list(self.skipped)}


@dataclass
class Merged:
    parts: dict[str, TriMesh]
    pulls: dict[str, PullResult]
    demolds: dict[str, DemoldCheck]
    report: MergeReport


def _on_plane_box(mesh: TriMesh, plane: PlaneRecord) -> tuple[np.ndarray, np.ndarray] | None:
    """The box of `mesh`'s faces lying on `plane`, None if it has none."""
    on = np.abs(plane.signed_distance(mesh.vertices)) < _ON_PLANE_MM
    flat = on[mesh.faces].all(axis=1)
    if not flat.any():
        return None
    corners = mesh.vertices[mesh.faces[flat]].reshape(-1, 3)
    return corners.min(axis=0), corners.max(axis=0)


def _user_face(a: TriMesh, b: TriMesh, planes: list[PlaneRecord]) -> bool:
    """Whether `a` and `b` both have faces on one of the user's `planes`, where they overlap:
    the two sides of that plane's cut (only the part it split has faces on it)."""
    return any(parts_meet_on({"a": a, "b": b}, planes))


def parts_meet_on(parts: dict[str, TriMesh], planes: list[PlaneRecord]) -> list[bool]:
    """For each plane, whether two of `parts` still meet on it (both with faces on it, where
    their boxes overlap): False for a plane the merges made go (its two sides one part now) or
    one that cut nothing."""
    out = []
    for plane in planes:
        boxes = [b for b in (_on_plane_box(m, plane) for m in parts.values()) if b is not None]
        out.append(any(np.all(a[0] <= b[1] + _ON_PLANE_MM) and np.all(b[0] <= a[1] + _ON_PLANE_MM)
                       for i, a in enumerate(boxes) for b in boxes[i + 1:]))
    return out


def _joined(parts: dict[str, TriMesh], pulls: dict[str, PullResult], demolds: dict[str, DemoldCheck],
            taken: str, into: str, mesh: TriMesh, assessed) -> tuple[dict, dict, dict]:
    """(parts, pulls, demolds) with `taken` gone into `into`, now `mesh` with its assessment."""
    parts = {n: m for n, m in parts.items() if n != taken} | {into: mesh}
    pulls = {n: p for n, p in pulls.items() if n != taken} | {into: assessed.pull}
    demolds = {n: d for n, d in demolds.items() if n not in (taken, into)}
    if assessed.demold is not None:
        demolds[into] = assessed.demold
    return parts, pulls, demolds


def _across(a: str, b: str, plan) -> bool:
    """Whether parts on either side of the cutting mesh may be merged: both are locked in the
    removal plan. Two such parts can hold each other where the parting surface is steep beside
    an out-of-plane branch, in pieces too small for the unlock search to cut again (sample
    seed 4 at 200k: A11 and B11); their union may come off whole (seed 4's does, seed 7's A7
    and B7 do not)."""
    return a in plan.locked and b in plan.locked


def merge_parts(parts: dict[str, TriMesh], pulls: dict[str, PullResult], demolds: dict[str, DemoldCheck],
                planner: RemovalPlanner, user_planes: list[PlaneRecord], params: DesignParams) -> Merged:
    """Merge neighbouring parts (see the module docstring) until no pair can be. `pulls`,
    `demolds`: each part's with the cast alone (the refinement's); a pair once refused is not
    tried again while both parts are as they were (the work is bounded: every pair at most once
    per merge made)."""
    parts, pulls, demolds = dict(parts), dict(pulls), dict(demolds)
    report = MergeReport(len(parts), len(parts))
    if not params.merge_parts:
        return Merged(parts, pulls, demolds, report)
    plan = planner.plan(parts, pulls, demolds)
    digest = planner.cache.digest
    contacts: dict[tuple[bytes, bytes], tuple[float, object]] = {}  # by content: a pair is unioned once
    refused: set[tuple[bytes, bytes]] = set()
    solids = {n: m.to_manifold() for n, m in parts.items()}
    while True:
        keys = {n: digest(m) for n, m in parts.items()}
        volumes = {n: solids[n].volume() for n in parts}
        pairs = []
        for a in sorted(parts):
            for b in sorted(parts):
                # a and b on the same side (the pull's nominal sense and the names follow it),
                # or on either side and both locked: a pair that holds each other (`_across`)
                if a >= b or (keys[a], keys[b]) in refused or (a[0] != b[0] and not _across(a, b, plan)):
                    continue
                if (keys[a], keys[b]) not in contacts:
                    contacts[(keys[a], keys[b])] = face_contact_mm2(solids[a], solids[b])
                contact, union = contacts[(keys[a], keys[b])]
                if union is not None and contact > params.clean.min_contact_mm2:
                    # a pair that holds each other first: its hold is what the merge can break
                    pairs.append((a[0] == b[0], min(volumes[a], volumes[b]), -contact, a, b))
        made = None
        for _, _, neg_contact, a, b in sorted(pairs):
            checkpoint()
            report.tried += 1
            refused.add((keys[a], keys[b]))  # a merged pair is gone; a refused one stays refused
            small, big = sorted((a, b), key=lambda n: (volumes[n], n))
            if _user_face(parts[small], parts[big], user_planes):
                continue
            union = contacts[(keys[a], keys[b])][1]
            mesh = TriMesh.from_manifold(union)
            assessed = planner.assess(big, mesh)
            if assessed.failure is not None:
                continue
            new, new_pulls, new_demolds = _joined(parts, pulls, demolds, small, big, mesh, assessed)
            new_plan = planner.plan(new, new_pulls, new_demolds)
            # no part locked that was free: a locked one merged is the union's to answer for
            # (a union across the sides only if it comes off: it was made to break their hold)
            allowed = set(plan.locked) - {a, b} | ({big} if {a, b} & set(plan.locked) and a[0] == b[0] else set())
            if set(new_plan.locked) <= allowed:
                made = (small, big, union, mesh, -neg_contact, new, new_pulls, new_demolds, new_plan)
                break
        if made is None:
            break
        small, big, union, mesh, contact, parts, pulls, demolds, plan = made
        solids = {n: s for n, s in solids.items() if n not in (small, big)} | {big: union}
        report.merges.append(Merge(big, small, contact, mesh.volume()))
    report.parts_after = len(parts)
    return Merged(parts, pulls, demolds, report)


def replay_merges(parts: dict[str, TriMesh], pulls: dict[str, PullResult], demolds: dict[str, DemoldCheck],
                  pairs: list[tuple[str, str]], planner: RemovalPlanner, user_planes: list[PlaneRecord],
                  params: DesignParams) -> Merged:
    """The given merges (taken, into), in order, where both parts are there and still share a
    face no user's plane made; each union's pull is found as the refinement finds one (the
    assembly step then checks the order). A merge not made is named in `skipped`."""
    parts, pulls, demolds = dict(parts), dict(pulls), dict(demolds)
    report = MergeReport(len(parts), len(parts), tried=len(pairs))
    # the unions made as the search makes them (operands in name order, each union's own
    # solid kept), so a replay gives the searched parts to the bit
    solids = {n: m.to_manifold() for n, m in parts.items()}
    for taken, into in pairs:
        checkpoint()
        if taken not in parts or into not in parts:
            report.skipped.append(f"{taken} into {into}: part {taken if taken not in parts else into} does not exist")
            continue
        contact, union = face_contact_mm2(*(solids[n] for n in sorted((taken, into))))
        if union is None or contact <= params.clean.min_contact_mm2:
            report.skipped.append(f"{taken} into {into}: they share no face")
            continue
        if _user_face(parts[taken], parts[into], user_planes):
            report.skipped.append(f"{taken} into {into}: a user's plane parts them")
            continue
        mesh = TriMesh.from_manifold(union)
        assessed = planner.assess(into, mesh)
        parts, pulls, demolds = _joined(parts, pulls, demolds, taken, into, mesh, assessed)
        solids = {n: x for n, x in solids.items() if n != taken} | {into: union}
        report.merges.append(Merge(into, taken, contact, mesh.volume()))
    report.parts_after = len(parts)
    return Merged(parts, pulls, demolds, report)
