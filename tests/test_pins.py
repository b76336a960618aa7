"""Registration pins (paper 3.3.2): a pin on Q in a through hole of P along P's pull, a wall
away from the cavity; P slides off it along its pull and is held by it sideways. Where P slides
along the face, a key on P in a groove of Q along the pull, run out at the mold's outside. Pairs
with no room are reported with why. Measured on the solids: volumes with manifold3d booleans.

A block pair (fast) and the sample's real design (seed 0, 50k triangles: slow)."""

from __future__ import annotations

from dataclasses import replace

import manifold3d as m3d
import numpy as np
import pytest

from moldtools.core.geometry.distance import MeshDistance, across_frame
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.printable import as_written
from moldtools.core.geometry.solids import cylinder
from moldtools.core.steps.s11_checks import check_demold
from moldtools.core.steps.s13_assembly import AssemblyParams, apart_travel, solid_box
from moldtools.core.steps.s15_pins import PinParams, pin_mold, sweep_past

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
    assert pq.first == "P" and pq.then == "Q" and len(pq.pins) == PARAMS.pins_per_pair and not pq.why
    assert not pq.keys
    for pin in pq.pins:
        assert np.allclose(pin.axis, pulls["P"], atol=1e-6)
    a, b = (p.point for p in pq.pins)
    assert np.linalg.norm(a - b) > 20.0  # far apart on the face
    # S slides up along P's side: keys on S, in grooves of P run out at the top
    sp = pairs[("S", "P")]
    assert not sp.pins and len(sp.keys) == PARAMS.pins_per_pair and not sp.why
    # along S-Q's face a key would run on into P, still in place when S comes off
    assert not pairs[("S", "Q")].registered and pairs[("S", "Q")].why == "wall"
    assert pairs[("T", "P")].why == "edge"  # too small for a pin with its wall
    assert all(p.reason for p in pinned.report.unregistered)
    assert pinned.report.summary() == ("pins: 2 pairs registered (2 pins, 2 keys), 2 not (1 face too small, "
                                       "1 no wall); held together in 2 groups, T by nothing")
    # P, Q and S are located together (S by its keys in P, P by its pins on Q); T by nothing
    assert pinned.report.groups == [["P", "Q", "S"], ["T"]] and pinned.report.unheld == ["T"]
    # a part the plate's bolts enter is held by the plate, and so with every other bolted part
    assert replace(pinned.report, bolted=["T"]).unheld == []
    assert replace(pinned.report, bolted=["T"]).groups == [["P", "Q", "S"], ["T"]]
    assert replace(pinned.report, bolted=["Q", "T"]).groups == [["P", "Q", "S", "T"]]
    # one warning for the two, naming each pair and its reason
    (warning,) = pinned.report.warnings
    assert warning.startswith("pins: 2 of 4 pairs of parts sharing a parting face are not registered")
    assert "T-P (face too small)" in warning and "S-Q (no wall)" in warning
    # only P, Q and S changed; T is the same object
    assert {n for n in parts if pinned.parts[n] is not parts[n]} == {"P", "Q", "S"}


