"""Registration pins (paper 3.3.2): every pair of mold parts that share a parting face is
located by pins integrated in one part, standing in through holes in the other, or, where the
part that comes off first slides along the face, by keys.

For parts P and Q sharing a face, P removed before Q (the assembly's order; locked parts after
every part in it, by name), the pin's axis is P's pull d: P slides off a pin that stands on Q,
so the pins never lock the mold. The pin (`pin_diameter_mm`, reaching `pin_length_mm` into P all
round) is unioned onto Q, its base sunk into Q; the hole (the pin's radius plus `allowance_mm`)
runs from the face along d through P to P's outside (a through hole: the support material comes
out of it), or, where that would break out of P or leave it grazing, ends blind `allowance_mm`
past the pin's tip with `pin_wall_mm` of P beyond. A site on the face (`s15_pin_sites`) is kept
when, on the solids, the hole with `pin_wall_mm` around it lies in P (past the face's tilt) and
in P or Q near the face: so the wall holds from the cavity, the other parts, the plate, the
bolts' holes, the vents and the outside. Up to `pins_per_pair` pins a pair, the first where it
has most room, each next one as far from those placed as the face allows. Where no pin on Q
fits, the pins stand on P, in holes of Q along -d (`_pin_pair`: P too thin along its pull for
the holes, a part crossing where the pins would stand once P is off). A pair where no pin or
key of that size fits gets them at the smaller size (`PinParams.smaller`).

The check: each pin, moved with its part Q, is swept (its convex hull with itself moved) past
every part removed before Q, over that part's full travel along its pull: no shared volume
(as `s13_assembly.interference` counts it). For P this is the hole sliding off the pin.

Where P's pull runs along the face (within 30 deg, `key_max_sin`: theta planes contain the
pull, so most faces between parts of one side do), no pin along d can stand on it: such a pair gets keys.
A key is a pin along d lying in the face, its axis on it at the site: unioned onto P (a ridge
of P in Q's place), in a groove of Q (the key's radius plus the allowance) that runs along d
from just behind the key out of both parts, so P slides the key out of Q as it comes off. A
key registers P sideways along the face, as a pin does; the face holds it across. It is kept
when the groove with its wall lies in P and Q up to where its line leaves them, that exit is
the mold's outside (not the cavity, a part still in place or the core's plate: the key,
moving on with P, would run into them) and the key slides out of Q.

A pair whose parts did not change is pinned as before (by content digest; plane edits).
"""

from __future__ import annotations

import hashlib
import math
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import manifold3d as m3d
import numpy as np

from moldtools.core.cancel import checkpoint
from moldtools.core.errors import InputError
from moldtools.core.geometry.distance import MeshDistance
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.printable import printable
from moldtools.core.geometry.solids import cylinder
from moldtools.core.params import check_numbers
from moldtools.core.steps.s13_assembly import (PLATE, AssemblyParams, apart_travel, boxes_near, interference,
                                               solid_box, sweep_meets)
from moldtools.core.steps.s15_pin_sites import SharedFace, Site, key_sites, pin_sites, shared_face

# the pin's base is sunk this far into Q below the face, and the hole starts this far below it
# and ends this far past P's outside: no face of a cutter coincides with a face it cuts (as
# the plate's cutters, s12)
_PROUD_MM = 0.5
# sites tried on the solids (booleans) for each pin before the pair is given up: the sites come best
# first, so a face whose best ones fail is one the pin does not fit (measured on the sample:
# the pins placed were found within the first 3 tries)
_TRIES = 12
# rays along a move from this many points round each end of a pin (and its axis' ends): a
# quick look before the exact sweep, one point every 1.2 mm round the default pin
_RIM_POINTS = 8


class _ByRay(str):
    """A reason found by rays alone (microseconds, no boolean): it does not count as a try."""
# P slides off its pins cleanly: what its hole's wall shares with a pin's sweep stays below
# this (mm3; the booleans' rounding is ~1e-9), not only below the assembly's tolerance for
# folds of the parting face
_SLIDE_MM3 = 1e-3
# why a site was given up, for the report
_WHY = {  # key: (for the summary line, for the report: said of P, the part the hole is in)
    "tilt": ("slides along the face",
             "it slides along the face (its pull is more than the tilt allowed from the face's normal)"),
    "edge": ("face too small", "the face is too small or too narrow for a pin with its wall"),
    "cavity": ("face by the cavity", "the face lies within a pin's wall of the cavity"),
    "thin": ("part too thin", "it is thinner along its pull than the pin with its wall"),
    "exit": ("grazing exit", "the hole would leave it through a grazing face"),
    "wall": ("no wall", "the hole's wall would reach the cavity, another part, a vent, a bolt hole or the outside"),
    "slide": ("face not flat", "the face is not flat under the pin: it would run into the pin as it comes off"),
    "cast": ("pin runs into the cast", "the pin would run into the cast as the part it stands on comes off"),
    "crossed": ("crossed by a part", "a part that comes off while the pin stands (after P, before Q) would run into "
                "it"),
    "room": ("no room", "no room for another pin with the walls apart"),
    "blocked": ("key blocked", "a key along its pull would leave the parts into the cavity, a part still in place or "
                "the core's plate"),
    "pull": ("no pull", "it has no pull direction"),
    "none": ("no pins asked", "no pins asked (pins_per_pair 0)"),
}


