"""The core (paper 3.4): complete lumen and plate as one watertight solid holding the whole
lumen, seated in the body's plate recess; what it must not do: leave lumen out, intrude into
the mold, or be too thin to handle unwarned."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from test_tbt_shapes import lidc_case, synthetic_case

from moldtools.core.errors import GeometryError
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.steps.s04_main_body import build_main_body
from moldtools.core.steps.s11_checks import check_core
from moldtools.core.steps.s12_core import CoreParams, build_core


def _core(kind: str, params: CoreParams = CoreParams()):
    airway, frame, tbt = synthetic_case(kind)
    body = build_main_body(tbt, frame)
    return airway, frame, tbt, body, build_core(tbt, body, airway.tree, params)


@pytest.mark.parametrize("kind", ["square", "oblique"])
def test_the_core_is_one_solid_holding_the_whole_lumen(kind):
    airway, frame, tbt, body, core = _core(kind)
    assert core.core.is_watertight() and len(core.core.to_manifold().decompose()) == 1
    lumen, plate, complete = (m.to_manifold() for m in (tbt.lumen, body.plate_gross, tbt.complete_lumen))
    assert (lumen - core.solid).volume() <= 1e-6 * lumen.volume() and core.lumen_outside_mm3 == pytest.approx(0, abs=1e-3)
    # it is the complete lumen and the plate, nothing more
    assert core.volume_mm3 == pytest.approx((complete + plate).volume(), rel=1e-9)
    assert core.volume_mm3 > plate.volume() + 0.9 * lumen.volume()
    # the plate is seated in the recess: the mold (body) shares no volume with the core
    assert check_core(core.solid, {"body": body.body}).passed
    # the narrowest branch is the airway's own least radius, doubled
    radius = min(b.radius_mm for b in airway.tree.branches)
    assert core.narrowest_diameter_mm == pytest.approx(2 * radius) and not core.warnings


def test_a_thin_core_is_warned_about():
    *_, core = _core("square", CoreParams(min_branch_diameter_mm=50.0))
    assert len(core.warnings) == 1 and f"branch {core.narrowest_branch}" in core.warnings[0]


def test_a_core_that_would_intrude_into_the_mold_fails_the_check():
    _, frame, tbt, body, core = _core("square")
    # a mold part filling the top 1 mm of the plate's recess (the plate's shape moved 4 mm up,
    # within the box): the mold would not close over the core
    box = TriMesh.from_manifold(body.box.to_manifold() ^ body.plate_gross.to_manifold().translate(
        tuple(float(v) for v in frame.axis(2) * 4.0)))
    check = check_core(core.solid, {"lid": box})
    assert not check.passed and check.overlaps["lid"] > 1.0


def test_a_loft_that_misses_the_plate_is_refused():
    airway, frame, tbt, body, _ = _core("square")
    shifted = body.plate_gross.to_manifold().translate(tuple(float(v) for v in frame.axis(2) * 20.0))
    far = replace(body, plate_gross=TriMesh.from_manifold(shifted), solids={**body.solids, "plate_gross": shifted})
    with pytest.raises(GeometryError, match="pieces"):
        build_core(tbt, far, airway.tree)


@pytest.mark.shared_data
def test_lidc_child_size_core():
    lumen, tree, frame, tbt = lidc_case()
    body = build_main_body(tbt, frame)
    core = build_core(tbt, body, tree)
    assert core.core.is_watertight() and len(core.core.to_manifold().decompose()) == 1
    assert core.lumen_outside_mm3 <= 1e-6 * tbt.lumen.volume()
    assert check_core(core.solid, {"body": body.body}).passed
    assert np.isfinite(core.narrowest_diameter_mm) and core.narrowest_diameter_mm > 0