def _check_pinned_pair(before: dict[str, TriMesh], after: dict[str, TriMesh], pair, pulls, cavity: m3d.Manifold,
                       params: PinParams) -> None:
    """What every pinned pair must show, measured on the solids."""
    p0 = before[pair.first].to_manifold()
    p1, q1 = after[pair.first].to_manifold(), after[pair.then].to_manifold()
    d = np.asarray(pulls[pair.first], float)
    for mesh in (after[pair.first], after[pair.then]):
        assert mesh.is_watertight() and as_written(mesh).is_watertight()
        assert len(mesh.to_manifold().decompose()) == 1
    u = across_frame(d)[0]
    for pin in pair.pins:
        assert np.allclose(pin.axis, d, atol=1e-6)
        peg, hole = pin.solid(), pin.hole()
        assert (peg - q1).volume() < 1e-6 and (peg ^ p1).volume() < 1e-9  # the pin is Q's, clear of P
        assert (peg ^ p0).volume() > 0.5 * np.pi * pin.radius_mm**2 * params.pin_length_mm  # it stands in P's place
        assert (hole ^ p0).volume() > 0.0 and (hole ^ p1).volume() < 1e-9  # the hole is cut from P
        # nothing of P along the axis; through: both ends open (outside P as it was); blind:
        # the bottom the allowance past the pin's tip, with the wall of P beyond it
        line = cylinder(pin.point + pin.hole_from_mm * d, d, pin.hole_to_mm - pin.hole_from_mm, 0.05, 16)
        assert (line ^ p0).volume() > 0.0 and (line ^ p1).volume() < 1e-12
        for t in (pin.hole_from_mm,) + (() if pin.blind else (pin.hole_to_mm,)):
            end = _box(pin.point + t * d - 0.02, pin.point + t * d + 0.02)
            assert (end ^ p0).volume() < 1e-12
        if pin.blind:
            assert pin.hole_to_mm == pytest.approx(pin.tip_mm + params.allowance_mm)
            beyond = cylinder(pin.point + pin.hole_to_mm * d, d, params.pin_wall_mm, pin.radius_mm, 16)
            assert (beyond - p1).volume() < 1e-6  # P's own, all of it
        # the wall to the cavity (up to the assembly's 0.1 mm layer tolerance of the hole's wall,
        # `interference_mm`: the sample's trimmed parts have a pin 1.45 mm from it)
        assert peg.min_gap(cavity, 5.0) >= params.pin_wall_mm - 0.1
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


def _check_keyed_pair(before: dict[str, TriMesh], after: dict[str, TriMesh], pair, pulls, cavity: m3d.Manifold,
                      params: PinParams) -> None:
    """What every pair held by keys must show, measured on the solids."""
    p0, q0 = before[pair.first].to_manifold(), before[pair.then].to_manifold()
    p1, q1 = after[pair.first].to_manifold(), after[pair.then].to_manifold()
    d = np.asarray(pulls[pair.first], float)
    for mesh in (after[pair.first], after[pair.then]):
        assert mesh.is_watertight() and as_written(mesh).is_watertight()
        assert len(mesh.to_manifold().decompose()) == 1
    assert (p1 ^ q1).volume() < 1e-3  # the key lies in its groove, not in Q
    for key in pair.keys:
        assert np.allclose(key.axis, d, atol=1e-6)
        peg, groove = key.solid(), key.hole()
        length = key.tip_mm - key.base_mm
        assert (peg - p1).volume() < 1e-6  # the key is P's ...
        assert (peg ^ q0).volume() > 0.3 * np.pi * key.radius_mm**2 * length  # ... standing in Q's place
        assert (groove ^ q0).volume() > 0.0 and (groove ^ q1).volume() < 1e-9  # the groove is cut from Q
        # it runs out of both parts along the pull: the mold's outside
        end = key.point + key.hole_to_mm * d
        assert (_box(end - 0.02, end + 0.02) ^ (p0 + q0)).volume() < 1e-12
        assert (groove ^ (p0 + q0)).min_gap(cavity, 5.0) >= params.pin_wall_mm - 0.1
        # P moved along its pull over its whole travel never meets Q ...
        lo, hi = solid_box(p1)
        travel = apart_travel(lo, hi, d, [solid_box(q1)])
        for t in np.linspace(0.0, travel, 25):
            assert (p1.translate(tuple(t * d)) ^ q1).volume() < 1e-3
        # ... and moved 0.3 mm (3 x the allowance) either way along the face across the key, it
        # does: the key registers it (along a flat face, P without its key slides freely)
        into_q = _centroid(peg ^ q0) - key.point
        into_q -= (into_q @ d) * d
        side = 0.3 * np.cross(d, into_q / np.linalg.norm(into_q))
        for s in (side, -side):
            assert (p1.translate(tuple(s)) ^ q1).volume() > 1e-3


def _centroid(solid: m3d.Manifold) -> np.ndarray:
    mesh = TriMesh.from_manifold(solid)
    a, b, c = (mesh.vertices[mesh.faces[:, k]] for k in range(3))
    v = np.einsum("ij,ij->i", a, np.cross(b, c))  # 6 x the signed volume of each tetrahedron with the origin
    return ((a + b + c) * v[:, None]).sum(axis=0) / (4.0 * v.sum())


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