@dataclass(frozen=True)
class PinParams:
    """pin_diameter_mm: 3 mm, about six Fortus T16 roads (0.508 mm) across, so the pin prints
    round and solid and does not shear off when the parts are pushed home; pin_length_mm: how
    far it reaches into the neighbour all round, 4 mm: longer than its diameter, so a part
    cannot tilt off it; allowance_mm: the gap of pin and hole, 0.1 mm for the Fortus 450mc
    (paper 3.3.2); pin_wall_mm: the least mold around the hole (to the cavity, other parts,
    vents, bolt holes, the outside), 1.5 mm: three roads, a wall the printer closes and the pin
    cannot split; pins_per_pair: two fix a part's place and its turn about either pin (0: no
    pins); pin_max_tilt_deg: the largest angle between the pin and the face's normal, 60 deg:
    the lip of the hole at the face is then a 30 deg wedge at least, and the pin's footprint
    twice its diameter (steeper, the pair is reported as not registered).

    Where no pin or key of that size fits a pair (a narrow face along a cut, a part thin
    along its pull), a smaller one is tried (`smaller`): min_pin_diameter_mm 2 mm, four roads
    across, still printed round and solid, its length in proportion (2.7 mm: still longer than
    it is wide), with min_pin_wall_mm 1 mm around its hole, two roads: the thinnest wall the
    printer closes (`min_mold_feature_mm`'s default). It locates the pair as well; it is weaker
    in shear, which pushing the parts home hardly loads. On sample seeds 7 and 9 a part that
    nothing held at the full size (A8, B7: slabs a few mm thick) is held by a 2 mm pin on it."""

    pin_diameter_mm: float = 3.0
    pin_length_mm: float = 4.0
    allowance_mm: float = 0.1
    pin_wall_mm: float = 1.5
    pins_per_pair: int = 2
    pin_max_tilt_deg: float = 60.0
    min_pin_diameter_mm: float = 2.0
    min_pin_wall_mm: float = 1.0

    @property
    def radius_mm(self) -> float:
        return self.pin_diameter_mm / 2

    @property
    def hole_radius_mm(self) -> float:
        return self.radius_mm + self.allowance_mm

    @property
    def reach_mm(self) -> float:
        """The hole's radius with its wall."""
        return self.hole_radius_mm + self.pin_wall_mm

    @property
    def key_max_sin(self) -> float:
        """The sine of the largest angle between a key (along the pull) and the face: 30 deg,
        where a key is as short as it is wide (its axis, on the face at the key's middle, then
        stays within half the radius of it: at least half the key in each part, the groove's
        lips at 60 deg or more), and where pins at the default `pin_max_tilt_deg` take over."""
        return 0.5

    def key_half_length_mm(self, sin_angle: float) -> float:
        """Half a key's length at its angle to the face: as long as the axis stays within half
        the radius of the face (above), up to twice `pin_length_mm` (a ridge 8 mm long at the
        default: along the face it can be long, and is as stiff against shear as the pin)."""
        return 0.5 * min(2.0 * self.pin_length_mm, self.radius_mm / max(sin_angle, 1e-12))

    def smaller(self) -> PinParams | None:
        """The pin tried where this one does not fit: `min_pin_diameter_mm` wide, its length
        in proportion, `min_pin_wall_mm` around its hole; None if that is no smaller."""
        scale = min(self.min_pin_diameter_mm / self.pin_diameter_mm, 1.0)
        wall = min(self.min_pin_wall_mm, self.pin_wall_mm)
        if scale == 1.0 and wall == self.pin_wall_mm:
            return None
        return replace(self, pin_diameter_mm=self.pin_diameter_mm * scale, pin_length_mm=self.pin_length_mm * scale,
                       pin_wall_mm=wall)

    def validate(self) -> None:
        check_numbers(self, "pins", positive=("pin_diameter_mm", "pin_length_mm", "pin_wall_mm", "min_pin_diameter_mm",
                                              "min_pin_wall_mm"),
                      non_negative=("allowance_mm", "pin_max_tilt_deg"))
        if not (isinstance(self.pins_per_pair, int) and self.pins_per_pair >= 0):
            raise InputError(f"pins parameter pins_per_pair = {self.pins_per_pair!r} must be a whole number >= 0",
                             fix="give pins_per_pair as 0 (no pins) or more (its default: 2)")
        if not self.pin_max_tilt_deg < 90.0:
            raise InputError(f"pins parameter pin_max_tilt_deg = {self.pin_max_tilt_deg!r} must be below 90 (a pin "
                             "along the face cannot stand on it)", fix="give pin_max_tilt_deg as e.g. 60 (its default)")


@dataclass
class Pin:
    """One pin and its hole, along `axis` (unit, P's pull, from Q into P) through `point` (on
    the shared face); lengths along the axis from the point: the pin from `base_mm` (in Q) to
    `tip_mm`, the hole from `hole_from_mm` to `hole_to_mm` (past P's outside)."""

    point: np.ndarray
    axis: np.ndarray
    base_mm: float
    tip_mm: float
    hole_from_mm: float
    hole_to_mm: float
    radius_mm: float
    hole_radius_mm: float
    blind: bool = False  # the hole ends in P (else it runs through P to its outside)

    def solid(self) -> m3d.Manifold:
        return cylinder(self.point + self.base_mm * self.axis, self.axis, self.tip_mm - self.base_mm, self.radius_mm)

    def hole(self) -> m3d.Manifold:
        return cylinder(self.point + self.hole_from_mm * self.axis, self.axis, self.hole_to_mm - self.hole_from_mm,
                        self.hole_radius_mm)

    def digest(self) -> bytes:
        """The pin and its hole, to the bit."""
        return np.concatenate([self.point, self.axis, [self.base_mm, self.tip_mm, self.hole_from_mm, self.hole_to_mm,
                                                       self.radius_mm, self.hole_radius_mm,
                                                       float(self.blind)]]).astype(float).tobytes()

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """A box around the pin and its hole (their axis' ends, widened by the larger radius)."""
        ends = self.point + np.outer([self.base_mm, self.tip_mm, self.hole_from_mm, self.hole_to_mm], self.axis)
        r = max(self.radius_mm, self.hole_radius_mm)
        return ends.min(axis=0) - r, ends.max(axis=0) + r

    def to_dict(self) -> dict:
        return {"point_mm": [round(float(c), 4) for c in self.point],
                "pin_mm": [round(self.base_mm, 3), round(self.tip_mm, 3)],
                "hole_mm": [round(self.hole_from_mm, 3), round(self.hole_to_mm, 3)]} | (
                    {"blind": True} if self.blind else {})


