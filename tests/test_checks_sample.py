"""Parts, pull directions and self-checks on the built-in sample's real design (slow)."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def design(sample_50k_design):
    return sample_50k_design[1]


@pytest.mark.slow
def test_sample_parts_are_single_solids_with_pulls(design):
    assert len(design.parts) >= 2
    for part in design.parts:
        assert len(part.mesh.to_manifold().decompose()) == 1 and part.mesh.is_watertight()
        pull = part.pull
        assert pull.n_facets > 0  # every part holds some of the cavity
        if pull.feasible:
            assert abs(np.linalg.norm(pull.direction) - 1.0) < 1e-9 and pull.margin >= 0.0
        else:
            assert pull.direction is None and pull.margin < 0.0
            assert any(f.startswith(f"part {part.name} has no pull direction") for f in design.checks.failures)


@pytest.mark.slow
def test_sample_checks_volumes_walls_and_demolding(design):
    checks = design.checks
    vol = checks.volumes
    assert vol.passed and vol.rel_error <= 1e-4
    assert vol.overlap_mm3 <= 1e-4 * vol.envelope_mm3 and vol.gap_mm3 <= 1e-4 * vol.envelope_mm3
    assert vol.parts_mm3 == pytest.approx(sum(p.mesh.volume() for p in design.parts), rel=1e-9)
    assert len(checks.walls) == len(design.parts)
    for w in checks.walls:
        assert w.passed and w.min_distance_mm >= 1.95
        if not w.part.endswith("_rim"):  # the rims meet only the disk, 10 mm out from the lumen
            assert w.min_distance_mm <= 2.05  # the cavity is the 2 mm offset
    with_pull = [p.name for p in design.parts if p.pull.direction is not None]
    assert [c.part for c in checks.demolding] == with_pull
    for c in checks.demolding:
        assert c.min_clearance_mm <= 2.05 or c.part.endswith("_rim")  # the part starts at the wall
        if not c.passed:
            assert c.min_clearance_mm < 0.75 and c.message in checks.failures and len(c.location) == 3
    assert checks.passed == (not checks.failures)
    report = checks.to_dict()
    assert set(report) >= {"passed", "failures", "volumes", "walls", "demolding", "timings_s"}


@pytest.mark.slow
def test_every_outer_edge_of_the_mold_is_chamfered(design):
    """Each of the box's twelve edges is cut at 45 deg by the chamfer (0.5 mm on each face)
    on the parts that reach it: no part has material beyond a chamfer plane, and the parts'
    faces cover every chamfer strip."""
    frame, body, c = design.frame, design.body, design.params.body.chamfer_mm
    assert c == 0.5
    lo, hi = body.local_min, body.local_max
    covered = dict.fromkeys(range(12), 0.0)
    for part in design.parts:
        tri = frame.to_local(part.mesh.vertices)[part.mesh.faces]
        centroid, area = tri.mean(axis=1), part.mesh.face_areas()
        edge = 0
        for i, j in ((0, 1), (0, 2), (1, 2)):
            for a in (lo[i], hi[i]):
                for b in (lo[j], hi[j]):
                    # depth past the faces i = a and j = b, inward: the chamfer plane is depth sum = c
                    di = np.abs(tri[..., i] - a)
                    dj = np.abs(tri[..., j] - b)
                    assert (di + dj).min() >= c - 1e-6, (part.name, edge)
                    on = np.abs(np.abs(centroid[:, i] - a) + np.abs(centroid[:, j] - b) - c) < 1e-6
                    covered[edge] += float(area[on].sum())
                    edge += 1
    # each strip is c * sqrt(2) wide along the whole edge (less the corners and the pocket's opening)
    lengths = [hi[k] - lo[k] for k in (2, 2, 2, 2, 1, 1, 1, 1, 0, 0, 0, 0)]
    for edge, area in covered.items():
        assert area > 0.5 * c * np.sqrt(2) * lengths[edge], (edge, area)


@pytest.mark.slow
def test_vented_and_drilled_parts_keep_their_lumen_moves_for_the_plan_and_are_checked_again(design):
    """A vent or a bolt hole only takes material away, so a part's move that cleared the lumen
    before still does: the assembly's plan starts from it (without it, it looked for new pulls
    among the neighbours, and sample seed 6 at 100k came out with four parts locked); the checks
    then move the final part itself."""
    steps = design.steps
    changed = steps["bolts"].changed
    assert changed and changed >= steps["vents"].changed  # the sample has vents and bolts
    before = steps["pulls"].demolds
    for name in changed:
        if name in before:
            assert steps["bolts"].pulls.demolds[name] is before[name]  # kept for the plan
        assert name not in steps["assembly"].demolds  # not handed on as the final part's
    final = {p.name: p for p in design.parts}
    checked = {c.part: c for c in design.checks.demolding}
    for name in changed:
        move = checked[name]
        assert move.passed and move is not before.get(name)
        assert np.allclose(move.direction, final[name].pull.direction, atol=1e-3)
    assert design.assembly.locked == []