def test_block_keys_on_s_slide_up_out_of_grooves_in_p_and_register(blocks):
    parts, pulls, _, cavity, pinned = blocks
    pair = _pairs(pinned.report)[("S", "P")]
    _check_keyed_pair(parts, pinned.parts, pair, pulls, cavity.mesh.to_manifold(), PARAMS)
    for key in pair.keys:
        assert key.point[0] == pytest.approx(40.0, abs=1e-6)  # on the face, half in each part
        assert key.tip_mm - key.base_mm == pytest.approx(2 * PARAMS.pin_length_mm)  # along the face: the longest
        assert (key.point + key.hole_to_mm * Z)[2] > 20.0  # the groove runs out at the top
    a, b = (k.point for k in pair.keys)
    assert np.linalg.norm(a - b) >= 2 * PARAMS.reach_mm
    # their moves: S's keys past P (out of the grooves) and Q (in place), no shared volume
    moves = [m for m in pinned.report.moves if m.past]
    assert {(m.part, m.past) for m in moves} == {("S", "P"), ("S", "Q")}
    assert all(m.passed and m.overlap_mm3 < 1e-6 for m in moves)
    # the clearances are what the parts no longer fill: hole less pin, groove less key
    lost = sum(m.volume() for m in parts.values()) - sum(m.volume() for m in pinned.parts.values())
    assert lost == pytest.approx(sum(c.volume() for c in pinned.clearances), rel=1e-6) and lost > 0


def test_a_key_that_would_run_into_a_part_in_place_is_not_made():
    """K slides up along L's side; M, on L and still in place when K comes off, stands over the
    line of every key: K's keys would run into it."""
    cavity = _box((5, 5, 5), (10, 10, 10))
    solids = {"K": _box((0, 0, 0), (30, 30, 30)) - cavity, "L": _box((30, 0, 0), (60, 30, 30)),
              "M": _box((30, 0, 30), (60, 30, 40))}
    parts = {n: TriMesh.from_manifold(s) for n, s in solids.items()}
    pulls = {"K": Z, "L": Z, "M": X}
    distance = MeshDistance(TriMesh.from_manifold(cavity))
    memo: dict = {}  # one memo throughout, as a plane edit keeps it: K and L never change
    free = pin_mold({n: parts[n] for n in ("K", "L")}, pulls, ["K", "L"], distance, PARAMS, AssemblyParams(), memo)
    assert len(_pairs(free.report)[("K", "L")].keys) == PARAMS.pins_per_pair
    held = pin_mold(parts, pulls, ["K", "M", "L"], distance, PARAMS, AssemblyParams(), memo)
    kl = _pairs(held.report)[("K", "L")]
    assert not kl.registered and kl.why == "blocked"
    assert "K-L (key blocked)" in held.report.warnings[0]
    assert held.parts["K"] is parts["K"]  # not the keys of the first call (L has M's: M slides along its top)
    assert len(_pairs(held.report)[("M", "L")].keys) == PARAMS.pins_per_pair
    # M removed first, the keys fit again
    after = pin_mold(parts, pulls, ["M", "K", "L"], distance, PARAMS, AssemblyParams(), memo)
    assert len(_pairs(after.report)[("K", "L")].keys) == PARAMS.pins_per_pair
    assert after.parts["K"].volume() > parts["K"].volume() and after.parts["L"].volume() < parts["L"].volume()


