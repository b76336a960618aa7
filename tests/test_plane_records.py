"""Cutting planes as editable records: a design replayed from its own records is the same
design; moving one plane changes only the parts it splits; records survive JSON."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from moldtools.core.steps import s11_checks
from moldtools.core.steps.s07_cutting_planes import PlaneRecord
from moldtools.core.design import run_design
from moldtools.core.errors import InputError


@pytest.fixture(scope="module")
def designed(sample_50k_design):
    return sample_50k_design


def _meshes(result) -> dict:
    return {p.name: p.mesh for p in result.parts}


def _unpinned(result) -> dict:
    """The parts before their registration pins (the assembly's)."""
    return {p.name: p.mesh for p in result.steps["assembly"].parts}


def _same(a, b) -> bool:
    return a.vertices.shape == b.vertices.shape and np.array_equal(a.vertices, b.vertices) \
        and np.array_equal(a.faces, b.faces)


@pytest.mark.slow
def test_the_records_of_a_design_give_that_design_again(designed):
    case, first = designed
    # every check passes but the assembly's (if a part stays locked by its neighbours)
    assert set(first.checks.failures) <= set(first.checks.assembly.failures), first.checks.failures
    sources = [p.source for p in first.cutting_planes]
    assert "theta" in sources and "refinement" in sources  # both kinds are replayed
    again = run_design(case, planes=first.cutting_planes)  # from scratch, not reusing anything
    assert sorted(_meshes(again)) == sorted(_meshes(first))
    for name, mesh in _meshes(first).items():
        assert _same(_meshes(again)[name], mesh), name
    # the merges searched again, or made again by name, are the same merges
    replayed = run_design(case, planes=first.cutting_planes, previous=again, merges=first.merge.pairs())
    assert again.merge.pairs() == replayed.merge.pairs() == first.merge.pairs() and first.merge.merges
    for name, mesh in _meshes(first).items():
        assert _same(_meshes(replayed)[name], mesh), name
    assert again.checks.failures == first.checks.failures and [p.to_dict() for p in again.cutting_planes] == [p.to_dict() for p in first.cutting_planes]


@pytest.mark.slow
def test_moving_one_plane_changes_only_the_parts_it_splits(designed, monkeypatch):
    case, first = designed
    k = max(i for i, p in enumerate(first.cutting_planes) if p.splits is not None)
    plane = first.cutting_planes[k]
    planes = list(first.cutting_planes)
    planes[k] = replace(plane, origin=plane.origin + 0.5 * plane.normal, source="user")
    # the parts the checks move past the lumen (the real check, watched)
    checked = []

    def check_demold(name, *args):
        checked.append(name)
        return real_check(name, *args)
    real_check = s11_checks.check_demold
    monkeypatch.setattr(s11_checks, "check_demold", check_demold)
    # the merges made again by name, as the workbench does after an edit
    moved = run_design(case, planes=planes, previous=first, merges=first.merge.pairs())
    assert moved.merge.pairs() == first.merge.pairs() and not moved.merge.skipped
    before, after = _unpinned(first), _unpinned(moved)
    assert sorted(after) == sorted(before)
    changed = sorted(n for n in after if not _same(after[n], before[n]))
    assert changed == sorted(plane.into)  # the two halves of the moved plane, nothing else
    # pinned, a part changes only where a pin or its hole joins it to one of the halves
    partners = {q for r in (first, moved) for pair in r.pins.registered if set(pair.parts) & set(plane.into)
                for q in pair.parts}
    pinned = sorted(n for n in _meshes(moved) if not _same(_meshes(moved)[n], _meshes(first)[n]))
    assert set(plane.into) <= set(pinned) <= set(plane.into) | partners, pinned
    # the halves traded material across the moved plane; together they are what they were
    v = {n: (before[n].volume(), after[n].volume()) for n in plane.into}
    assert all(abs(b - a) > 1.0 for b, a in v.values())
    assert sum(a for _, a in v.values()) == pytest.approx(sum(b for b, _ in v.values()), rel=1e-6)
    assert moved.checks.volumes.passed
    # a part the edit left as it was, coming off the same way, keeps its lumen move: the
    # checks move only the parts the edit changed
    was = {p.name: p for p in first.parts}
    same = {p.name for p in moved.parts if _same(p.mesh, was[p.name].mesh)
            and np.array_equal(p.pull.direction, was[p.name].pull.direction)}
    assert len(same) >= len(first.parts) // 2 and not same & set(checked), (same, checked)

    def move(check) -> dict:
        return {k: v for k, v in check.to_dict().items() if k != "time_s"}
    kept = {c.part: move(c) for c in first.checks.demolding}
    assert all(move(c) == kept[c.part] for c in moved.checks.demolding if c.part in same)
    # only the steps from the cutting planes on ran again
    assert moved.steps["tbt"] is first.steps["tbt"] and moved.steps["cutting_mesh"] is first.steps["cutting_mesh"]


@pytest.mark.slow
def test_a_disabled_plane_leaves_its_part_whole(designed):
    case, first = designed
    k = max(i for i, p in enumerate(first.cutting_planes) if p.splits is not None)
    plane = first.cutting_planes[k]
    planes = [replace(p, enabled=False) if i == k else p for i, p in enumerate(first.cutting_planes)]
    fewer = run_design(case, planes=planes, previous=first)
    assert sorted(_meshes(fewer)) == sorted(set(_meshes(first)) - {plane.into[1]})
    # before their pins (which change with the parts they join)
    whole = _unpinned(fewer)[plane.splits].volume()
    assert whole == pytest.approx(sum(_unpinned(first)[n].volume() for n in plane.into), rel=1e-6)
    assert fewer.cutting_planes[k].note == "disabled"


def test_a_record_survives_json():
    rec = PlaneRecord([1.5, -2.0, 30.25], [0.0, 3.0, 4.0], "B", "refinement", "B2", ("B2", "B7"),
                      into_part=[0.0, 0.0, -1.0], edge=(4, 1), covers=[(4, 1)], reason="part B2 failed at [1, 2, 3]")
    assert np.allclose(rec.normal, [0.0, 0.6, 0.8])
    back = PlaneRecord.from_dict(json.loads(json.dumps(rec.to_dict())))
    assert back.to_dict() == rec.to_dict()
    assert (back.splits, back.into, back.source, back.edge) == ("B2", ("B2", "B7"), "refinement", (4, 1))


def test_a_user_record_keeps_the_part_it_splits_through_json():
    """A plane the user adds names the part it splits before it is applied (no `into` yet):
    the FreeCAD CuttingPlane keeps its record as JSON, so that name must survive it."""
    rec = PlaneRecord([8.5, -0.8, -13.8], [0.0, 0.0, 1.0], "A", "user", "A5", into_part=[0.0, 1.0, 0.0])
    back = PlaneRecord.from_dict(json.loads(json.dumps(rec.to_dict())))
    assert (back.splits, back.into, back.source) == ("A5", None, "user")
    assert back.to_dict() == rec.to_dict()
    theta = PlaneRecord([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], "B")  # not applied yet: found from its edge
    assert theta.to_dict()["splits"] is None and PlaneRecord.from_dict(theta.to_dict()).splits is None


@pytest.mark.parametrize("kwargs", [{"normal": [0.0, 0.0, 0.0]}, {"origin": [np.nan, 0.0, 0.0]}, {"side": "C"},
                                    {"source": "guess"}])
def test_a_record_that_is_no_plane_is_refused(kwargs):
    args = {"origin": [0.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "side": "A"} | kwargs
    with pytest.raises(InputError):
        PlaneRecord(**args)


def _owners(halves, merges) -> dict:
    """The part each of `halves` ends in, through the merges made."""
    owner = {h: h for h in halves}
    for m in merges:
        owner = {h: m.into if o == m.taken else o for h, o in owner.items()}
    return owner


@pytest.mark.slow
def test_merging_never_undoes_a_users_plane(designed):
    # the automatic design's parts, merged as far as they go, with its largest part cut in two
    # across its length: the halves' union is that part, which comes off, so they merge back,
    # unless the cut is a user's plane, whose face stays a parting face
    from moldtools.core.steps.s10_refine import cut_part
    from moldtools.core.steps.s13_disassembly import RemovalPlanner
    from moldtools.core.steps.s13_merge import merge_parts

    case, first = designed
    assert first.merge.merges and first.merge.parts_after == len(first.parts) < first.merge.parts_before
    pulls = first.steps["pulls"]
    parts = {p.name: p.mesh for p in pulls.parts}
    name = max((n for n in parts if "_rim" not in n), key=lambda n: parts[n].volume())
    mesh = parts[name]
    long_axis = np.linalg.svd(mesh.vertices - mesh.vertices.mean(axis=0), full_matrices=False)[2][0]
    user = PlaneRecord(mesh.vertices.mean(axis=0), long_axis, name[0], "user", name)
    halves, _, applied, _ = cut_part(name, mesh, user, set(parts), first.params)
    planner = RemovalPlanner(pulls.plans["cavity"], first.steps["body"].plate_gross, first.frame, first.tree,
                             pulls.lumen_distance, first.params, pulls.assessments, pulls.plans)
    cut = {n: m for n, m in parts.items() if n != name} | halves
    found = {n: planner.assess(n, m) for n, m in cut.items()}
    args = (cut, {n: a.pull for n, a in found.items()}, {n: a.demold for n, a in found.items() if a.demold})
    anyone = merge_parts(*args, planner, [], first.params)
    owner = _owners(applied.into, anyone.report.merges)
    assert owner[applied.into[0]] == owner[applied.into[1]], anyone.report.merges  # merged back
    kept = merge_parts(*args, planner, [applied], first.params)
    owner = _owners(applied.into, kept.report.merges)
    assert owner[applied.into[0]] != owner[applied.into[1]], kept.report.merges
    assert set(owner.values()) <= set(kept.parts)


@pytest.mark.slow
def test_a_plane_added_on_a_merged_part_splits_that_part_as_shown(designed):
    """A plane the user adds on the mold as shown (`after_merging`), across a part merged
    from pieces as cut, splits every one of them: two parts, one on each side of it, whose
    union is that part. The other parts stay as they were; both halves come off."""
    case, first = designed
    pulls = first.steps["pulls"]
    shown = {p.name: p.mesh for p in pulls.parts}
    owner = _owners(list(pulls.unmerged), first.merge.merges)
    name = max((n for n in shown if "_rim" not in n and list(owner.values()).count(n) >= 3),
               key=lambda n: shown[n].volume())
    mesh = shown[name]
    origin = mesh.vertices.mean(axis=0)
    normal = np.linalg.svd(mesh.vertices - origin, full_matrices=False)[2][0]
    members = [n for n, o in owner.items() if o == name]
    crossed = [n for n in members if np.ptp(np.sign((pulls.unmerged[n].vertices - origin) @ normal).round()) == 2]
    assert len(crossed) >= 2  # the plane runs across more than the piece it would split as cut
    rec = PlaneRecord(origin, normal, name[0], "user", name, after_merging=True)
    edited = run_design(case, planes=list(first.cutting_planes) + [rec], previous=first,
                        merges=first.merge.pairs())
    applied = edited.cutting_planes[-1]
    assert applied.splits == name and applied.note is None and applied.after_merging
    after = {p.name: p.mesh for p in edited.steps["pulls"].parts}
    assert set(after) == set(shown) | set(applied.into) and not set(applied.into) - {name} & set(pulls.unmerged)
    plus, minus = (after[n] for n in applied.into)
    assert plus.volume() + minus.volume() == pytest.approx(mesh.volume(), rel=1e-6)
    assert ((plus.vertices - origin) @ normal).min() > -1e-6 and ((minus.vertices - origin) @ normal).max() < 1e-6
    assert all(_same(after[n], shown[n]) for n in shown if n != name)
    for n in applied.into:
        demold = edited.steps["pulls"].demolds.get(n)
        assert demold is not None and demold.passed
    assert PlaneRecord.from_dict(json.loads(json.dumps(applied.to_dict()))).after_merging
