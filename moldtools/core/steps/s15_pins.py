"""Registration pins (paper 3.3.2): every pair of mold parts that share a parting face is
located by pins integrated in one part, standing in through holes in the other.

For parts P and Q sharing a face, P removed before Q (the assembly's order; locked parts
after every part in it, by name), the pin's axis is P's pull d: P slides off a pin that stands
on Q, so the pins never lock the mold. The pin (`pin_diameter_mm`, reaching `pin_length_mm`
into P all round) is unioned onto Q, its base sunk into Q; the hole (the pin's radius plus
`allowance_mm`) runs from the face along d through P to P's outside (a through hole: the
support material comes out of it). A site on the face (`s15_pin_sites`) is kept when, on the
solids, the hole with `pin_wall_mm` around it lies in P (past the face's tilt) and in P or Q
near the face: so the wall holds from the cavity, the other parts, the plate, the bolts'
holes, the vents and the outside. Up to `pins_per_pair` pins a pair, the first where it has
most room, each next one as far from those placed as the face allows.

The check: each pin, moved with its part Q, is swept (its convex hull with itself moved) past
every part removed before Q, over that part's full travel along its pull: no shared volume
(as `s13_assembly.interference` counts it). For P this is the hole sliding off the pin.

A pair whose parts did not change is pinned as before (by content digest; plane edits).
"""

from __future__ import annotations

import hashlib
import math
import time
from collections import Counter
from dataclasses import dataclass, field

import manifold3d as m3d
import numpy as np

from moldtools.core.cancel import checkpoint
from moldtools.core.errors import InputError
from moldtools.core.geometry.distance import MeshDistance
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.printable import printable
from moldtools.core.geometry.solids import cylinder
from moldtools.core.params import check_numbers
from moldtools.core.steps.s13_assembly import AssemblyParams, apart_travel, boxes_near, interference, solid_box
from moldtools.core.steps.s15_pin_sites import SharedFace, Site, pin_sites, shared_face

# the pin's base is sunk this far into Q below the face, and the hole starts this far below it
# and ends this far past P's outside: no face of a cutter coincides with a face it cuts (as
# the plate's cutters, s12)
_PROUD_MM = 0.5
# sites tried on the solids (booleans) for each pin before the pair is given up: the sites come best
# first, so a face whose best ones fail is one the pin does not fit (measured on the sample:
# the pins placed were found within the first 3 tries)
_TRIES = 12
# reasons `_fit` finds with one ray through P (microseconds): they do not count as tries
_BY_RAY = ("exit", "thin")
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
    "room": ("no room", "no room for another pin with the walls apart"),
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
    twice its diameter (steeper, the pair is reported as not registered)."""

    pin_diameter_mm: float = 3.0
    pin_length_mm: float = 4.0
    allowance_mm: float = 0.1
    pin_wall_mm: float = 1.5
    pins_per_pair: int = 2
    pin_max_tilt_deg: float = 60.0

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

    def validate(self) -> None:
        check_numbers(self, "pins", positive=("pin_diameter_mm", "pin_length_mm", "pin_wall_mm"),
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

    def solid(self) -> m3d.Manifold:
        return cylinder(self.point + self.base_mm * self.axis, self.axis, self.tip_mm - self.base_mm, self.radius_mm)

    def hole(self) -> m3d.Manifold:
        return cylinder(self.point + self.hole_from_mm * self.axis, self.axis, self.hole_to_mm - self.hole_from_mm,
                        self.hole_radius_mm)

    def to_dict(self) -> dict:
        return {"point_mm": [round(float(c), 4) for c in self.point],
                "pin_mm": [round(self.base_mm, 3), round(self.tip_mm, 3)],
                "hole_mm": [round(self.hole_from_mm, 3), round(self.hole_to_mm, 3)]}


@dataclass
class PairPins:
    """The pins of one pair: their holes in `hole_in` (P, removed first), standing on `pin_on`
    (Q); the shared face's area; why it has fewer pins than asked (empty: as asked; `reason`
    says it of P); whether a part of it is locked (its pins then follow the pull it has)."""

    hole_in: str
    pin_on: str
    face_mm2: float
    pins: list[Pin] = field(default_factory=list)
    why: str = ""  # a key of _WHY
    locked: bool = False

    @property
    def reason(self) -> str:
        return _WHY[self.why][1] if self.why else ""

    @property
    def parts(self) -> list[str]:
        return [self.hole_in, self.pin_on]

    def to_dict(self, diameter_mm: float) -> dict:
        out = {"parts": self.parts, "pin_on": self.pin_on, "hole_in": self.hole_in,
               "axis": [round(float(c), 6) for c in self.pins[0].axis] if self.pins else None,
               "points": [p.to_dict()["point_mm"] for p in self.pins], "diameter": diameter_mm,
               "pins": [p.to_dict() for p in self.pins], "face_mm2": round(self.face_mm2, 2)}
        if self.reason:
            out["note" if self.pins else "reason"] = self.reason
        if self.locked:
            out["locked"] = ("a part of this pair has no removal order: its pins follow the pull it has, to be "
                             "checked again once the mold comes apart")
        return out


@dataclass
class PinMove:
    """A part's move along its pull past a pin of a part still in place: travel and shared volume."""

    part: str
    pin_on: str
    pin: int
    travel_mm: float
    overlap_mm3: float
    passed: bool

    def to_dict(self) -> dict:
        return {"part": self.part, "pin_on": self.pin_on, "pin": self.pin, "travel_mm": round(self.travel_mm, 3),
                "overlap_mm3": float(f"{self.overlap_mm3:.3g}"), "passed": self.passed}