def test_where_a_part_crosses_the_pins_place_once_p_is_off_the_pins_leave_with_p():
    """P lies on Q and comes off first (+z); X, beside P on Q, then slides off along -x over
    Q's top, through where P was: a pin on Q in P's hole would stand in its way, so the pins
    stand on P instead, in holes of Q, and leave with it; the pins' moves (the check) find
    nothing. Without X the pins stand on Q in through holes of P, as the paper prefers."""
    cavity = _box((15, 15, 5), (25, 25, 15))
    solids = {"P": _box((0, 0, 10), (40, 40, 20)) - cavity, "Q": _box((0, 0, 0), (60, 40, 10)) - cavity,
              "X": _box((40, 0, 10), (60, 40, 20))}
    parts = {n: TriMesh.from_manifold(s) for n, s in solids.items()}
    pulls = {"P": Z, "X": -X, "Q": -Z}
    pinned = pin_mold(parts, pulls, ["P", "X", "Q"], MeshDistance(TriMesh.from_manifold(cavity)), PARAMS,
                      AssemblyParams(), {})
    pq = _pairs(pinned.report)[("P", "Q")]
    assert pq.on_first and len(pq.pins) == PARAMS.pins_per_pair and not pq.why
    for pin in pq.pins:  # sunk into P: left standing there, X would run into them; they leave with P
        assert (pin.point + pin.base_mm * pin.axis)[2] == pytest.approx(10.5)
        assert sweep_past(pin.solid(), -X, pinned.parts["X"].to_manifold(), AssemblyParams())[1] > 0.0
    assert not pinned.report.failures
    assert {m.past for m in pinned.report.moves if m.part == "P"} == {"Q", "X"}
    # without X the same face takes its pins on Q
    alone = pin_mold({n: parts[n] for n in ("P", "Q")}, pulls, ["P", "Q"],
                     MeshDistance(TriMesh.from_manifold(cavity)), PARAMS, AssemblyParams(), {})
    pair = _pairs(alone.report)[("P", "Q")]
    assert len(pair.pins) == PARAMS.pins_per_pair and not pair.on_first


def test_a_pin_is_not_carried_into_the_cast_by_the_part_it_stands_on():
    """Q comes off sideways (+x) once P is off (+z); a slab of the cast stands in Q's and P's
    middle third: a pin on Q left of it would be carried into it, so the pins stand right of it,
    where most of the face is not."""
    cast = _box((30, 2, 5), (35, 38, 15))
    solids = {"P": _box((0, 0, 10), (50, 40, 20)) - cast, "Q": _box((0, 0, 0), (50, 40, 10)) - cast}
    parts = {n: TriMesh.from_manifold(s) for n, s in solids.items()}
    pulls = {"P": Z, "Q": X}
    pinned = pin_mold(parts, pulls, ["P", "Q"], MeshDistance(TriMesh.from_manifold(cast)), PARAMS,
                      AssemblyParams(), {})
    pq = _pairs(pinned.report)[("P", "Q")]
    assert len(pq.pins) == PARAMS.pins_per_pair
    for pin in pq.pins:
        assert pin.point[0] > 35.0 + PARAMS.reach_mm - 1e-6  # right of the slab, with its wall
        assert sweep_past(pin.solid(), -X, cast, AssemblyParams())[1:] == (0.0, False)


def test_where_a_through_hole_would_leave_p_grazing_the_hole_is_blind():
    """P's top is a roof 70 deg steep over the whole face (a hole along P's pull would leave it
    at a grazing angle, where its lip breaks): the pins stand in blind holes, the allowance past
    their tips with P's wall beyond, and register the pair as through holes do."""
    cavity = _box((15, 15, 5), (25, 25, 15))
    a = np.radians(70.0)  # the part of the box below z = 20 + tan(a) x
    p_solid = _box((0, 0, 10), (40, 40, 130)).trim_by_plane((np.sin(a), 0.0, -np.cos(a)), -20.0 * np.cos(a))
    solids = {"P": p_solid - cavity, "Q": _box((0, 0, 0), (40, 40, 10)) - cavity}
    parts = {n: TriMesh.from_manifold(s) for n, s in solids.items()}
    pulls = {"P": Z, "Q": -Z}
    distance = MeshDistance(TriMesh.from_manifold(cavity))
    pinned = pin_mold(parts, pulls, ["P", "Q"], distance, PARAMS, AssemblyParams(), {})
    pq = _pairs(pinned.report)[("P", "Q")]
    assert len(pq.pins) == PARAMS.pins_per_pair and all(pin.blind for pin in pq.pins)
    _check_pinned_pair(parts, pinned.parts, pq, pulls, cavity, PARAMS)
    assert all(pin.to_dict()["blind"] for pin in pq.pins)