@dataclass
class PairPins:
    """The pins of one pair of parts, `first` (P, removed first) and `then` (Q): pins stand on Q
    in holes of P; keys (`Pin`s too: the key its solid, the groove its hole) are P's, in
    grooves of Q. The shared face's area; why it has fewer than asked (empty: as asked;
    `reason` says it of P); whether a part of it is locked (its pins then follow the pull it has)."""

    first: str
    then: str
    face_mm2: float
    pins: list[Pin] = field(default_factory=list)
    why: str = ""  # a key of _WHY
    locked: bool = False
    keys: list[Pin] = field(default_factory=list)
    on_first: bool = False  # the pins stand on P, in holes of Q (P too thin along its pull for the holes)

    @property
    def pin_part(self) -> str:
        """The part the pins stand on (the other has their holes)."""
        return self.first if self.on_first else self.then

    @property
    def hole_part(self) -> str:
        return self.then if self.on_first else self.first

    @property
    def reason(self) -> str:
        return _WHY[self.why][1] if self.why else ""

    @property
    def parts(self) -> list[str]:
        return [self.first, self.then]

    @property
    def registered(self) -> bool:
        return bool(self.pins or self.keys)

    def to_dict(self) -> dict:
        located = self.pins or self.keys
        out = {"parts": self.parts,
               **({"pin_on": self.pin_part, "hole_in": self.hole_part} if self.pins else {"key_on": self.first,
                                                                                          "groove_in": self.then}),
               "axis": [round(float(c), 6) for c in located[0].axis] if located else None,
               "points": [p.to_dict()["point_mm"] for p in located],
               "diameter": round(2.0 * located[0].radius_mm, 6) if located else None,
               **({"pins": [p.to_dict() for p in self.pins]} if self.pins else
                  {"keys": [{"point_mm": k["point_mm"], "key_mm": k["pin_mm"], "groove_mm": k["hole_mm"]}
                            for k in (key.to_dict() for key in self.keys)]}),
               "face_mm2": round(self.face_mm2, 2)}
        if self.reason:
            out["note" if self.pins else "reason"] = self.reason
        if self.locked:
            out["locked"] = ("a part of this pair has no removal order: its pins follow the pull it has, to be "
                             "checked again once the mold comes apart")
        return out


@dataclass
class PinMove:
    """A part's move along its pull past a pin of a part still in place (`past` empty), or with
    its own key or pin past a part still in place (`past`): travel and shared volume."""

    part: str
    pin_on: str
    pin: int
    travel_mm: float
    overlap_mm3: float
    passed: bool
    past: str = ""
    key: bool = True  # with `past`: the part's key (else a pin it carries)

    def failure(self) -> str:
        at = f"({self.overlap_mm3:.3g} mm3 at {self.travel_mm:.1f} mm)"
        if self.past:
            return (f"pins: {'key' if self.key else 'pin'} {self.pin} of part {self.part}, moved along its pull, "
                    f"runs into part {self.past} {at}")
        return f"pins: part {self.part} moved along its pull runs into pin {self.pin} of part {self.pin_on} {at}"

    def to_dict(self) -> dict:
        return {"part": self.part, "pin_on": self.pin_on, "pin": self.pin, "travel_mm": round(self.travel_mm, 3),
                "overlap_mm3": float(f"{self.overlap_mm3:.3g}"), "passed": self.passed,
                **({"key_past" if self.key else "pin_past": self.past} if self.past else {})}


@dataclass
class PinReport:
    """Every pair sharing a parting face with its pins (or why none), and the moves checked."""

    pairs: list[PairPins]
    moves: list[PinMove]
    time_s: float
    warnings: list[str] = field(default_factory=list)
    # the parts the core's bolts enter: each is clamped to the plate, so all of them are held
    # together through it (a bolt's tapped hole locates its part as a pin would, to the plate's
    # clearance hole), pins or none
    bolted: list[str] = field(default_factory=list)

    @property
    def registered(self) -> list[PairPins]:
        return [p for p in self.pairs if p.registered]

    @property
    def unregistered(self) -> list[PairPins]:
        return [p for p in self.pairs if not p.registered]

    @property
    def failures(self) -> list[str]:
        return [m.failure() for m in self.moves if not m.passed]

    @property
    def unheld(self) -> list[str]:
        """The parts no pin, key or bolt holds to any neighbour or the plate: free to be put in
        shifted."""
        held = {n for p in self.registered for n in p.parts} | set(self.bolted)
        return sorted({n for p in self.pairs for n in p.parts} - held)

    @property
    def groups(self) -> list[list[str]]:
        """The parts held together by pins, keys and the plate's bolts, each group located as
        one (parts held by none are groups of their own): one group is a mold that goes
        together one way."""
        group = {n: {n} for p in self.pairs for n in p.parts} | {n: {n} for n in self.bolted}
        joined = [(pair.first, pair.then) for pair in self.registered]
        joined += [(self.bolted[0], n) for n in self.bolted[1:]]  # one body with the plate
        for first, then in joined:
            a, b = group[first], group[then]
            if a is not b:
                a |= b
                for n in b:
                    group[n] = a
        return sorted({id(g): sorted(g) for g in group.values()}.values())

    def pins_list(self) -> list[dict]:
        """`report.json["pins"]`: one entry per registered pair."""
        return [p.to_dict() for p in self.registered]

    def to_dict(self) -> dict:
        """`report.json["registration"]`: counts, the pairs not registered and why, the moves."""
        return {"passed": not self.failures, "pairs": len(self.pairs), "registered": len(self.registered),
                "unheld_parts": self.unheld, "bolted_parts": list(self.bolted), "groups": self.groups,
                "pins": sum(len(p.pins) for p in self.pairs), "keys": sum(len(p.keys) for p in self.pairs),
                "unregistered": [{"parts": p.parts, "face_mm2": round(p.face_mm2, 2), "reason": p.reason}
                                 for p in self.unregistered],
                "moves_checked": len(self.moves), "worst_overlap_mm3": float(f"{max((m.overlap_mm3 for m in self.moves), default=0.0):.3g}"),
                "failures": self.failures, "time_s": round(self.time_s, 3)}

    def summary(self) -> str:
        """One line: how many pairs are registered, how many not and why."""
        why = Counter(_WHY[p.why][0] for p in self.unregistered)
        keys = sum(len(p.keys) for p in self.pairs)
        sizes = Counter(round(2.0 * pin.radius_mm, 3) for p in self.pairs for pin in p.pins + p.keys)
        text = (f"pins: {len(self.registered)} pairs registered ({sum(len(p.pins) for p in self.pairs)} pins"
                + (f", {keys} keys" if keys else "")
                + (": " + ", ".join(f"{n} of {size:g} mm" for size, n in sorted(sizes.items(), reverse=True))
                   if len(sizes) > 1 else "") + ")")
        text += (f", {len(self.unregistered)} not (" + ", ".join(f"{n} {w}" for w, n in why.most_common()) + ")"
                 if why else ", every pair sharing a face")
        if len(self.groups) > 1:
            text += f"; held together in {len(self.groups)} groups" + (
                f", {', '.join(self.unheld)} by nothing" if self.unheld else "")
        return text


