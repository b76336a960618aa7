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
from moldtools.core.steps.s12_plate_features import drill_parts


def _core(kind: str, params: CoreParams = CoreParams()):
    airway, frame, tbt = synthetic_case(kind)
    body = build_main_body(tbt, frame)
    return airway, frame, tbt, body, build_core(tbt, body, airway.tree, frame, params)


@pytest.mark.parametrize("kind", ["square", "oblique"])
def test_the_core_is_one_solid_holding_the_whole_lumen(kind):
    airway, frame, tbt, body, core = _core(kind)
    assert core.core.is_watertight() and len(core.core.to_manifold().decompose()) == 1
    lumen, plate, complete = (m.to_manifold() for m in (tbt.lumen, body.plate_gross, tbt.complete_lumen))
    assert (lumen - core.solid).volume() <= 1e-6 * lumen.volume() and core.lumen_outside_mm3 == pytest.approx(0, abs=1e-3)
    # it is the complete lumen and the plate less the basin and the bolts' holes, nothing more
    f = core.features
    assert core.volume_mm3 == pytest.approx(((complete + plate) - f.basin - f.plate_holes).volume(), rel=1e-9)
    assert core.volume_mm3 > (plate - f.basin - f.plate_holes).volume() + 0.9 * lumen.volume()
    # the plate is seated in the recess: the mold (body) shares no volume with the core
    assert check_core(core.solid, {"body": body.body}).passed
    # the narrowest branch is the airway's own least radius, doubled
    radius = min(b.radius_mm for b in airway.tree.branches)
    assert core.narrowest_diameter_mm == pytest.approx(2 * radius)
    # the plate is 43 x 30 mm over a 30 mm disk: its two corners beside the disk take no bolt
    assert len(core.features.bolts) == 2 and len(core.warnings) == 2
    assert all("no bolt at the corner" in w for w in core.warnings)


def test_a_thin_core_is_warned_about():
    *_, core = _core("square", CoreParams(min_branch_diameter_mm=50.0))
    assert sum(f"branch {core.narrowest_branch}" in w for w in core.warnings) == 1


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
        build_core(tbt, far, airway.tree, frame)


@pytest.mark.shared_data
def test_lidc_child_size_core():
    lumen, tree, frame, tbt = lidc_case()
    body = build_main_body(tbt, frame)
    core = build_core(tbt, body, tree, frame)
    assert core.core.is_watertight() and len(core.core.to_manifold().decompose()) == 1
    assert core.lumen_outside_mm3 <= 1e-6 * tbt.lumen.volume()
    assert check_core(core.solid, {"body": body.body}).passed
    assert np.isfinite(core.narrowest_diameter_mm) and core.narrowest_diameter_mm > 0


def test_the_basin_opens_onto_the_cast_only_and_the_bridge_holds_the_lumen():
    airway, frame, tbt, body, core = _core("square")
    f = core.features
    complete, part = tbt.complete_lumen.to_manifold(), tbt.part.to_manifold()
    assert (f.basin ^ complete).volume() == 0.0  # never over the lumen
    assert (f.basin ^ body.body.to_manifold()).volume() == 0.0  # nor over the mold
    # its whole footprint lies over silicone: the cutter's bottom 0.5 mm, under the plate, is cast
    assert (f.basin ^ part).volume() == pytest.approx(0.5 * f.basin_area_mm2, rel=0.02)
    r_in, r_out = f.basin_radii_mm
    ring = np.pi * (r_out ** 2 - r_in ** 2)
    assert 0.7 * ring < f.basin_area_mm2 < ring  # a C: the ring less the bridge
    # the plate's centre, carrying the lumen, hangs on the bridge: one solid
    assert len(core.solid.decompose()) == 1
    # and without the bridge (the whole ring cut) the centre would fall out: the core in two
    import manifold3d as m3d

    top = frame.to_local(tbt.top_point)
    ring = (m3d.Manifold.cylinder(20.0, r_out, r_out, 256)
            - m3d.Manifold.cylinder(22.0, r_in, r_in, 256).translate((0.0, 0.0, -1.0)))
    ring = ring.translate((float(top[0]), float(top[1]), float(top[2]) - 1.0)).transform(frame.local_to_world()[:3, :])
    assert len((core.solid - ring).decompose()) == 2


def test_bolts_go_through_the_plate_into_the_mold():
    _, frame, tbt, body, core = _core("square")
    f = core.features
    plate = body.plate_gross.to_manifold()
    hole = np.pi * (CoreParams().bolt_clearance_mm / 2) ** 2 * 5.0  # through the 5 mm plate
    assert len(f.bolts) == 2 and (plate ^ f.plate_holes).volume() == pytest.approx(2 * hole, rel=0.01)
    drilled, bolts = drill_parts({"body": body.body}, f)
    tap = sum(np.pi * (CoreParams().bolt_tap_mm / 2) ** 2 * b.depth_mm for b in bolts)
    assert body.body.volume() - drilled["body"].volume() == pytest.approx(tap, rel=0.01)
    assert all(b.parts == ["body"] for b in bolts) and drilled["body"].is_watertight()
    # every tapped hole keeps a wall from the cavity
    gross = tbt.gross.to_manifold()
    for t in f.tap_holes:
        assert (t ^ gross).volume() == 0.0


def test_nonsense_bolts_are_refused():
    from moldtools.core.errors import InputError

    with pytest.raises(InputError, match="bolt_tap_mm"):
        CoreParams(bolt_tap_mm=5.0).validate()
    with pytest.raises(InputError, match="bolt"):
        _core("square", CoreParams(bolt_edge_mm=500.0))
    with pytest.raises(InputError, match="bolt_edge_mm"):
        _core("square", CoreParams(bolt_edge_mm=3.0))  # a hole 0.75 mm from the plate's edge