@dataclass
class PinReport:
    """Every pair sharing a parting face with its pins (or why none), and the moves checked."""

    pairs: list[PairPins]
    moves: list[PinMove]
    diameter_mm: float
    time_s: float
    warnings: list[str] = field(default_factory=list)

    @property
    def registered(self) -> list[PairPins]:
        return [p for p in self.pairs if p.pins]

    @property
    def unregistered(self) -> list[PairPins]:
        return [p for p in self.pairs if not p.pins]

    @property
    def failures(self) -> list[str]:
        return [f"pins: part {m.part} moved along its pull runs into pin {m.pin} of part {m.pin_on} "
                f"({m.overlap_mm3:.3g} mm3 at {m.travel_mm:.1f} mm)" for m in self.moves if not m.passed]

    def pins_list(self) -> list[dict]:
        """`report.json["pins"]`: one entry per registered pair."""
        return [p.to_dict(self.diameter_mm) for p in self.registered]

    def to_dict(self) -> dict:
        """`report.json["registration"]`: counts, the pairs not registered and why, the moves."""
        return {"passed": not self.failures, "pairs": len(self.pairs), "registered": len(self.registered),
                "pins": sum(len(p.pins) for p in self.pairs),
                "unregistered": [{"parts": p.parts, "face_mm2": round(p.face_mm2, 2), "reason": p.reason}
                                 for p in self.unregistered],
                "moves_checked": len(self.moves), "worst_overlap_mm3": float(f"{max((m.overlap_mm3 for m in self.moves), default=0.0):.3g}"),
                "failures": self.failures, "time_s": round(self.time_s, 3)}

    def summary(self) -> str:
        """One line: how many pairs are registered, how many not and why."""
        why = Counter(_WHY[p.why][0] for p in self.unregistered)
        text = f"pins: {len(self.registered)} pairs registered ({sum(len(p.pins) for p in self.pairs)} pins)"
        return text + (f", {len(self.unregistered)} not (" + ", ".join(f"{n} {w}" for w, n in why.most_common()) + ")"
                       if why else ", every pair sharing a face")


@dataclass
class PinnedMold:
    """The parts with pins and holes (a part without any: the same object), the clearances
    (hole less pin: what the parts no longer fill), and the report."""

    parts: dict[str, TriMesh]
    clearances: list[m3d.Manifold]
    report: PinReport