@dataclass
class PinnedMold:
    """The parts with pins and holes (a part without any: the same object), the clearances
    (hole less pin: what the parts no longer fill), and the report."""

    parts: dict[str, TriMesh]
    clearances: list[m3d.Manifold]
    report: PinReport


def _fit(site: Site, p_solid: m3d.Manifold, both: m3d.Manifold, d: np.ndarray, far: float, params: PinParams,
         assembly: AssemblyParams, crossing: Sequence[tuple[m3d.Manifold, np.ndarray]] = (),
         leaves: tuple[m3d.Manifold, np.ndarray] | None = None) -> Pin | str:
    """The pin at `site` if it fits P (`p_solid`) and P with Q (`both`), none of the parts
    `crossing` (solid, pull: the others that come off before Q) runs into it, and it clears
    the cast as Q comes off (`leaves`: the cast's solid and Q's pull), else why not; `far`
    bounds any path through P (its box's diagonal and more). Its hole runs through P where its
    wall holds all the way and it leaves P squarely; else, blind, `allowance_mm` past the pin's
    tip with `pin_wall_mm` beyond (the paper prefers through holes, as their support comes out
    easily; a blind one still registers the pair where a through one would break out of P)."""
    r, rh, reach = params.radius_mm, params.hole_radius_mm, params.reach_mm
    tan = math.sqrt(max(1.0 - site.cos_tilt**2, 0.0)) / site.cos_tilt
    inside = 1e-3  # the ray starts just inside P: its first crossing is where it leaves P
    hits = p_solid.ray_cast(tuple(site.point + inside * d), tuple(site.point + far * d))
    out = next((h for h in hits if h.crossing < 0), None)
    if out is None:
        return _ByRay("exit")
    t_exit = inside + out.distance * (far - inside)
    cos_exit = float(np.asarray(out.normal) @ d)
    tip = r * tan + params.pin_length_mm  # L into P all round the tilted face
    blind_to = tip + params.allowance_mm  # a blind hole's bottom
    squarely = cos_exit >= math.cos(math.radians(params.pin_max_tilt_deg))
    tan_exit = math.sqrt(max(1.0 - cos_exit**2, 0.0)) / cos_exit if squarely else math.inf
    wall_to = t_exit - reach * tan_exit  # the wall's whole circle is still in P there
    if (wall_to if squarely else -math.inf) < blind_to and t_exit < blind_to + params.pin_wall_mm:
        return _ByRay("thin")  # too thin along the pull for the pin with a wall past its tip
    pin = Pin(site.point, d, -(r * tan + _PROUD_MM), tip, -(rh * tan + _PROUD_MM),
              t_exit + rh * tan_exit + _PROUD_MM if squarely else blind_to, r, rh, blind=not squarely)
    # once P is off, the pin stands where P was: a part that comes off later through that
    # place would run into it (the pins' moves check each part removed before Q); and Q
    # carries the pin off along its own pull, through where P was: not into the cast (the
    # demolding check moves Q with its pins past the lumen; sample seed 8 at 100k: a pin came
    # 0.74 mm from it). Rays first, before any boolean: most sites of a face in the way are
    # ruled out by them; the exact sweeps last.
    moves = [("crossed", solid, -dx) for solid, dx in crossing]
    if leaves is not None:
        moves.append(("cast", leaves[0], np.asarray(leaves[1], float)))
    for why, solid, along in moves:
        if _rays_meet(pin, along, solid):
            return _ByRay(why)
    sunk = reach * tan + _PROUD_MM
    shaft_from = reach * tan  # past the face all round: the wall is P's own

    def walled(to: float) -> bool:
        """Whether the hole's wall up to `to` lies in P and Q, and past the face in P alone."""
        fat = cylinder(site.point - sunk * d, d, to + sunk, reach)
        return not (interference(fat - both, assembly)
                    or interference(cylinder(site.point + shaft_from * d, d, to - shaft_from, reach) - p_solid,
                                    assembly))
    if not (squarely and wall_to >= blind_to and walled(wall_to)):
        if t_exit < blind_to + params.pin_wall_mm or not walled(blind_to + params.pin_wall_mm):
            return "wall"  # booleans were run: a try (a grazing exit alone is one no more)
        pin = replace(pin, hole_to_mm=blind_to, blind=True)
    # P slides off it: where the face is not flat under the pin (a ridge of Q), P's own
    # material beside the pin's base would run into it
    if sweep_past(pin.solid(), d, p_solid - pin.hole(), assembly)[1] > _SLIDE_MM3:
        return "slide"
    for why, solid, along in moves:
        if sweep_past(pin.solid(), -along, solid, assembly)[2]:
            return why
    return pin


