"""Merging across the cutting mesh: an A and a B part that hold each other (each locked by the
other, no cut frees them) are made one part when that part comes off; parts of either side
that come off alone are never merged across. Real manifold3d solids and the real removal
planner; the parts touch no cast (the lumen and the cavity are far away)."""

from __future__ import annotations

from dataclasses import replace

import manifold3d as m3d
import numpy as np

from moldtools.core.design_params import DesignParams
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.steps.s09_pull import CavitySurface
from moldtools.core.steps.s10_refine import AssessmentCache
from moldtools.core.steps.s11_checks import LumenDistance
from moldtools.core.steps.s13_disassembly import RemovalPlanner
from moldtools.core.steps.s13_merge import merge_parts

# no cast facets: the slack per facet is not asked for, but the cone needs a radius or a tree
PARAMS = replace(DesignParams(), pull=replace(DesignParams().pull, radius_mm=1.0))
FAR = m3d.Manifold.cube((2.0, 2.0, 2.0)).translate((500.0, 500.0, 500.0))
FRAME = MainFrame(np.zeros(3), np.array([0.0, 1.0, 0.0]), np.eye(3), np.eye(3))  # A side: +y


def _box(lo, hi) -> m3d.Manifold:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return m3d.Manifold.cube(tuple(hi - lo)).translate(tuple(lo))


def _merge(solids: dict[str, m3d.Manifold]):
    parts = {n: TriMesh.from_manifold(s) for n, s in solids.items()}
    planner = RemovalPlanner(CavitySurface(TriMesh.from_manifold(FAR)), TriMesh.from_manifold(FAR.translate((0, 50, 0))),
                             FRAME, None, LumenDistance(TriMesh.from_manifold(FAR)), PARAMS, AssessmentCache())
    assessed = {n: planner.assess(n, m) for n, m in parts.items()}
    pulls = {n: a.pull for n, a in assessed.items()}
    demolds = {n: a.demold for n, a in assessed.items() if a.demold is not None}
    before = planner.plan(parts, pulls, demolds)
    merged = merge_parts(parts, pulls, demolds, planner, [], PARAMS)
    return before, merged, planner.plan(merged.parts, merged.pulls, merged.demolds)


BLOCK = _box((0, 0, 0), (20, 20, 20))


def test_an_a_and_b_part_that_hold_each_other_are_merged_into_one_that_comes_off():
    # A: the upper half and a mushroom (stem, then a wider cap) sunk into B, closed all round:
    # A cannot leave B's pocket, and B cannot leave A's cap
    mushroom = _box((8, 6, 8), (12, 10, 12)) + _box((5, 3, 5), (15, 6, 15))
    a = _box((0, 10, 0), (20, 20, 20)) + mushroom
    b = _box((0, 0, 0), (20, 10, 20)) - mushroom
    before, merged, after = _merge({"A": a, "B": b})
    assert sorted(before.locked) == ["A", "B"]  # each alone is held by the other
    assert [(m.taken, m.into) for m in merged.report.merges] == [("B", "A")]  # into the larger
    assert list(merged.parts) == ["A"] and merged.report.parts_after == 1
    assert abs(merged.parts["A"].volume() - BLOCK.volume()) <= 1e-6 * BLOCK.volume()
    assert merged.parts["A"].is_watertight()
    assert after.passed and after.locked == [] and after.order == ["A"]


def test_parts_of_either_side_that_come_off_alone_are_not_merged_across():
    a, b = _box((0, 10, 0), (20, 20, 20)), _box((0, 0, 0), (20, 10, 20))
    before, merged, after = _merge({"A": a, "B": b})
    assert before.locked == [] and merged.report.merges == [] and sorted(merged.parts) == ["A", "B"]
    assert after.passed and sorted(after.order) == ["A", "B"]


def test_the_assembly_line_tells_the_hold_as_it_ended():
    from moldtools.core.pipeline import _still_locked
    from moldtools.core.steps.s13_unlock import Unlocked

    mushroom = _box((8, 6, 8), (12, 10, 12)) + _box((5, 3, 5), (15, 6, 15))
    before, merged, _ = _merge({"A": _box((0, 10, 0), (20, 20, 20)) + mushroom,
                                "B": _box((0, 0, 0), (20, 10, 20)) - mushroom})
    why = "no cut through where they are held frees more"
    line = _still_locked(Unlocked({}, {}, {}, [], [], before, why), merged.report)
    assert line.startswith("assembly: 0 extra cut(s)") and "B and A held each other across the cutting mesh" in line
    assert "still locked" not in line  # the merge freed them: the search's last word is not the final one
    # nothing merged: the parts are still locked, and the line says why
    unmerged = replace(merged.report, merges=[])
    assert _still_locked(Unlocked({}, {}, {}, [], [], before, why), unmerged).endswith(f"A, B still locked: {why}")