def _fit(site: Site, p_solid: m3d.Manifold, both: m3d.Manifold, d: np.ndarray, far: float, params: PinParams,
         assembly: AssemblyParams) -> Pin | str:
    """The pin at `site` if it fits P (`p_solid`) and P with Q (`both`), else why not; `far`
    bounds any path through P (its box's diagonal and more)."""
    r, rh, reach = params.radius_mm, params.hole_radius_mm, params.reach_mm
    tan = math.sqrt(max(1.0 - site.cos_tilt**2, 0.0)) / site.cos_tilt
    inside = 1e-3  # the ray starts just inside P: its first crossing is where it leaves P
    hits = p_solid.ray_cast(tuple(site.point + inside * d), tuple(site.point + far * d))
    out = next((h for h in hits if h.crossing < 0), None)
    if out is None:
        return "exit"
    t_exit = inside + out.distance * (far - inside)
    cos_exit = float(np.asarray(out.normal) @ d)
    if cos_exit < math.cos(math.radians(params.pin_max_tilt_deg)):
        return "exit"
    tan_exit = math.sqrt(max(1.0 - cos_exit**2, 0.0)) / cos_exit
    tip = r * tan + params.pin_length_mm  # L into P all round the tilted face
    wall_to = t_exit - reach * tan_exit  # the wall's whole circle is still in P there
    if wall_to < tip + params.allowance_mm:
        return "thin"
    sunk = reach * tan + _PROUD_MM
    fat = cylinder(site.point - sunk * d, d, wall_to + sunk, reach)
    if interference(fat - both, assembly):
        return "wall"
    shaft_from = reach * tan  # past the face all round: the wall is P's own
    if interference(cylinder(site.point + shaft_from * d, d, wall_to - shaft_from, reach) - p_solid, assembly):
        return "wall"
    pin = Pin(site.point, d, -(r * tan + _PROUD_MM), tip, -(rh * tan + _PROUD_MM), t_exit + rh * tan_exit + _PROUD_MM,
              r, rh)
    # P slides off it: where the face is not flat under the pin (a ridge of Q), P's own
    # material beside the pin's base would run into it
    if sweep_past(pin.solid(), d, p_solid - pin.hole(), assembly)[1] > _SLIDE_MM3:
        return "slide"
    return pin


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


def _pin_pair(face: SharedFace, p_mesh: TriMesh, p_solid: m3d.Manifold, q_solid: m3d.Manifold, d: np.ndarray,
              cavity: MeshDistance, params: PinParams, assembly: AssemblyParams
              ) -> tuple[list[Pin], str, m3d.Manifold, m3d.Manifold, list[m3d.Manifold]]:
    """Pins for one pair: (pins, why fewer than asked (a key of `_WHY`), P with the holes, Q with
    the pins, the clearances)."""
    sites, ruled_out = pin_sites(p_mesh, face, d, cavity, params.reach_mm,
                                 math.cos(math.radians(params.pin_max_tilt_deg)))
    if not sites:
        worst = max(ruled_out, key=ruled_out.get) if ruled_out else "edge"
        return [], worst, p_solid, q_solid, []
    pins: list[Pin] = []
    clearances: list[m3d.Manifold] = []
    why: Counter = Counter()
    both = p_solid + q_solid
    lo, hi = solid_box(p_solid)  # the holes only take from P: its first box bounds every ray
    far = float(np.linalg.norm(hi - lo)) + 1.0
    while len(pins) < params.pins_per_pair:
        checkpoint()
        pin, tries = None, 0
        for site in _candidates(sites, pins, 2.0 * params.reach_mm):
            fitted = _fit(site, p_solid, both, d, far, params, assembly)
            if isinstance(fitted, Pin):
                pin = fitted
                break
            why[fitted] += 1
            tries += fitted not in _BY_RAY
            if tries == _TRIES:
                break
        if pin is None:
            break
        peg, hole = pin.solid(), pin.hole()
        clearances.append((p_solid ^ hole) - peg)
        p_solid, q_solid = p_solid - hole, q_solid + peg
        both = p_solid + q_solid
        pins.append(pin)
    reason = ""
    if len(pins) < params.pins_per_pair:
        reason = why.most_common(1)[0][0] if why else "room"
    return pins, reason, p_solid, q_solid, clearances