def test_a_face_too_narrow_for_the_pin_takes_the_smaller_pin_and_the_part_is_held():
    """N on M, off first along +z, share a face 5 mm wide: the 3 mm pin with its 1.5 mm wall needs
    6.2 mm, so alone it leaves N and M held by nothing; the smaller pin (2 mm, a 1 mm wall: 4.2 mm)
    registers them, checked on the solids as any pin. W on V beside them keeps the full size."""
    cavity = _box((35, 15, 5), (45, 25, 15))
    solids = {"N": _box((0, 0, 10), (5, 40, 20)), "M": _box((0, 0, 0), (5, 40, 10)),
              "W": _box((20, 0, 10), (60, 40, 20)) - cavity, "V": _box((20, 0, 0), (60, 40, 10)) - cavity}
    parts = {n: TriMesh.from_manifold(s) for n, s in solids.items()}
    pulls = {"N": Z, "M": -Z, "W": Z, "V": -Z}
    order = ["N", "W", "M", "V"]
    distance = MeshDistance(TriMesh.from_manifold(cavity))
    pinned = pin_mold(parts, pulls, order, distance, PARAMS, AssemblyParams(), {})
    nm, wv = _pairs(pinned.report)[("N", "M")], _pairs(pinned.report)[("W", "V")]
    small = PARAMS.smaller()
    assert small.pin_diameter_mm == 2.0 and small.pin_wall_mm == 1.0
    assert small.pin_length_mm == pytest.approx(PARAMS.pin_length_mm * 2 / 3)
    assert len(nm.pins) == PARAMS.pins_per_pair and not nm.why
    assert all(pin.radius_mm == 1.0 and pin.hole_radius_mm == pytest.approx(1.1) for pin in nm.pins)
    _check_pinned_pair(parts, pinned.parts, nm, pulls, cavity, small)
    assert len(wv.pins) == PARAMS.pins_per_pair and all(pin.radius_mm == 1.5 for pin in wv.pins)
    assert pinned.report.unheld == [] and not pinned.report.failures
    assert pinned.report.summary() == ("pins: 2 pairs registered (4 pins: 2 of 3 mm, 2 of 2 mm), every pair "
                                       "sharing a face; held together in 2 groups")
    assert [p["diameter"] for p in pinned.report.pins_list()] == [2.0, 3.0]
    # no smaller pin asked: the narrow face is too small, N and M are held by nothing
    full_only = replace(PARAMS, min_pin_diameter_mm=PARAMS.pin_diameter_mm, min_pin_wall_mm=PARAMS.pin_wall_mm)
    assert full_only.smaller() is None
    bare = pin_mold(parts, pulls, order, distance, full_only, AssemblyParams(), {})
    assert _pairs(bare.report)[("N", "M")].why == "edge" and bare.report.unheld == ["M", "N"]


def test_where_p_is_too_thin_for_the_holes_the_pins_stand_on_p_in_holes_of_q():
    """P, a plate 2 mm thick lying on Q and off first along +z, is too thin along its pull for a
    pin's hole with the wall past its tip (5.6 mm at the full size, 3.8 at the smaller): the
    pins stand on P, reaching down into through holes of Q (10 mm thick), checked on the solids
    as any pin with the two parts' roles swapped; P slides them out of Q as it comes off."""
    cavity = _box((15, 15, 2), (25, 25, 8))
    solids = {"P": _box((0, 0, 10), (40, 40, 12)), "Q": _box((0, 0, 0), (40, 40, 10)) - cavity}
    parts = {n: TriMesh.from_manifold(s) for n, s in solids.items()}
    pulls = {"P": Z, "Q": -Z}
    pinned = pin_mold(parts, pulls, ["P", "Q"], MeshDistance(TriMesh.from_manifold(cavity)), PARAMS,
                      AssemblyParams(), {})
    pq = _pairs(pinned.report)[("P", "Q")]
    assert pq.on_first and len(pq.pins) == PARAMS.pins_per_pair and not pq.why
    assert (pq.pin_part, pq.hole_part) == ("P", "Q")
    assert all(pin.radius_mm == PARAMS.radius_mm and not pin.blind for pin in pq.pins)
    # as a pin on P's place (Q) in a hole of Q's place (P) along -z: the same physics
    swapped = replace(pq, first="Q", then="P", on_first=False)
    _check_pinned_pair(parts, pinned.parts, swapped, {"Q": -Z}, cavity, PARAMS)
    # the check moved P with its pins past Q, out of their holes: nothing shared
    moves = [m for m in pinned.report.moves if m.past]
    assert [(m.part, m.past, m.key) for m in moves] == [("P", "Q", False)] * 2
    assert all(m.passed and m.overlap_mm3 < 1e-6 for m in moves)
    (entry,) = pinned.report.pins_list()
    assert (entry["pin_on"], entry["hole_in"]) == ("P", "Q") and entry["axis"] == [0.0, 0.0, -1.0]