def _rays_meet(pin: Pin, d: np.ndarray, solid: m3d.Manifold) -> bool:
    """Whether rays along unit d from the pin's axis ends and `_RIM_POINTS` round each end
    meet `solid` before the pin's box has left the solid's."""
    lo, hi = pin.box()
    travel = apart_travel(lo, hi, d, [solid_box(solid)])
    if travel <= 0.0:
        return False
    u = np.cross(pin.axis, [1.0, 0.0, 0.0] if abs(pin.axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(pin.axis, u)
    turn = np.linspace(0.0, 2.0 * np.pi, _RIM_POINTS, endpoint=False)
    rim = pin.radius_mm * (np.outer(np.cos(turn), u) + np.outer(np.sin(turn), v))
    ends = [pin.point + t * pin.axis for t in (pin.base_mm, pin.tip_mm)]
    starts = np.vstack([np.vstack([e, e + rim]) for e in ends])
    return any(solid.ray_cast(tuple(map(float, a)), tuple(map(float, a + travel * d))) for a in starts)


def _fit_key(site: Site, q_solid: m3d.Manifold, both: m3d.Manifold, d: np.ndarray, far: float, params: PinParams,
             assembly: AssemblyParams, cavity: MeshDistance, in_place: dict[str, tuple[m3d.Manifold, tuple]],
             consulted: set[str]) -> Pin | str:
    """The key at `site` (on P, in a groove of Q: `Pin.solid`, `Pin.hole`) if it fits (see the
    module docstring), else why not; `in_place` the solids P's key must not run into (the
    parts still in place when P comes off, but Q, and the core's plate), by name, with their
    boxes; the names of
    those its sweep came near are added to `consulted` (the answer depends on them)."""
    r, rh, reach = params.radius_mm, params.hole_radius_mm, params.reach_mm
    half = params.key_half_length_mm(abs(site.cos_tilt))
    # where the line leaves P and Q: from just inside P (the site is on the face between them)
    inside = 1e-2
    hits = both.ray_cast(tuple(site.point - inside * site.normal), tuple(site.point + far * d))
    out = next((h for h in hits if h.crossing < 0), None)
    if out is None:
        return _ByRay("exit")
    t_exit = out.distance * far
    cos_exit = float(np.asarray(out.normal) @ d)
    if cos_exit < math.cos(math.radians(params.pin_max_tilt_deg)):
        return _ByRay("exit")
    tan_exit = math.sqrt(max(1.0 - cos_exit**2, 0.0)) / cos_exit
    end = site.point + t_exit * d
    if cavity.closest_points(end[None, :])[0][0] < reach:
        return "blocked"  # it leaves into the cavity (or beside it): the key would run into the cast
    wall_to = t_exit - reach * tan_exit
    groove_from = -half - params.allowance_mm
    if wall_to < half + params.allowance_mm:
        return "edge"
    fat = cylinder(site.point + (groove_from - params.pin_wall_mm) * d, d, wall_to - groove_from + params.pin_wall_mm,
                   reach)
    if interference(fat - both, assembly):
        return "wall"
    key = Pin(site.point, d, -half, half, groove_from, t_exit + rh * tan_exit + _PROUD_MM, r, rh)
    peg = key.solid()
    # Q stays: P's key slides out of the groove, and past the outside meets nothing in place
    if sweep_past(peg, -d, q_solid - key.hole(), assembly)[1] > _SLIDE_MM3:
        return "slide"
    lo, hi = solid_box(peg)
    near = [n for n, (_, box) in in_place.items() if sweep_meets(lo, hi, d, box)]
    consulted.update(near)
    if any(sweep_past(peg, -d, in_place[n][0], assembly)[2] for n in near):
        return "blocked"
    return key


def sweep_past(peg: m3d.Manifold, d: np.ndarray, part: m3d.Manifold, assembly: AssemblyParams
               ) -> tuple[float, float, bool]:
    """(travel, shared mm3, whether that counts as running into it) of `part` moved along unit
    d past the pin `peg` (in place) until their boxes part. The pin's sweep relative to the
    part (the hull of it and its copy moved by -travel d: a convex solid along a line) is
    checked in one boolean: exact, not sampled at travels."""
    lo, hi = solid_box(part)
    travel = apart_travel(lo, hi, d, [solid_box(peg)])
    if travel <= 0.0:
        return 0.0, 0.0, False
    sweep = m3d.Manifold.batch_hull([peg, peg.translate(tuple(float(c) for c in -travel * d))])
    if not boxes_near((lo, hi), solid_box(sweep)):
        return travel, 0.0, False
    shared = sweep ^ part
    return travel, shared.volume(), bool(interference(shared, assembly))


def _candidates(sites: list[Site], chosen: list[Pin], spacing_mm: float) -> list[Site]:
    """The first pin's sites best margin first; the next ones at least `spacing_mm` from every
    pin placed, farthest from them first (registration is better the farther apart)."""
    if not chosen:
        return sites
    placed = np.array([p.point for p in chosen])
    pts = np.array([s.point for s in sites]).reshape(-1, 3)
    apart = np.linalg.norm(pts[:, None, :] - placed[None, :, :], axis=2).min(axis=1)
    keep = np.flatnonzero(apart >= spacing_mm)
    return [sites[k] for k in keep[np.argsort(-(apart[keep] + np.array([sites[k].margin_mm for k in keep])),
                                              kind="stable")]]


def _place(sites: list[Site], fit, p_solid: m3d.Manifold, q_solid: m3d.Manifold, params: PinParams, mount
           ) -> tuple[list[Pin], Counter, m3d.Manifold, m3d.Manifold, list[m3d.Manifold]]:
    """Up to `pins_per_pair` pins (or keys) at `sites`, each `fit(site, p, q, both)` on the
    solids as made so far and `mount`ed: (pin, p, q) -> (p, q, clearance)."""
    pins: list[Pin] = []
    clearances: list[m3d.Manifold] = []
    why: Counter = Counter()
    while len(pins) < params.pins_per_pair:
        checkpoint()
        pin, tries = None, 0
        both = p_solid + q_solid
        for site in _candidates(sites, pins, 2.0 * params.reach_mm):
            fitted = fit(site, p_solid, q_solid, both)
            if isinstance(fitted, Pin):
                pin = fitted
                break
            why[fitted] += 1
            tries += not isinstance(fitted, _ByRay)
            if tries == _TRIES:
                break
        if pin is None:
            break
        p_solid, q_solid, clearance = mount(pin, p_solid, q_solid)
        clearances.append(clearance)
        pins.append(pin)
    return pins, why, p_solid, q_solid, clearances


def _made(solid: m3d.Manifold) -> m3d.Manifold:
    """`solid` evaluated now (manifold3d is lazy): a part with a pair's features is then the
    same mesh whether they were fitted or recalled (`_mount`): the next boolean starts from
    it, not from a tree of operations that manifold3d may regroup."""
    solid.status()
    return solid


def _with_pin(pin: Pin, p: m3d.Manifold, q: m3d.Manifold) -> tuple[m3d.Manifold, m3d.Manifold, m3d.Manifold]:
    """A pin on Q in its hole through P: (P, Q, what the hole leaves unfilled)."""
    peg, hole = pin.solid(), pin.hole()
    return _made(p - hole), _made(q + peg), (p ^ hole) - peg


def _with_pin_on_p(pin: Pin, p: m3d.Manifold, q: m3d.Manifold) -> tuple[m3d.Manifold, m3d.Manifold, m3d.Manifold]:
    """A pin on P in its hole in Q (its axis -d, into Q): (P, Q, what the hole leaves unfilled)."""
    q, p, clearance = _with_pin(pin, q, p)
    return p, q, clearance


def _with_key(key: Pin, p: m3d.Manifold, q: m3d.Manifold) -> tuple[m3d.Manifold, m3d.Manifold, m3d.Manifold]:
    """A key on P in its groove of Q: (P, Q, what the groove leaves unfilled)."""
    peg, groove = key.solid(), key.hole()
    return _made(p + peg), _made(q - groove), (q ^ groove) - peg


@dataclass
class _PairSites:
    """Where a pair's pins and keys may stand (`s15_pin_sites`), and why the other points of
    its face may not: from the parts as cut, so kept while they stay the same."""

    pins: list[Site]
    pins_out: Counter
    keys: list[Site]
    keys_out: Counter

    @classmethod
    def find(cls, face: SharedFace, p_mesh: TriMesh, d: np.ndarray, cavity: MeshDistance, params: PinParams
             ) -> _PairSites:
        pins, pins_out = pin_sites(p_mesh, face, d, cavity, params.reach_mm,
                                   math.cos(math.radians(params.pin_max_tilt_deg)))
        # the longest key (along the face), from its groove's wall behind it to its end
        half = params.key_half_length_mm(0.0)
        keys, keys_out = key_sites(p_mesh, face, d, cavity, params.reach_mm,
                                   half + params.allowance_mm + params.pin_wall_mm, half, params.key_max_sin)
        return cls(pins, Counter(pins_out), keys, Counter(keys_out))


def _line_meets(points: np.ndarray, d: np.ndarray, reach_mm: float):
    """Whether a box comes within `reach_mm` of the line along d through any of `points` (a
    pair's face: its sites of every size among them): all that fitting a pin or key there looks
    at (rays, walls, pins, keys and their sweeps). Seen along d, the points against the box's
    bounds: it may say yes for a box that misses every line, never no for one that meets one."""
    u = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    uv = np.stack([u, np.cross(d, u)], axis=1)  # (3, 2): across d
    seen = points.reshape(-1, 3) @ uv
    tol = reach_mm + 0.1  # and the booleans' tolerance
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)

    def meets(box: tuple) -> bool:
        b = (box[0] + corners * (np.asarray(box[1]) - box[0])) @ uv
        return bool(np.any(np.all((seen >= b.min(axis=0) - tol) & (seen <= b.max(axis=0) + tol), axis=1)))
    return meets


def _pin_pair(at: _PairSites, p_solid: m3d.Manifold, q_solid: m3d.Manifold, d: np.ndarray,
              cavity: MeshDistance, in_place, far: float, params: PinParams, assembly: AssemblyParams,
              crossing: Sequence[tuple[m3d.Manifold, np.ndarray]] = (), leaves: tuple | None = None
              ) -> tuple[list[Pin], list[Pin], bool, str, m3d.Manifold, m3d.Manifold, list[m3d.Manifold], set[str]]:
    """Pins for one pair at its sites, or keys where P slides along the face: (pins, keys,
    whether the pins stand on P, why fewer than asked (a key of `_WHY`), P with them, Q with
    them, the clearances, the obstacles the keys tried came near); `in_place()` the solids a key
    must not run into, by name (`_fit_key`); `crossing` the parts a pin must not be run into by
    and `leaves` the cast and Q's pull (`_fit`); `far` bounds any path through P and Q.

    Where no pin on Q fits (P too thin along its pull for the hole, the hole's wall breaks out
    of P, a part crosses the pin's place once P is off, or Q would carry it into the cast), the
    pins stand on P, in holes of Q along -d, the same sites and the same tests with the parts'
    roles swapped (`_fit` of Q along -d). P slides them out of their holes as it comes off:
    beyond the face, a pin's sweep lies in P's own, so it meets nothing P does not; and it
    leaves with P, so nothing removed later can run into it, nor can Q carry it."""
    sites, ruled_out = at.pins, at.pins_out
    pins, why, p_after, q_after, clearances = _place(
        sites, lambda site, p, q, both: _fit(site, p, both, d, far, params, assembly, crossing, leaves),
        p_solid, q_solid, params, _with_pin)
    on_first = False
    if not pins and sites:
        back, back_why, bp, bq, bc = _place(
            sites, lambda site, p, q, both: _fit(site, q, both, -d, far, params, assembly),
            p_solid, q_solid, params, _with_pin_on_p)
        if back:
            pins, why, p_after, q_after, clearances, on_first = back, back_why, bp, bq, bc, True
    keys: list[Pin] = []
    consulted: set[str] = set()
    if not pins:
        key_at, key_out = at.keys, at.keys_out
        obstacles = in_place() if key_at else {}
        keys, key_why, p_after, q_after, clearances = _place(
            key_at, lambda site, p, q, both: _fit_key(site, q, both, d, far, params, assembly, cavity, obstacles,
                                                     consulted),
            p_solid, q_solid, params, _with_key)
        # say why of keys where any site was tried, or where the face suits them better (fewer
        # points ruled out by their tilt), else of pins
        if key_at or (not sites and key_out.get("tilt", 0) < ruled_out.get("tilt", 0)):
            why, ruled_out, sites = key_why, key_out, key_at
    reason = ""
    if len(pins) + len(keys) < params.pins_per_pair:
        if why:
            reason = why.most_common(1)[0][0]
        elif not sites:
            reason = max(ruled_out, key=ruled_out.get) if ruled_out else "edge"
        else:
            reason = "room"
    return pins, keys, on_first, reason, p_after, q_after, clearances, consulted


class _Solids(dict):
    """Each part's manifold3d solid by name, made from its mesh when first asked for (and
    replaced as pins and keys are added)."""

    def __init__(self, parts: dict[str, TriMesh]) -> None:
        super().__init__()
        self.parts = parts

    def __missing__(self, name: str) -> m3d.Manifold:
        self[name] = solid = self.parts[name].to_manifold()
        return solid


def _mount(pins: list[Pin], keys: list[Pin], on_first: bool, p: m3d.Manifold, q: m3d.Manifold
           ) -> tuple[m3d.Manifold, m3d.Manifold, list[m3d.Manifold]]:
    """P and Q with a pair's pins (on P if `on_first`, else on Q) and keys, as `_place` made
    them, and the clearances."""
    cut = []
    for pin in pins:
        p, q, c = (_with_pin_on_p if on_first else _with_pin)(pin, p, q)
        cut.append(c)
    for key in keys:
        p, q, c = _with_key(key, p, q)
        cut.append(c)
    return p, q, cut


def _key(*parts: bytes) -> bytes:
    h = hashlib.blake2b(digest_size=16)
    for p in parts:
        h.update(p)
    return h.digest()


def pin_mold(parts: dict[str, TriMesh], pulls: dict[str, np.ndarray | None], order: list[str],
             cavity: MeshDistance, params: PinParams, assembly: AssemblyParams, memo: dict | None = None,
             plate: m3d.Manifold | None = None, bolted: Sequence[str] = ()) -> PinnedMold:
    """Pins for every pair of `parts` sharing a parting face (see the module docstring); `order`
    the removal order (parts not in it are locked), `cavity` the TBT gross shape's distance (the
    assembly's, built once per design), `plate` the core's plate (in place while the parts come
    off), `bolted` the parts the plate's bolts enter. `memo` (kept by the caller between runs) lets a pair whose parts did not change keep
    its pins (and its keys, where the parts still in place when it comes off did not change)."""
    # here, not at the top: s10_refine imports the design parameters, which hold PinParams
    from moldtools.core.steps.s10_refine import AssessmentCache

    t0 = time.perf_counter()
    memo = {} if memo is None else memo
    if memo.get("cavity") is not cavity:
        memo.clear()
        memo["cavity"] = cavity
    rank = {n: i for i, n in enumerate(list(order) + sorted(set(parts) - set(order)))}
    keys = {n: AssessmentCache.digest(m) for n, m in parts.items()}
    param_key = repr(params).encode()
    boxes = {n: m.bbox() for n, m in parts.items()}
    stand_out_mm = 2.0 * params.reach_mm + params.pin_length_mm
    distances: dict[str, MeshDistance] = {}
    solids = _Solids(parts)
    known_faces, known_pairs = memo.setdefault("faces", {}), memo.setdefault("pairs", {})
    # each pair's sites by its parts as cut and its pull: this run's kept for the next (an edit
    # loop in the workbench must not grow the memo with every plane position tried)
    known_sites, sites_now = memo.get(("sites", param_key), {}), {}
    # the solids of the last run and this one, by the keys of P and Q as their pairs' pins left them
    mounted, mounted_now = memo.get("mounted", {}), {}
    names = sorted(parts, key=rank.get)
    sizes = [params] + [s for s in [params.smaller()] if s is not None]
    pairs, clearances, warnings = [], [], []
    # each part's key as its pins, holes, keys and grooves are made: its mesh's and theirs, in order
    current = dict(keys)
    features: dict[str, list[tuple[bytes, tuple]]] = {n: [] for n in parts}  # (role and digest, box)
    for i, p in enumerate(names):
        for q in names[i + 1:]:
            if not boxes_near(boxes[p], boxes[q]):
                continue
            checkpoint()
            face = known_faces.get((keys[p], keys[q]))
            if face is None:
                if q not in distances:
                    distances[q] = MeshDistance(parts[q])
                face = known_faces[(keys[p], keys[q])] = shared_face(parts[p], distances[q])
            if face.area_mm2 < assembly.min_holding_face_mm2:
                continue  # they touch at an edge or a fold, not at a parting face
            d = pulls.get(p)
            locked = p not in order or q not in order
            lo, hi = np.minimum(*(boxes[n][0] for n in (p, q))), np.maximum(*(boxes[n][1] for n in (p, q)))
            # the pair's answer depends on the parts as cut and on the features earlier pairs put
            # on them in line with its face along d: every ray, wall, pin, key and sweep it tries
            # lies within `reach` of such a line (the features elsewhere change nothing it sees)
            near = []
            if d is not None:
                d = np.asarray(d, float)
                line = _line_meets(face.points, d, params.reach_mm)
                near = [role + f for n, role in ((p, b"P"), (q, b"Q")) for f, box in features[n] if line(box)]
            # the parts that come off after P and before Q (or before P: the check is
            # conservative) whose move along their pull could reach the pair's place
            crossing = [n for n in names if n not in (p, q) and rank[n] < rank[q] and n in order
                        and pulls.get(n) is not None and d is not None
                        and sweep_meets(*boxes[n], np.asarray(pulls[n], float), (lo, hi), stand_out_mm)]
            key = _key(keys[p], keys[q], b"" if d is None else d.tobytes(), param_key, *near,
                       *(b"crossing" + current[n] + np.asarray(pulls[n], float).tobytes() for n in crossing),
                       b"" if pulls.get(q) is None else b"leaves" + np.asarray(pulls[q], float).tobytes())
            # a key must also miss what is in place when P comes off: those parts as they are
            # now, where P and Q moved along P's pull could meet them at all (their boxes as
            # cut: a pin stands out of its part's by less than `reach`, a tilted pin's
            # footprint, and its length; the pins' moves check the final parts in full)
            others = tuple(n for n in names[i + 1:] if n != q and d is not None
                           and sweep_meets(lo, hi, d, boxes[n], stand_out_mm))
            done = known_pairs.get(key)
            # keys found among other parts in place, or beside another version of one their
            # sweeps came near, are found again
            if done is not None and done[-1] is not None and (
                    done[-1][0] != others or any(current.get(n) != k for n, k in done[-1][1].items())):
                done = None
            made = None
            if done is None:
                if d is None or params.pins_per_pair == 0:
                    reason = "none" if params.pins_per_pair == 0 else "pull"
                    done = ([], [], False, reason, None)
                else:
                    # any path through P and Q: their boxes, and what features stand out of them
                    far = float(np.linalg.norm(hi - lo)) + 2.0 * stand_out_mm + 1.0
                    consulted, reason, keyed = set(), "", False
                    # the full size first; the smaller pin only where that registers nothing
                    for size in sizes:
                        site_key = (keys[p], keys[q], d.tobytes(), size.pin_diameter_mm)
                        at = sites_now[site_key] = (known_sites.get(site_key)
                                                    or _PairSites.find(face, parts[p], d, cavity, size))
                        pins, pair_keys, on_first, why, *made, seen = _pin_pair(
                            at, solids[p], solids[q], d, cavity,
                            lambda: {n: (solids[n], solid_box(solids[n])) for n in others}
                            | ({PLATE: (plate, solid_box(plate))} if plate is not None else {}),
                            far, size, assembly, [(solids[n], np.asarray(pulls[n], float)) for n in crossing],
                            None if pulls.get(q) is None else (cavity.mesh.to_manifold(), np.asarray(pulls[q], float)))
                        consulted |= seen
                        keyed |= not pins
                        reason = reason or why  # why the full size did not fit, where it did not
                        if pins or pair_keys:
                            reason = why
                            break
                    # keys were tried (none of the pins of a size fitted): the answer holds for these parts in place
                    done = (pins, pair_keys, on_first, reason,
                            (others, {n: current[n] for n in consulted if n != PLATE}) if keyed else None)
                known_pairs[key] = done
            pins, pair_keys, on_first, reason, _ = done
            pairs.append(PairPins(p, q, face.area_mm2, list(pins), reason, locked, list(pair_keys), on_first))
            if pins or pair_keys:
                roles = (b"pin", b"hole") if on_first else (b"hole", b"pin")
                made_p = [(roles[0] + pin.digest(), pin.box()) for pin in pins] + [
                    (b"key" + k.digest(), k.box()) for k in pair_keys]
                made_q = [(roles[1] + pin.digest(), pin.box()) for pin in pins] + [
                    (b"groove" + k.digest(), k.box()) for k in pair_keys]
                after = (_key(current[p], *(f for f, _ in made_p)), _key(current[q], *(f for f, _ in made_q)))
                got = mounted.get(after) or mounted_now.get(after) or (
                    tuple(made) if made else _mount(pins, pair_keys, on_first, solids[p], solids[q]))
                mounted_now[after] = got
                solids[p], solids[q], cut = got
                clearances += cut
                features[p] += made_p
                features[q] += made_q
                current[p], current[q] = after
    memo["mounted"], memo[("sites", param_key)] = mounted_now, sites_now
    out = {}
    finals, finals_now = memo.get("finals", {}), {}
    for n, mesh in parts.items():
        if current[n] == keys[n]:
            out[n] = mesh
        else:
            if current[n] not in finals:
                finals[current[n]] = printable(n, TriMesh.from_manifold(solids[n]))
            out[n] = finals_now[current[n]] = finals[current[n]]
    memo["finals"] = finals_now  # what this run made: a plane edit keeps the parts it does not touch
    # one line for all of them (the reasons in full are in report.json["registration"])
    bare = [f"{p.first}-{p.then} ({_WHY[p.why][0]})" for p in pairs if not p.registered]
    if bare:
        warnings.append(f"pins: {len(bare)} of {len(pairs)} pairs of parts sharing a parting face are not registered "
                        f"(nothing keeps them from shifting sideways there; report.json registration says why): "
                        + ", ".join(bare))
    moves = check_pin_moves(pairs, out, pulls, order, assembly, plate)
    report = PinReport(pairs, moves, time.perf_counter() - t0, warnings,
                       sorted(set(bolted) & set(parts)))
    return PinnedMold(out, clearances, report)


def check_pin_moves(pairs: list[PairPins], parts: dict[str, TriMesh], pulls: dict[str, np.ndarray | None],
                    order: list[str], assembly: AssemblyParams, plate: m3d.Manifold | None = None) -> list[PinMove]:
    """Each pin swept past every part removed while its part is in place, over that part's travel
    along its pull (to where its box leaves the pin's), and each key (and each pin that stands on
    the part removed first) swept along its part's pull past every part still in place then and
    the core's `plate`: the volume they share. The sweep
    of a cylinder moved along a line is the hull of it and its moved copy: the check is exact,
    not sampled at travels."""
    moves = []
    solids = _Solids(parts)
    for pair in pairs:
        if pair.then not in order or pair.first not in order:
            continue  # a locked part's pins: no order to check them in
        checkpoint()
        for x in order[: order.index(pair.pin_part)]:
            d = pulls.get(x)
            if d is None:
                continue
            for k, pin in enumerate(pair.pins):
                travel, shared, hits = sweep_past(pin.solid(), np.asarray(d, float), solids[x], assembly)
                if travel > 0.0:
                    moves.append(PinMove(x, pair.pin_part, k, travel, shared, not hits))
        # P's own keys, and its pins where they stand on it, move with it past what stays
        carried = [(k, key, True) for k, key in enumerate(pair.keys)] + (
            [(k, pin, False) for k, pin in enumerate(pair.pins)] if pair.on_first else [])
        if carried:
            d = -np.asarray(pulls[pair.first], float)  # what stays moves the other way past them
            stay = [(x, solids[x]) for x in order[order.index(pair.first) + 1:]]
            for k, peg, is_key in carried:
                for x, other in stay + ([(PLATE, plate)] if plate is not None else []):
                    travel, shared, hits = sweep_past(peg.solid(), d, other, assembly)
                    if travel > 0.0:
                        moves.append(PinMove(pair.first, pair.first, k, travel, shared, not hits, x, is_key))
    return moves
