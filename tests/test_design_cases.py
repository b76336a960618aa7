"""The issue's hard cases designed end to end (slow): sample seed 2 (its segmental crotches made
the centerline-edge cuts fail before the refinement through the failure point) and LIDC0066
gen0-4 scaled to child size (x0.6: out-of-plane branches whose projections cross, 34
critical edges). Every part must come off the cast, and the parts must fill the body. Seed 2
passes every check with the default parameters: the parts also come off each other in an
order. LIDC is designed with its searches bounded (CI's time), and the assembly's failures are
the only ones allowed; with the defaults it passes every check too (measured at 4f4ad28 in
358 s: the cross-side merge frees its last locked pair), too long to run here beside the rest."""

from __future__ import annotations

import pytest

from conftest import LIDC
from moldtools.core.case import load_case
from moldtools.core.design import DesignParams, run_design
from moldtools.core.sample import SampleParams, write_sample


def _case(name: str, tmp_path):
    if name == "sample seed 2":
        files = write_sample(tmp_path, SampleParams(seed=2))
        return load_case(files["lumen.stl"], files["centerline.csv"])
    return load_case(LIDC / "LIDC0066_airway_gen0-4_mm.stl", LIDC / "LIDC0066_centerline_mm.csv", scale=0.6)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sample seed 2", pytest.param("LIDC0066 x0.6", marks=pytest.mark.shared_data)])
def test_every_part_comes_off_and_the_parts_fill_the_body(name, tmp_path):
    # seed 2: 3 parts hold each other (no removal order) until the assembly's cuts (on by
    # default) free them, and neighbours are then merged (on by default); LIDC: its searches
    # bounded to keep the CI's time: 12 cuts (each cut tried costs a removal plan of its 30-40
    # parts) and no merging (74 pairs tried at the defaults, a removal plan each that comes off)
    params = DesignParams() if name == "sample seed 2" else DesignParams(max_unlock_cuts=12, merge_parts=False)
    result = run_design(_case(name, tmp_path), params)
    checks = result.checks
    assert set(checks.failures) <= set(checks.assembly.failures), checks.failures
    if name == "sample seed 2":
        assert checks.passed and result.assembly.locked == [], checks.failures
        assert any(r.source == "assembly" for r in result.cutting_planes)
        assert result.merge.parts_after < result.merge.parts_before
        assert sorted(result.assembly.order) == sorted(p.name for p in result.parts)
    # cast with the trachea up: air trapped before the vents, none after
    assert result.vents.before.trapped_mm3 > 0.0 and result.vents.after.trapped_mm3 == 0.0
    assert checks.volumes.rel_error <= 1e-4
    assert min(w.min_distance_mm for w in checks.walls) >= 2.0 - 0.05
    assert {d.part for d in checks.demolding} == {p.name for p in result.parts}
    assert min(d.min_clearance_mm for d in checks.demolding) >= 0.8 - 0.05
    extra = [r for r in result.cutting_planes if r.source == "refinement"]
    assert len(extra) <= DesignParams().max_extra_cuts
    assert len([r for r in result.cutting_planes if r.source == "assembly"]) <= params.max_unlock_cuts
    extra += [r for r in result.cutting_planes if r.source == "assembly"]
    for part in result.parts:
        assert part.mesh.is_watertight() and len(part.mesh.to_manifold().decompose()) == 1, part.name
        assert part.pull.direction is not None, part.name
    # extra cuts leave no crumbs
    made = {c for r in extra for c in r.into}
    assert all(p.mesh.volume() >= DesignParams().min_extra_part_mm3 for p in result.parts if p.name in made)