def test_a_pair_whose_parts_did_not_change_keeps_its_pins(blocks):
    parts, pulls, order, cavity, _ = blocks
    memo: dict = {}
    first = pin_mold(parts, pulls, order, cavity, PARAMS, AssemblyParams(), memo)
    again = pin_mold(dict(parts), pulls, order, cavity, PARAMS, AssemblyParams(), memo)
    assert all(again.parts[n] is first.parts[n] for n in parts)
    assert [p.pins for p in again.report.pairs] == [p.pins for p in first.report.pairs]


def test_an_edit_away_from_a_pair_keeps_its_pins_and_the_parts_nothing_else_changed(blocks):
    """S grows outward (as a plane edit moves its far side): S-P finds the same keys, so P gets
    the same grooves; P-Q then keeps its pins (before, any change to a part removed earlier made
    every later pair be pinned again and its parts be made anew). Equal to a fresh run; the
    edit undone gives the first run's parts to the bit."""
    parts, pulls, order, cavity, _ = blocks
    memo: dict = {}
    first = pin_mold(parts, pulls, order, cavity, PARAMS, AssemblyParams(), memo)
    grown = dict(parts, S=TriMesh.from_manifold(_box((40, 0, 0), (65, 40, 20))))
    edited = pin_mold(grown, pulls, order, cavity, PARAMS, AssemblyParams(), memo)
    fresh = pin_mold(grown, pulls, order, cavity, PARAMS, AssemblyParams(), {})
    for n in ("P", "Q", "T"):
        assert edited.parts[n] is first.parts[n]
    assert edited.parts["S"] is not first.parts["S"]
    assert edited.parts["S"].volume() == pytest.approx(first.parts["S"].volume() + 5 * 40 * 20, rel=1e-9)
    for a, b in zip(edited.report.pairs, fresh.report.pairs):
        assert (a.parts, a.why) == (b.parts, b.why)
        assert all(np.array_equal(x.digest(), y.digest()) for x, y in zip(a.pins + a.keys, b.pins + b.keys))
    for n in grown:
        assert edited.parts[n].volume() == pytest.approx(fresh.parts[n].volume(), rel=1e-9)
    # S as it was (the edit undone): its keys recalled, not fitted, onto S made again give the
    # same mesh to the bit as the first run's
    back = pin_mold(dict(parts), pulls, order, cavity, PARAMS, AssemblyParams(), memo)
    for n in parts:
        a, b = back.parts[n], first.parts[n]
        assert a.vertices.shape == b.vertices.shape and np.array_equal(a.vertices, b.vertices)
        assert np.array_equal(a.faces, b.faces)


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
        assert rank[pair.first] < rank[pair.then]  # the part with the hole (or key) comes off first
        assert pair.locked == (pair.first not in order or pair.then not in order)
    for pair in report.registered:
        (_check_pinned_pair if pair.pins else _check_keyed_pair)(before, after, pair, pulls, cavity, params.pins)
    # the pairs whose first part slides along their face are held by keys
    assert any(pair.keys for pair in report.registered)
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
