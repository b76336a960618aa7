"""The issue's hard case designed end to end (slow): sample seed 2 (its segmental crotches made
the centerline-edge cuts fail before the refinement through the failure point) passes every
check with the default parameters: every part comes off the cast, the parts fill the body and
come off each other in an order. LIDC0066 gen0-4 made child-sized (x0.6) is designed through
FreeCAD's document objects, in `test_freecad_lidc.py`."""

from __future__ import annotations

import pytest

from moldtools.core.case import load_case
from moldtools.core.design import DesignParams, run_design
from moldtools.core.sample import SampleParams, write_sample


@pytest.mark.slow
def test_seed_2_comes_apart_and_the_parts_fill_the_body(tmp_path):
    # 3 parts hold each other (no removal order) until the assembly's cuts (on by default) free
    # them, and neighbours are then merged (on by default)
    files = write_sample(tmp_path, SampleParams(seed=2))
    params = DesignParams()
    result = run_design(load_case(files["lumen.stl"], files["centerline.csv"]), params)
    checks = result.checks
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


@pytest.mark.slow
def test_seed_9_comes_apart_and_the_records_replay(tmp_path):
    """Sample seed 9 at 100k triangles (a seed no other test uses): two parts on either side of
    the cutting mesh held each other along their shared face, which no cut of either one alone
    moved (the design ended with A10 and B10 locked and exited 3). The assembly's cuts free them
    and the mold comes apart; the design replays from its records to the same parts. Which cuts
    depends on the machine: where this test was written their union was cut (a record that joins
    B10 to the A10 it splits); on an AMD EPYC, with the same code and lock, cuts of one part
    each free them."""
    files = write_sample(tmp_path, SampleParams(seed=9, target_triangles=100_000))
    case = load_case(files["lumen.stl"], files["centerline.csv"])
    result = run_design(case, DesignParams())
    assert result.checks.passed and result.assembly.locked == [], result.checks.failures
    assembly = [r for r in result.cutting_planes if r.source == "assembly"]
    assert assembly and all(r.into is not None for r in assembly)
    assert sorted(result.assembly.order) == sorted(p.name for p in result.parts)
    again = run_design(case, DesignParams(), planes=result.cutting_planes)
    assert sorted(p.name for p in again.parts) == sorted(p.name for p in result.parts)
    volumes = {p.name: p.mesh.volume() for p in result.parts}
    for p in again.parts:
        assert p.mesh.volume() == pytest.approx(volumes[p.name], rel=1e-6), p.name
    assert again.checks.passed
