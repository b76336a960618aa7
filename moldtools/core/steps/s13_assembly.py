"""Can the mold be taken apart? (paper 3.3.2, made automatic; ARCHITECTURE "Mold parts must
come apart"): the blocking graph of the rigid parts along their pulls, and a removal order.

The demolding check (s11) moves each part alone past the compliant silicone. Mold parts are
rigid against each other and against the core's plate (it sits in the body's recess while
the cast is demolded; the rest of the core is inside the silicone, a wall away from every
part): a part moved along its pull must not run into anything still in place.
For each part, moved along its pull to where its box leaves every other box, the overlap with
each other part and with the core is measured at travels of 0.25 mm doubling up to there
(and at the end): part j blocks part i if they share more than `overlap_mm3` at one of them.
A thin obstacle wholly between two sampled travels is not seen (a limit of the sampling;
travels 0.25, 0.5, 1, 2 ... mm catch anything at least as deep as the next gap).

Then the order: remove every part nothing still in place blocks, again and again; the core
stays to the end. Parts left when nothing more comes free are locked (a cycle, or the core
in the way): there is no order, and the design needs other cuts or pulls.

This step only reports (`report.json["assembly"]`, and a warning per locked part); it does not
yet change the cuts or pulls when no order exists.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from moldtools.core.params import check_numbers


@dataclass
class AssemblyParams:
    """overlap_mm3: the shared volume that counts as running into a rigid neighbour: well
    above the booleans' rounding (~1e-9 mm3) and below the least real interference (a 0.1 mm
    sliver of a 1 mm2 contact); first_travel_mm: the first travel sampled (then doubled)."""

    overlap_mm3: float = 0.01
    first_travel_mm: float = 0.25

    def validate(self) -> None:
        check_numbers(self, "assembly", positive=("overlap_mm3", "first_travel_mm"))


@dataclass
class Blocking:
    part: str
    by: str
    travel_mm: float
    overlap_mm3: float

    def to_dict(self) -> dict:
        return {"part": self.part, "by": self.by, "travel_mm": round(self.travel_mm, 3),
                "overlap_mm3": float(f"{self.overlap_mm3:.3g}")}


@dataclass
class AssemblyReport:
    """order: part names in removal order (as far as one exists); locked: the parts that never
    come free; blocking: every (part, obstacle) pair found, at its first blocking travel."""

    order: list[str]
    locked: list[str]
    blocking: list[Blocking]
    time_s: float
    warnings: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.locked

    def to_dict(self) -> dict:
        return {"passed": self.passed, "order": self.order, "locked": self.locked,
                "blocking": [b.to_dict() for b in self.blocking], "time_s": round(self.time_s, 3)}


def _box(solid) -> tuple[np.ndarray, np.ndarray]:
    b = np.asarray(solid.bounding_box(), float)
    return b[:3], b[3:]


def _apart_travel(lo: np.ndarray, hi: np.ndarray, d: np.ndarray, others: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """The travel along unit d after which the box [lo, hi] meets none of the other boxes."""
    far = 0.0
    for olo, ohi in others:
        # the moving box meets the other while, on every axis with d != 0, the intervals overlap
        t_end = np.inf
        for k in range(3):
            if abs(d[k]) < 1e-12:
                continue
            # lo + t d < ohi and hi + t d > olo on this axis: t < (ohi - lo)/d for d>0 ...
            t_end = min(t_end, ((ohi[k] - lo[k]) / d[k]) if d[k] > 0 else ((olo[k] - hi[k]) / d[k]))
        far = max(far, t_end if np.isfinite(t_end) else 0.0)
    return max(far, 0.0)


def _travels(first: float, end: float) -> list[float]:
    out, t = [], first
    while t < end:
        out.append(t)
        t *= 2.0
    return out + [end] if end > 0 else out


def _first_block(solid, d: np.ndarray, box: tuple, other, other_box: tuple, travels: list[float],
                 overlap_mm3: float) -> tuple[float, float] | None:
    """(travel, shared mm3) at the first sampled travel where `solid` moved along d runs into
    `other`, or None."""
    (lo, hi), (olo, ohi) = box, other_box
    for t in travels:
        if np.any(hi + t * d < olo) or np.any(ohi < lo + t * d):
            continue
        v = (solid.translate(tuple(float(c) for c in t * d)) ^ other).volume()
        if v > overlap_mm3:
            return t, v
    return None


def assembly_order(parts: dict[str, object], pulls: dict[str, np.ndarray | None], core=None,
                   params: AssemblyParams = AssemblyParams(), keys: dict[str, bytes] | None = None,
                   memo: dict | None = None) -> AssemblyReport:
    """The blocking graph and removal order of manifold3d part solids along their pulls (a
    part without a pull is locked); `core` (a manifold3d solid: the core's plate, its part
    the parts can touch) stays in place throughout.
    `keys` (a content digest per solid, "core" included) and `memo` let a later call reuse
    every pair whose two solids, pull and sampled travels are the same (a plane edit)."""
    import time

    params.validate()
    t0 = time.perf_counter()
    memo = {} if memo is None else memo
    obstacles = dict(parts) | ({"core": core} if core is not None else {})
    boxes = {n: _box(s) for n, s in obstacles.items()}
    blocked_by: dict[str, set[str]] = {}
    blocking: list[Blocking] = []
    for name, solid in parts.items():
        d = pulls.get(name)
        if d is None:  # it cannot move at all: locked (the checks report why)
            continue
        d = np.asarray(d, float) / np.linalg.norm(d)
        others = [n for n in obstacles if n != name]
        travels = _travels(params.first_travel_mm, _apart_travel(*boxes[name], d, [boxes[n] for n in others]))
        found: set[str] = set()
        for other in others:
            key = None if keys is None else (keys[name], tuple(d), keys[other], tuple(travels), params.overlap_mm3)
            if key is None or key not in memo:
                hit = _first_block(solid, d, boxes[name], obstacles[other], boxes[other], travels, params.overlap_mm3)
                if key is not None:
                    memo[key] = hit
            else:
                hit = memo[key]
            if hit is not None:
                found.add(other)
                blocking.append(Blocking(name, other, *hit))
        blocked_by[name] = found
    order: list[str] = []
    left = set(parts)
    while True:
        # free: it can move, and nothing still in place (the other parts left, the core) blocks it
        free = sorted(n for n in left if n in blocked_by and not blocked_by[n] & ((left - {n}) | {"core"}))
        if not free:
            break
        order += free
        left -= set(free)
    locked = sorted(left)
    warnings = [f"assembly: part {n} cannot be taken off: it has no pull direction" if n not in blocked_by else
                f"assembly: part {n} cannot be taken off: along its pull it runs into "
                f"{', '.join(sorted(blocked_by[n] & (left | {'core'})))}" for n in locked]
    return AssemblyReport(order, locked, blocking, time.perf_counter() - t0, warnings)
