"""Registration pins (paper 3.3.2): a pin on Q in a through hole of P along P's pull, a wall
away from the cavity; P slides off it along its pull and is held by it sideways; pairs with no
room are reported with why. Measured on the solids: volumes with manifold3d booleans.

A block pair (fast) and the sample's real design (seed 0, 50k triangles: slow)."""

from __future__ import annotations

import manifold3d as m3d
import numpy as np
import pytest

from moldtools.core.geometry.distance import MeshDistance, across_frame
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.printable import as_written
from moldtools.core.geometry.solids import cylinder
from moldtools.core.steps.s11_checks import check_demold
from moldtools.core.steps.s13_assembly import AssemblyParams, apart_travel, solid_box
from moldtools.core.steps.s15_pins import PinParams, pin_mold

PARAMS = PinParams()
Z, X = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])


def _box(lo, hi) -> m3d.Manifold:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return m3d.Manifold.cube(tuple(hi - lo)).translate(tuple(lo))


def _blocks():
    """Q (below) and P (on it, off first along +z) around a cavity through their face; S beside
    both, off first along +z (it slides along their side faces); T, a 2 mm cube on P's side."""
    cavity = _box((15, 15, 5), (25, 25, 15))
    solids = {"P": _box((0, 0, 10), (40, 40, 20)) - cavity, "Q": _box((0, 0, 0), (40, 40, 10)) - cavity,
              "S": _box((40, 0, 0), (60, 40, 20)), "T": _box((-2, 0, 14), (0, 2, 16))}
    parts = {n: TriMesh.from_manifold(s) for n, s in solids.items()}
    pulls = {"P": Z, "Q": -Z, "S": Z, "T": -X}
    return parts, pulls, ["T", "S", "P", "Q"], MeshDistance(TriMesh.from_manifold(cavity))


@pytest.fixture(scope="module")
def blocks():
    parts, pulls, order, cavity = _blocks()
    return parts, pulls, order, cavity, pin_mold(parts, pulls, order, cavity, PARAMS, AssemblyParams(), {})


def _pairs(report) -> dict:
    return {tuple(p.parts): p for p in report.pairs}


def test_pins_register_the_block_pair_and_name_why_the_others_have_none(blocks):
    parts, pulls, _, _, pinned = blocks
    pairs = _pairs(pinned.report)
    # P-Q (a 40 x 40 mm face less the cavity), S-P and S-Q (side faces), T-P (4 mm2)
    assert set(pairs) == {("P", "Q"), ("S", "P"), ("S", "Q"), ("T", "P")}
    pq = pairs[("P", "Q")]
    assert pq.hole_in == "P" and pq.pin_on == "Q" and len(pq.pins) == PARAMS.pins_per_pair and not pq.why
    for pin in pq.pins:
        assert np.allclose(pin.axis, pulls["P"], atol=1e-6)
    a, b = (p.point for p in pq.pins)
    assert np.linalg.norm(a - b) > 20.0  # far apart on the face
    assert pairs[("S", "P")].why == pairs[("S", "Q")].why == "tilt"  # S slides along them
    assert pairs[("T", "P")].why == "edge"  # too small for a pin with its wall
    assert all(p.reason for p in pinned.report.unregistered)
    assert pinned.report.summary().startswith("pins: 1 pairs registered (2 pins), 3 not (2 slides along the face, ")
    # one warning for the three, naming each pair and its reason
    (warning,) = pinned.report.warnings
    assert warning.startswith("pins: 3 of 4 pairs of parts sharing a parting face are not registered")
    assert all(f"{a}-{b} (" in warning for a, b in (("S", "P"), ("S", "Q"), ("T", "P")))
    assert "T-P (face too small)" in warning
    # only P and Q changed; the others are the same objects
    assert {n for n in parts if pinned.parts[n] is not parts[n]} == {"P", "Q"}


def _check_pinned_pair(before: dict[str, TriMesh], after: dict[str, TriMesh], pair, pulls, cavity: m3d.Manifold,
                       params: PinParams) -> None:
    """What every pinned pair must show, measured on the solids."""
    p0 = before[pair.hole_in].to_manifold()
    p1, q1 = after[pair.hole_in].to_manifold(), after[pair.pin_on].to_manifold()
    d = np.asarray(pulls[pair.hole_in], float)
    for mesh in (after[pair.hole_in], after[pair.pin_on]):
        assert mesh.is_watertight() and as_written(mesh).is_watertight()
        assert len(mesh.to_manifold().decompose()) == 1
    u = across_frame(d)[0]
    for pin in pair.pins:
        assert np.allclose(pin.axis, d, atol=1e-6)
        peg, hole = pin.solid(), pin.hole()
        assert (peg - q1).volume() < 1e-6 and (peg ^ p1).volume() < 1e-9  # the pin is Q's, clear of P
        assert (peg ^ p0).volume() > 0.5 * np.pi * pin.radius_mm**2 * params.pin_length_mm  # it stands in P's place
        assert (hole ^ p0).volume() > 0.0 and (hole ^ p1).volume() < 1e-9  # the hole is cut from P
        # through: nothing of P along the axis, and both ends open (outside P as it was)
        line = cylinder(pin.point + pin.hole_from_mm * d, d, pin.hole_to_mm - pin.hole_from_mm, 0.05, 16)
        assert (line ^ p0).volume() > 0.0 and (line ^ p1).volume() < 1e-12
        for t in (pin.hole_from_mm, pin.hole_to_mm):
            end = _box(pin.point + t * d - 0.02, pin.point + t * d + 0.02)
            assert (end ^ p0).volume() < 1e-12
        # the wall to the cavity (up to the assembly's 0.1 mm layer tolerance of the hole's wall)
        assert peg.min_gap(cavity, 5.0) >= params.pin_wall_mm
        assert (hole ^ p0).min_gap(cavity, 5.0) >= params.pin_wall_mm - 0.1
        # P moved along its pull over its whole travel never meets the pin ...
        lo, hi = solid_box(p1)
        travel = apart_travel(lo, hi, d, [solid_box(peg)])
        for t in np.linspace(0.0, travel, 25):
            assert (p1.translate(tuple(t * d)) ^ peg).volume() < 1e-3
        # ... and moved 0.3 mm sideways (3 x the allowance) it does: the pin registers it
        for angle in np.linspace(0.0, 2 * np.pi, 8, endpoint=False):
            side = 0.3 * (np.cos(angle) * u + np.sin(angle) * np.cross(d, u))
            assert (p1.translate(tuple(side)) ^ peg).volume() > 1e-3


