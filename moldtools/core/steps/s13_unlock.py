"""Extra cuts where the parts have no removal order (issue 9: "where no order exists, cutting
is redone, as the refinement does for the lumen").

The refinement (s10) cuts a part until it comes off the cast alone. Among rigid neighbours a
set of parts can still hold each other (a cycle: each one's pull, with the others in place,
runs into the cast or into them; `s13_disassembly`). Such a cycle forms where two parts on
either side of the cutting mesh both graze the cast near one place, each needing to move
through the other there. A cut of a locked part through where it is held (`fix_planes`, the
refinement's candidates, about the point `AssemblyReport.held_at`) can free the piece away
from that place, and leave a smaller locked piece to cut again. Each round the search finds,
for every locked part, its first candidate whose halves each come off the cast alone and
after which the parts left locked hold less (`_progress`), keeps the one of them that leaves
the fewest parts locked (then the least volume), and repeats, at most
`DesignParams.max_unlock_cuts` times. Taking the first freeing cut of all instead shaved one
side of a cycle again and again (seed 1 of the sample kept 2 parts locked; cut on the other
side first, it came apart).
Where no cut of one locked part frees more, two locked parts that share a face are parted
anew: their union is cut by the same candidates about where either is held (a record that
`joins` the second part to the one it `splits`), and kept by the same test. Two parts can hold
each other along their whole shared face, which no cut of either one alone moves; a plane
through their union puts the face elsewhere (sample seed 9 at 100k: A10 and B10, 7.5 and
0.8 cm3, each needing to move through the other, came off once their union was cut into
7.8 and 0.5 cm3; seed 8: two such re-partings freed five locked parts).
Each cut is a plane record (source "assembly"), so the design replays from its records.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace

import numpy as np

from moldtools.core.cancel import checkpoint
from moldtools.core.design_params import DesignParams
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.tree import CenterlineTree
from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.steps.s07_cutting_planes import PlaneRecord
from moldtools.core.steps.s09_pull import PullResult
from moldtools.core.steps.s10_refine import cut_part, fix_planes, joined_part, merge_into_neighbours
from moldtools.core.steps.s11_checks import DemoldCheck
from moldtools.core.steps.s13_assembly import AssemblyReport
from moldtools.core.steps.s13_disassembly import RemovalPlanner
from moldtools.core.geometry.placement import point_text


@dataclass
class Unlocked:
    """The parts after the cuts that free locked ones, each with its pull and lumen move (as
    the refinement found them), the cuts made, the report lines and the last removal plan."""

    parts: dict[str, TriMesh]
    pulls: dict[str, PullResult]
    demolds: dict[str, DemoldCheck]
    records: list[PlaneRecord]
    warnings: list[str]
    report: AssemblyReport
    still_locked: str = ""  # why the parts left locked are (the report line is the pipeline's: merging may free them)


def _locked_volume(report: AssemblyReport, parts: dict[str, TriMesh]) -> float:
    return sum(parts[n].volume() for n in report.locked)


def _progress(new: AssemblyReport, new_parts: dict[str, TriMesh], old: AssemblyReport,
              old_parts: dict[str, TriMesh], min_piece_mm3: float) -> bool:
    """A cut is kept if no more parts are left locked and what they hold is smaller by at least
    a piece the refinement would make (`min_extra_part_mm3`): the search then ends, within its
    budget, instead of shaving slivers off a part that stays locked."""
    return (len(new.locked) <= len(old.locked)
            and _locked_volume(new, new_parts) <= _locked_volume(old, old_parts) - max(min_piece_mm3, 1e-9))


def _candidates(report: AssemblyReport, members: tuple[str, ...], pull: PullResult, tree: CenterlineTree,
                frame: MainFrame, others_of):
    """(point, plane) to try for the locked part `members[0]` (with `members[1]`, if given:
    their union): the refinement's candidates (`fix_planes`) about where each is held, then
    about each approach it failed on, then about the places that limited its pull from the
    cast alone (`others_of(name)`), each farther than 2 mm from the points before (a cycle of
    parts can be broken at either end of a contact); turned about the pull the first tried
    among the parts holding it (where its cone is bound) or else `pull`."""
    points: list[np.ndarray] = []
    for name in members:
        for p in [report.held_at.get(name)] + list(report.tried.get(name, [])) + others_of(name):
            if p is not None and all(np.linalg.norm(p - q) > 2.0 for q in points):
                points.append(np.asarray(p, float))
    for where in points:
        others = [q for q in points if q is not where]
        for candidate in fix_planes(tree, frame, members[0][0], where, report.held_pulls.get(members[0], pull),
                                    others):
            yield where, candidate


def unlock_parts(parts: dict[str, TriMesh], pulls: dict[str, PullResult], demolds: dict[str, DemoldCheck],
                 frame: MainFrame, tree: CenterlineTree, params: DesignParams, planner: RemovalPlanner) -> Unlocked:
    """Cut locked parts until a removal order exists (or no cut helps, or the budget is spent).
    `parts`, `pulls`, `demolds`: the refinement's; `planner`: the removal plans among the cast
    and the core's plate, with the refinement's assessments (a piece cut before is not moved
    again)."""
    assess, plan = planner.assess, planner.plan
    parts, pulls, demolds = dict(parts), dict(pulls), dict(demolds)
    report = plan(parts, pulls, demolds)
    records: list[PlaneRecord] = []
    warnings: list[str] = []

    def first_freeing(name: str, joins: str | None = None):
        """The first candidate cut of `name` (with `joins`: of their union) that `_progress`
        keeps, as the state after it."""
        whole = parts[name] if joins is None else joined_part(parts, name, joins)
        if whole is None:
            return None
        members = (name,) if joins is None else (name, joins)
        for where, candidate in _candidates(report, members, pulls[name], tree, frame,
                                            lambda n: assess(n, parts[n]).others):
            checkpoint()
            reason = (f"part {name} is held in the assembly at {point_text(where, 2)}" if joins is None else
                      f"parts {name} and {joins} hold each other in the assembly at {point_text(where, 2)}")
            record = replace(PlaneRecord.from_plane(candidate, "assembly", name, reason), joins=joins)
            cut = cut_part(name, whole, record, set(parts), params)
            if cut is None:
                continue
            halves, islands, rec, notes = cut
            if any(assess(h, m).failure is not None for h, m in halves.items()):
                continue  # a half that does not come off the cast alone frees nothing
            new = {n: m for n, m in parts.items() if n not in members} | halves
            changed, merged = merge_into_neighbours(new, islands, params)
            new_pulls = {n: p for n, p in pulls.items() if n not in members}
            new_demolds = {n: d for n, d in demolds.items() if n not in members}
            for n in set(halves) | set(changed):
                a = assess(n, new[n])
                new_pulls[n] = a.pull
                if a.demold is not None:
                    new_demolds[n] = a.demold
            new_report = plan(new, new_pulls, new_demolds)
            if _progress(new_report, new, report, parts, params.min_extra_part_mm3):
                return new, new_pulls, new_demolds, new_report, rec, notes + merged
        return None

    def first_of_each(tries) -> list:
        """Each try's (part, joined part) first freeing cut, up to one that leaves none locked."""
        found = []
        for name, joins in tries:
            f = first_freeing(name, joins)
            if f is not None:
                found.append(f)
                if not f[3].locked:
                    break  # none left locked: no later cut can do better (ties keep the first)
        return found

    while report.locked and len(records) < params.max_unlock_cuts:
        checkpoint()
        # each locked part's first freeing cut; the one leaving fewest locked, then least
        # locked volume, is kept (the first of all would shave one side of a cycle for ever)
        found = first_of_each((name, None) for name in report.locked)
        if not found:
            # no cut of one part frees more: two locked parts parted anew, the larger's name kept
            found = first_of_each(sorted((a, b), key=lambda n: (-parts[n].volume(), n))
                                  for a, b in itertools.combinations(sorted(report.locked), 2))
        if not found:
            break
        parts, pulls, demolds, report, rec, notes = min(
            found, key=lambda f: (len(f[3].locked), _locked_volume(f[3], f[0])))
        records.append(rec)
        warnings += notes
    why = ""
    if report.locked:
        why = (f"the {params.max_unlock_cuts} cuts allowed are made (--max-unlock-cuts)"
               if len(records) >= params.max_unlock_cuts
               else "no cut through where they are held, of one part or of two parted anew, frees more")
    elif records:
        warnings.append(f"assembly: {len(records)} extra cut(s) (source \"assembly\") made where parts held "
                        "each other: " + ", ".join(f"{r.splits}{f' with {r.joins}' if r.joins else ''} at "
                                                   f"{point_text(r.origin, 1)}" for r in records))
    return Unlocked(parts, {n: pulls[n] for n in parts}, {n: d for n, d in demolds.items() if n in parts},
                    records, warnings, report, why)