def _key(*parts: bytes) -> bytes:
    h = hashlib.blake2b(digest_size=16)
    for p in parts:
        h.update(p)
    return h.digest()


def pin_mold(parts: dict[str, TriMesh], pulls: dict[str, np.ndarray | None], order: list[str],
             cavity: MeshDistance, params: PinParams, assembly: AssemblyParams, memo: dict | None = None
             ) -> PinnedMold:
    """Pins for every pair of `parts` sharing a parting face (see the module docstring); `order`
    the removal order (parts not in it are locked), `cavity` the TBT gross shape's distance (the
    assembly's, built once per design). `memo` (kept by the caller between runs) lets a pair
    whose parts did not change keep its pins."""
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
    distances: dict[str, MeshDistance] = {}
    solids: dict[str, m3d.Manifold] = {}
    known_faces, known_pairs = memo.setdefault("faces", {}), memo.setdefault("pairs", {})
    names = sorted(parts, key=rank.get)
    pairs, clearances, warnings = [], [], []
    current = dict(keys)  # each part's key as its pins and holes are made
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
            key = _key(current[p], current[q], b"" if d is None else np.asarray(d, float).tobytes(), param_key)
            done = known_pairs.get(key)
            if done is None:
                if d is None or params.pins_per_pair == 0:
                    reason = "none" if params.pins_per_pair == 0 else "pull"
                    done = ([], reason, None, None, [])
                else:
                    for n in (p, q):
                        if n not in solids:
                            solids[n] = parts[n].to_manifold()
                    done = _pin_pair(face, parts[p], solids[p], solids[q], np.asarray(d, float), cavity, params, assembly)
                known_pairs[key] = done
            pins, reason, p_after, q_after, cut = done
            pairs.append(PairPins(p, q, face.area_mm2, list(pins), reason, locked))
            if pins:
                solids[p], solids[q] = p_after, q_after
                current[p], current[q] = _key(key, b"hole"), _key(key, b"pin")
                clearances += cut
    out = {}
    finals = memo.setdefault("finals", {})
    for n, mesh in parts.items():
        if current[n] == keys[n]:
            out[n] = mesh
        else:
            if current[n] not in finals:
                finals[current[n]] = printable(n, TriMesh.from_manifold(solids[n]))
            out[n] = finals[current[n]]
    # one line for all of them (the reasons in full are in report.json["registration"])
    bare = [f"{p.hole_in}-{p.pin_on} ({_WHY[p.why][0]})" for p in pairs if not p.pins]
    if bare:
        warnings.append(f"pins: {len(bare)} of {len(pairs)} pairs of parts sharing a parting face are not registered "
                        f"(nothing keeps them from shifting sideways there; report.json registration says why): "
                        + ", ".join(bare))
    moves = check_pin_moves(pairs, out, pulls, order, assembly)
    report = PinReport(pairs, moves, params.pin_diameter_mm, time.perf_counter() - t0, warnings)
    return PinnedMold(out, clearances, report)


def check_pin_moves(pairs: list[PairPins], parts: dict[str, TriMesh], pulls: dict[str, np.ndarray | None],
                    order: list[str], assembly: AssemblyParams) -> list[PinMove]:
    """Each pin swept past every part removed while its part is in place, over that part's travel
    along its pull (to where its box leaves the pin's): the volume they share. The sweep of a
    cylinder moved along a line is the hull of it and its moved copy: the check is exact, not
    sampled at travels."""
    moves = []
    solids: dict[str, m3d.Manifold] = {}
    for pair in pairs:
        if not pair.pins or pair.pin_on not in order:
            continue  # a locked part's pins: no order to check them in
        checkpoint()
        for x in order[: order.index(pair.pin_on)]:
            d = pulls.get(x)
            if d is None:
                continue
            for k, pin in enumerate(pair.pins):
                if x not in solids:
                    solids[x] = parts[x].to_manifold()
                travel, shared, hits = sweep_past(pin.solid(), np.asarray(d, float), solids[x], assembly)
                if travel > 0.0:
                    moves.append(PinMove(x, pair.pin_on, k, travel, shared, not hits))
    return moves