def test_block_pins_stand_on_q_in_through_holes_of_p_that_slide_off_and_register(blocks):
    parts, pulls, _, cavity, pinned = blocks
    pair = _pairs(pinned.report)[("P", "Q")]
    _check_pinned_pair(parts, pinned.parts, pair, pulls, cavity.mesh.to_manifold(), PARAMS)
    # the hole goes through P (10 mm along +z), the pin reaches pin_length_mm into it
    for pin in pair.pins:
        assert pin.hole_to_mm > 10.0 and pin.tip_mm == pytest.approx(PARAMS.pin_length_mm)
    # the moves checked: P's, past its pins, with no shared volume
    moves = [m for m in pinned.report.moves if m.part == "P"]
    assert len(moves) == 2 and all(m.passed and m.overlap_mm3 < 1e-6 for m in moves)
    # the clearances are what the parts no longer fill: hole less pin
    lost = sum(m.volume() for m in parts.values()) - sum(m.volume() for m in pinned.parts.values())
    assert lost == pytest.approx(sum(c.volume() for c in pinned.clearances), rel=1e-6) and lost > 0


def test_a_pair_whose_parts_did_not_change_keeps_its_pins(blocks):
    parts, pulls, order, cavity, _ = blocks
    memo: dict = {}
    first = pin_mold(parts, pulls, order, cavity, PARAMS, AssemblyParams(), memo)
    again = pin_mold(dict(parts), pulls, order, cavity, PARAMS, AssemblyParams(), memo)
    assert all(again.parts[n] is first.parts[n] for n in parts)
    assert [p.pins for p in again.report.pairs] == [p.pins for p in first.report.pairs]


def test_no_pins_asked_leaves_the_parts_alone(blocks):
    parts, pulls, order, cavity, _ = blocks
    none = pin_mold(parts, pulls, order, cavity, PinParams(pins_per_pair=0), AssemblyParams(), {})
    assert all(none.parts[n] is parts[n] for n in parts) and not none.report.registered
    assert {p.why for p in none.report.pairs} == {"none"}


@pytest.fixture(scope="module")
def sample(sample_50k_design):
    case, result = sample_50k_design
    return case, result.steps


@pytest.mark.slow
def test_sample_pins_fit_slide_off_and_keep_the_checks(sample):
    _, steps = sample
    params = steps["params"]
    assembly, pins = steps["assembly"], steps["pins"]
    before = {p.name: p.mesh for p in assembly.parts}
    after = {p.name: p.mesh for p in pins.parts}
    pulls = {p.name: p.pull.direction for p in assembly.parts}
    order = assembly.report.order
    report = pins.report
    assert report.registered and all(p.reason for p in report.unregistered)
    rank = {n: i for i, n in enumerate(order + sorted(set(before) - set(order)))}
    cavity = steps["bolts"].pulls.tbt.gross.to_manifold()
    for pair in report.pairs:
        assert rank[pair.hole_in] < rank[pair.pin_on]  # the part with the hole comes off first
        assert pair.locked == (pair.hole_in not in order or pair.pin_on not in order)
    for pair in report.registered:
        _check_pinned_pair(before, after, pair, pulls, cavity, params.pins)
    # every move past a pin is clear, and the checks pass as they did without the pins
    assert report.moves and all(m.passed for m in report.moves)
    checks = steps["checks"]
    assert checks.volumes.passed and checks.volumes.rel_error <= 1e-4
    assert not [f for f in checks.failures if f.startswith("pins:")]
    changed = [n for n in before if after[n] is not before[n]]
    assert changed
    lumen = steps["bolts"].pulls.lumen_distance
    for name in changed:
        if pulls[name] is None:
            continue
        was = check_demold(name, before[name], pulls[name], lumen, params.checks, params.wall)
        now = next(c for c in checks.demolding if c.part == name)
        assert now.passed == was.passed and now.min_clearance_mm >= was.min_clearance_mm - 1e-6
        assert next(w for w in checks.walls if w.part == name).passed
