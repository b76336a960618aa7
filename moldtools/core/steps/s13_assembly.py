"""Can the mold be taken apart? (paper 3.3.2, made automatic; ARCHITECTURE "Mold parts must
come apart"): the geometry of rigid parts moved past each other, and the assembly report.
The removal order and the pulls it needs are searched in `s13_disassembly`.

The demolding check (s11) moves each part alone past the compliant silicone. Mold parts are
rigid against each other and against the core's plate (it sits in the body's recess while
the cast is demolded; the rest of the core is inside the silicone, a wall away from every
part): a part moved along its pull must not run into anything still in place.
A part moved along its pull is checked against each obstacle at travels of 0.25 mm doubling
while its box meets the obstacle's: the obstacle blocks it if they share more than
`overlap_mm3` at one of them (`first_block`). Where two parts touch,
the faces that press on a neighbour (`contact_normals`) are rows of the pull LP (s09).
A thin obstacle wholly between two sampled travels is not seen (a limit of the sampling;
travels 0.25, 0.5, 1, 2 ... mm catch anything at least as deep as the next gap).

Parts left when nothing more comes free are locked (a cycle, or the core in the way): there is
no order, and the design needs other cuts. Reported (`report.json["assembly"]`, a warning per
locked part); the cuts are not yet redone where no order exists.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from moldtools.core.params import check_numbers


@dataclass
class AssemblyParams:
    """overlap_mm3: the least shared volume that counts as running into a rigid neighbour: well
    above the booleans' rounding (~1e-9 mm3) and below the least real interference (a 0.1 mm
    sliver of a 1 mm2 contact); first_travel_mm: the first travel sampled (then doubled)."""

    overlap_mm3: float = 0.01
    first_travel_mm: float = 0.25
    # interference_mm: a shared layer thinner than this is not running into the other part:
    # the pin allowance the issue gives for the Fortus 450mc (0.1 mm), within the printer's own
    # accuracy (+-0.127 mm); min_holding_face_mm2: a direction of contact faces smaller than this in
    # all is no row of the pull LP: the square of the Fortus T16 tip's road (0.508 mm), the least
    # patch the printer makes a face of (on the sample at 60k and 200k, 0.1 to 2 mm2 give the
    # same order: the folds it drops are 0.01-0.6 mm2)
    interference_mm: float = 0.1
    min_holding_face_mm2: float = 0.25

    def validate(self) -> None:
        check_numbers(self, "assembly", positive=("overlap_mm3", "first_travel_mm", "interference_mm"),
                      non_negative=("min_holding_face_mm2",))


@dataclass
class Blocking:
    part: str
    by: str
    travel_mm: float
    overlap_mm3: float
    at: np.ndarray  # the centre of the shared volume's box, where the part starts (mm)

    def to_dict(self) -> dict:
        return {"part": self.part, "by": self.by, "travel_mm": round(self.travel_mm, 3),
                "overlap_mm3": float(f"{self.overlap_mm3:.3g}"), "at_mm": np.round(self.at, 2).tolist()}


@dataclass
class AssemblyReport:
    """order: part names in removal order (as far as one exists); locked: the parts that never
    come free; blocking: every (part, obstacle) pair found, at its first blocking travel.
    `held_at`/`tried`: where each locked part is held and the approaches it failed on, for
    the cuts that free it (`s13_unlock`)."""

    order: list[str]
    locked: list[str]
    blocking: list[Blocking]
    time_s: float
    warnings: list[str] = field(default_factory=list)
    held_at: dict[str, np.ndarray] = field(default_factory=dict)  # where each locked part is held
    tried: dict[str, list[np.ndarray]] = field(default_factory=dict)  # its failed approaches (points)
    held_pulls: dict = field(default_factory=dict, repr=False)  # the pull it tried last (a PullResult)

    @property
    def passed(self) -> bool:
        return not self.locked

    @property
    def failures(self) -> list[str]:
        """The warning of each locked part (what holds it), as a failed check."""
        return [w for w in self.warnings if any(w.startswith(f"assembly: part {n} ") for n in self.locked)]

    def to_dict(self) -> dict:
        return {"passed": self.passed, "order": self.order, "locked": self.locked,
                "why": {n: next((w for w in self.warnings if f"part {n} " in w), "") for n in self.locked},
                "held_at_mm": {n: np.round(p, 2).tolist() for n, p in self.held_at.items()},
                "blocking": [b.to_dict() for b in self.blocking], "time_s": round(self.time_s, 3)}


PLATE = "core"  # the obstacle name of the core's plate in the reports (it is the core's rigid part)


def solid_box(solid) -> tuple[np.ndarray, np.ndarray]:
    b = np.asarray(solid.bounding_box(), float)
    return b[:3], b[3:]


def boxes_near(a: tuple, b: tuple, tol: float = 1e-2) -> bool:
    """Whether boxes (lo, hi) a and b overlap or come within `tol` of each other."""
    return bool(np.all(a[0] <= b[1] + tol) and np.all(b[0] <= a[1] + tol))


def apart_travel(lo: np.ndarray, hi: np.ndarray, d: np.ndarray, others: list[tuple[np.ndarray, np.ndarray]]) -> float:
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


def sweep_meets(lo: np.ndarray, hi: np.ndarray, d: np.ndarray, other: tuple[np.ndarray, np.ndarray],
                tol: float = 1e-2) -> bool:
    """Whether the box [lo, hi] moved along d (any travel >= 0) comes within `tol` of the box
    `other`: on every axis the travels where their intervals overlap, intersected."""
    t_lo, t_hi = 0.0, np.inf
    for k in range(3):
        gap_lo, gap_hi = other[0][k] - tol - hi[k], other[1][k] + tol - lo[k]  # d_k t must lie between
        if abs(d[k]) < 1e-12:
            if gap_lo > 0.0 or gap_hi < 0.0:
                return False
            continue
        a, b = sorted((gap_lo / d[k], gap_hi / d[k]))
        t_lo, t_hi = max(t_lo, a), min(t_hi, b)
    return t_lo <= t_hi


def sampled_travels(first: float, end: float) -> list[float]:
    out, t = [], first
    while t < end:
        out.append(t)
        t *= 2.0
    return out + [end] if end > 0 else out


def first_block(solid, d: np.ndarray, box: tuple, other, other_box: tuple, travels: list[float],
                params: "AssemblyParams") -> tuple[float, float, np.ndarray] | None:
    """(travel, shared mm3, where: the shared volume's box centre moved back by the travel) at
    the first sampled travel where `solid` moved along d runs into `other`, or None. Running into means sharing more than `overlap_mm3`, in a layer thicker
    than `interference_mm` (twice the shared volume over its surface area: the thickness of a
    thin layer): a face pressed into the other grows a layer as the travel grows, a texture of
    the surface (a fold of the parting surface a few 0.01 mm high) does not."""
    (lo, hi), (olo, ohi) = box, other_box
    for t in travels:
        if np.any(hi + t * d < olo) or np.any(ohi < lo + t * d):
            continue
        shared = solid.translate(tuple(float(c) for c in t * d)) ^ other
        v = interference(shared, params)
        if v:
            slo, shi = solid_box(shared)
            return t, v, 0.5 * (slo + shi) - t * d
    return None


def interference(shared, params: AssemblyParams) -> float:
    """The volume of `shared` (a manifold3d solid: what two solids have in common) if it counts
    as one running into the other (see `first_block`), else 0."""
    v = shared.volume()
    if v > params.overlap_mm3 and 2.0 * v / max(shared.surface_area(), 1e-300) > params.interference_mm:
        return v
    return 0.0


# A face of a part presses on a neighbour if its centroid is this close to the neighbour's
# surface: both sides of a plane cut come from one boolean (~1e-6 mm apart), but where the
# cutting mesh and the cleaning meet, faces of two parts lie up to a few 0.01 mm apart, and a
# printed gap under a layer (the Fortus 450mc's finest is 0.127 mm) is closed in print anyway
_CONTACT_TOL_MM = 0.1
# contact faces smaller than this (mm2) are not rows: slivers the float32 snap tilts at random,
# far below what the printer makes (a 0.03 mm square; the Fortus road is 0.25 mm wide)
_CONTACT_MIN_AREA_MM2 = 1e-3
# normals this close (a cosine step: ~2 deg) face one way for `min_area_mm2`
_COARSE_NORMAL = 0.035


def contact_faces(part, obstacle_distance, tol_mm: float = _CONTACT_TOL_MM) -> np.ndarray:
    """Indices of `part`'s faces (a TriMesh) that lie on an obstacle's surface (its
    MeshDistance) facing it: centroid within `tol_mm` of it, normals opposed, and not a sliver
    (`_CONTACT_MIN_AREA_MM2`). Together they are the face the two share (a parting face)."""
    lo, hi = obstacle_distance.mesh.bbox()
    centroids = part.triangles.mean(axis=1)
    area = part.face_areas()
    near = np.flatnonzero(np.all((centroids >= lo - tol_mm) & (centroids <= hi + tol_mm), axis=1)
                          & (area >= _CONTACT_MIN_AREA_MM2))
    if len(near) == 0:
        return near
    dist, _, face, code = obstacle_distance.query(centroids[near], upper_bound=tol_mm * 2)
    on = dist <= tol_mm
    n_part = part.face_normals()[near[on]]
    # the obstacle's normal at its closest feature, not at the face the search returned: at
    # an edge or corner two faces tie, and rounding (e.g. the scanner's coordinates) picks one
    n_obst = obstacle_distance.feature_normals(face[on], code[on])
    cos = np.einsum("ij,ij->i", n_part, n_obst) / np.maximum(np.linalg.norm(n_obst, axis=1), 1e-300)
    return near[on][cos < -0.5]


def contact_normals(part, obstacle_distance, min_area_mm2: float = 0.25, tol_mm: float = _CONTACT_TOL_MM) -> np.ndarray:
    """Unit outward normals of `part`'s faces (a TriMesh) that lie on an obstacle's surface
    (`obstacle_distance`: its MeshDistance) facing it: the faces a rigid neighbour presses on,
    so the part may not move along any d with n . d > 0. Equal normals (a planar parting
    face) are one row; a direction only a patch under `min_area_mm2` faces is none. Not smoothed, unlike the cavity facets (s09): averaging blends a planar
    parting face into its curved neighbour's normals at their edge, rows no motion clears (on
    the sample at 60k, 0.3-1 mm of smoothing left 9-10 parts locked instead of 5)."""
    faces = contact_faces(part, obstacle_distance, tol_mm)
    if len(faces) == 0:
        return np.zeros((0, 3))
    facing, facing_area = part.face_normals()[faces], part.face_areas()[faces]
    # a direction (to ~2 deg) only a patch smaller than min_area_mm2 faces is no row: the
    # folds where the parting surface meets the cavity (0.01-0.1 mm high, on the sample) are not
    # a face that holds a part; the move itself is still checked on the solids (`first_block`)
    _, coarse = np.unique(np.round(facing / _COARSE_NORMAL).astype(np.int64), axis=0, return_inverse=True)
    coarse = coarse.ravel()
    held = np.bincount(coarse, weights=facing_area)[coarse] >= min_area_mm2
    facing = facing[held]
    if len(facing) == 0:
        return np.zeros((0, 3))
    # one row per distinct normal (to 1e-4, below RIGID_TOL): a planar face is one row
    _, first = np.unique(np.round(facing / 1e-4).astype(np.int64), axis=0, return_index=True)
    return facing[np.sort(first)]
