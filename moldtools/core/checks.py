"""Checks the design runs on itself (issue 3; paper 3.3.2 "assembly check"; ARCHITECTURE.md).

(a) Volumes: the parts plus the cavity fill the body (box minus the core-plate pocket):
    |sum(parts) + vol(cavity in it) - vol(it)| / vol(it) <= 1e-4; the parts are pairwise
    disjoint, leave no gap and do not intrude into the cavity (manifold3d booleans).
(b) Walls: no part comes closer than wall - 0.05 mm to the lumen.
(c) Demoldability, the truth behind the pull cones: each part, moved along its pull
    direction until it is past the cast, never comes closer to the lumen than Eq. 1's
    0.8 mm (the cast compressed to the paper's limit), within 0.05 mm.

Distances are exact (`moldtools.core.distance.MeshDistance`, a compiled BVH: ~10 us a point
at 2 mm from the lumen on an idle core, measured; a KD-tree over 0.1 mm lumen samples was no
faster at that distance and only approximate). Parts are sampled at the corners of their
faces refined to edges of at most about 2 x `sample_mm` (manifold3d `refine_to_length`,
which leaves the surface unchanged; marching-cubes faces are finer already). A face's
interior can be closer to the smooth lumen than its corners by about h^2 / (8 R) (h its
size, R the distance): < 0.02 mm on the cavity, ~0.06 mm on a 1 mm face at 0.75 mm.

(c) as ray marching. A point x of the part, moved by s along d, meets the compressed cast iff
the ray x + s d (s >= 0) passes within 0.8 mm of the lumen. Distance is 1-Lipschitz along
the ray, so from clearance c the point can move c - limit without crossing the limit (sphere
tracing); steps never go below `min_step_mm` near grazing, so a dip below the limit between
two steps is missed by at most min_step_mm / 2. A ray is traced only while a lumen sample within
limit + `report_band_mm` across d lies ahead of it along d (a grid of the cast's top across
d); so the reported minimum is exact whenever it is below limit + report_band_mm (a larger
figure is the least clearance of the traced rays; the part's start is the walls check's). A failing ray stops at its first step below the
limit: for a failed part the reported clearance is that first failing one.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import maximum_filter
from scipy.spatial import cKDTree

from moldtools.core.distance import MeshDistance
from moldtools.core.errors import GeometryError
from moldtools.core.mesh import TriMesh
from moldtools.core.parts import boxes_touch


@dataclass
class ChecksParams:
    """wall_mm/wall_tol_mm: (b); compression_mm: Eq. 1's 0.8 mm, the closest a pulled part
    may come to the lumen, demold_tol_mm its tolerance; volume_rel_tol: (a); sample_mm: part
    face sampling; min_step_mm: smallest step of the pull; report_band_mm: approaches up to
    this much above the limit are traced and reported exactly."""

    wall_mm: float = 2.0
    wall_tol_mm: float = 0.05
    compression_mm: float = 0.8
    demold_tol_mm: float = 0.05
    volume_rel_tol: float = 1e-4
    sample_mm: float = 0.5
    min_step_mm: float = 0.05
    report_band_mm: float = 0.5


def _r3(p) -> list[float]:
    return [round(float(x), 3) for x in np.asarray(p).reshape(-1)]


# --- distance to the lumen ----------------------------------------------------------
def refined(mesh: TriMesh, spacing_mm: float) -> TriMesh:
    """The mesh with its edges split to about spacing_mm (manifold3d refine_to_length, flat:
    the surface is unchanged), or the mesh itself if its edges are already that short."""
    tri = mesh.triangles
    if np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max() <= 2.0 * spacing_mm:
        return mesh
    return TriMesh.from_manifold(mesh.to_manifold().refine_to_length(spacing_mm))


def corners(mesh: TriMesh, faces: np.ndarray | None = None) -> np.ndarray:
    """The distinct corners of the given faces (all if None), by vertex index: a unique over
    coordinate rows sorts structured records and took 24 s of the sample's 91 s design."""
    used = np.unique(mesh.faces if faces is None else mesh.faces[faces])
    return mesh.vertices[used]


class LumenDistance:
    """Exact distance to one lumen (MeshDistance, built once and shared by all parts), and
    samples of its surface (corners and centroids of its faces refined to spacing_mm, every
    lumen point within sample_cover_mm of one) for cheap look-ups that rule faces out."""

    def __init__(self, lumen: TriMesh, spacing_mm: float = 0.5):
        self.distance = MeshDistance(lumen)
        fine = refined(lumen, spacing_mm)
        tri = fine.triangles
        self.samples = corners(fine)
        # a point of a triangle lies within (longest edge) / sqrt(3) of a corner
        self.sample_cover_mm = float(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max() / np.sqrt(3.0))
        self.sample_tree = cKDTree(self.samples)

    def __call__(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(distance (n,), closest lumen point (n, 3))."""
        d, q, _ = self.distance.closest_points(np.asarray(points, float).reshape(-1, 3))
        return d, q

    def faces_near(self, tri: np.ndarray, reach_mm: float) -> np.ndarray:
        """Indices of triangles (k, 3, 3) that may have a point within reach_mm of the lumen."""
        radius = np.linalg.norm(tri - tri.mean(axis=1, keepdims=True), axis=2).max(axis=1)
        bound = reach_mm + self.sample_cover_mm
        d, _ = self.sample_tree.query(tri.mean(axis=1), distance_upper_bound=bound + radius.max())
        return np.flatnonzero(d - radius <= bound)


# --- (a) volumes ---------------------------------------------------------------------
@dataclass
class VolumeCheck:
    """Volumes in mm3; overlap and outside: what the parts share with each other and what lies
    outside the envelope; gap: what of the envelope neither parts nor cavity fill (all ~0)."""

    passed: bool
    envelope_mm3: float
    cavity_mm3: float
    parts_mm3: float
    rel_error: float
    gap_mm3: float
    overlap_mm3: float
    overlaps: list[dict]
    outside_mm3: float
    time_s: float

    def to_dict(self) -> dict:
        return {"passed": self.passed, "envelope_mm3": round(self.envelope_mm3, 3),
                "cavity_mm3": round(self.cavity_mm3, 3), "parts_mm3": round(self.parts_mm3, 3),
                "rel_error": float(f"{self.rel_error:.3g}"), "gap_mm3": float(f"{self.gap_mm3:.3g}"),
                "overlap_mm3": float(f"{self.overlap_mm3:.3g}"), "overlaps": self.overlaps,
                "outside_mm3": float(f"{self.outside_mm3:.3g}"), "time_s": round(self.time_s, 4)}


def _solid(mesh: TriMesh, what: str):
    try:
        return mesh.to_manifold()
    except ValueError as exc:
        raise GeometryError(f"checks: {what} is not a valid solid ({exc})") from exc


def check_volumes(parts: dict[str, TriMesh], envelope, cavity, params: ChecksParams = ChecksParams()
                  ) -> VolumeCheck:
    """(a) for manifold3d solids `envelope` (what parts and cavity must fill: box minus the
    plate pocket) and `cavity` (the TBT gross shape).

    With U the union of the parts: fill error |sum(parts) + vol(envelope ^ cavity) -
    vol(envelope)| / vol(envelope); overlap sum(parts) - vol(U); outside vol(U - envelope);
    gap vol(envelope) - vol(envelope ^ cavity) - (vol(U) - outside). Intrusion into the cavity
    is the walls check's (a part inside the cavity is closer than the wall to the lumen):
    U ^ cavity would intersect ~10^5 coinciding faces (measured 45 s on the sample, against
    ~8 s for U). Only a failed overlap is traced to its pairs."""
    import manifold3d as m3d

    t0 = time.perf_counter()
    solids = {name: _solid(mesh, f"part {name}") for name, mesh in parts.items()}
    env_v = envelope.volume()
    cav_v = (envelope ^ cavity).volume()
    parts_v = float(sum(s.volume() for s in solids.values()))
    rel = abs(parts_v + cav_v - env_v) / env_v
    union = m3d.Manifold.batch_boolean(list(solids.values()), m3d.OpType.Add) if solids else m3d.Manifold()
    union_v = union.volume()
    overlap_v = parts_v - union_v
    outside = (union - envelope).volume()
    gap = (env_v - cav_v) - (union_v - outside)
    tol_v = params.volume_rel_tol * env_v
    overlaps = []
    if overlap_v > tol_v:
        names = list(solids)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                if boxes_touch(solids[a], solids[b]):
                    v = (solids[a] ^ solids[b]).volume()
                    if v > tol_v / len(names) ** 2:
                        overlaps.append({"parts": [a, b], "volume_mm3": float(f"{v:.3g}")})
    passed = rel <= params.volume_rel_tol and max(gap, overlap_v, outside) <= tol_v
    return VolumeCheck(passed, env_v, cav_v, parts_v, rel, gap, overlap_v, overlaps, outside,
                       time.perf_counter() - t0)


# --- (b) walls -----------------------------------------------------------------------
@dataclass
class WallCheck:
    part: str
    passed: bool
    min_distance_mm: float
    location: list[float]  # the part's point closest to the lumen
    lumen_point: list[float]
    n_samples: int
    time_s: float

    def to_dict(self) -> dict:
        return {"part": self.part, "passed": self.passed, "min_distance_mm": round(self.min_distance_mm, 4),
                "location_mm": self.location, "lumen_point_mm": self.lumen_point,
                "n_samples": self.n_samples, "time_s": round(self.time_s, 4)}


def check_walls(name: str, part: TriMesh, lumen: LumenDistance, params: ChecksParams = ChecksParams()
                ) -> WallCheck:
    """(b): exact distances of the corners of the part's faces near the lumen (faces refined
    to sample_mm)."""
    t0 = time.perf_counter()
    limit = params.wall_mm - params.wall_tol_mm
    fine = refined(part, params.sample_mm)
    pts = corners(fine, lumen.faces_near(fine.triangles, limit))
    d, q = lumen(pts)
    k = int(np.argmin(d))
    return WallCheck(name, bool(d[k] >= limit), float(d[k]), _r3(pts[k]), _r3(q[k]), len(pts),
                     time.perf_counter() - t0)


# --- (c) demolding -------------------------------------------------------------------
@dataclass
class DemoldCheck:
    part: str
    passed: bool
    direction: list[float] | None
    min_clearance_mm: float  # exact, over the whole pull (the start included)
    at_step_mm: float  # pull distance where the minimum occurs
    location: list[float]  # the part's point (at its start position) that comes closest
    lumen_point: list[float]
    pull_length_mm: float  # longest traced ray
    n_samples: int
    n_rays: int
    iterations: int
    queries: int
    time_s: float
    message: str = ""

    def to_dict(self) -> dict:
        return {"part": self.part, "passed": self.passed, "direction": self.direction,
                "min_clearance_mm": round(self.min_clearance_mm, 4), "at_step_mm": round(self.at_step_mm, 3),
                "location_mm": self.location, "lumen_point_mm": self.lumen_point,
                "pull_length_mm": round(self.pull_length_mm, 2), "n_samples": self.n_samples,
                "n_rays": self.n_rays, "iterations": self.iterations, "queries": self.queries,
                "time_s": round(self.time_s, 4), "message": self.message}


def _across(points: np.ndarray, d: np.ndarray) -> np.ndarray:
    """2-D coordinates across d."""
    u = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(d, u)
    return np.stack([points @ u, points @ v], axis=1)


def _cast_top(lumen_uv: np.ndarray, lumen_h: np.ndarray, uv: np.ndarray, reach_mm: float) -> np.ndarray:
    """For points at uv (across d): the highest lumen sample along d within reach_mm across
    d (-inf if none), on a grid of reach/2 cells dilated by two cells (never too low)."""
    cell = reach_mm / 2.0
    lo = np.minimum(lumen_uv.min(axis=0), uv.min(axis=0))
    li = np.floor((lumen_uv - lo) / cell).astype(np.int64)
    pi = np.floor((uv - lo) / cell).astype(np.int64)
    shape = np.maximum(li.max(axis=0), pi.max(axis=0)) + 1
    top = np.full(shape, -np.inf)
    np.maximum.at(top, (li[:, 0], li[:, 1]), lumen_h)
    top = maximum_filter(top, size=5, mode="constant", cval=-np.inf)
    return top[pi[:, 0], pi[:, 1]]


def check_demold(name: str, part: TriMesh, direction: np.ndarray, lumen: LumenDistance,
                 params: ChecksParams = ChecksParams()) -> DemoldCheck:
    """(c): move the part along `direction` past the cast; the closest approach to the lumen."""
    t0 = time.perf_counter()
    d = np.asarray(direction, float).reshape(3)
    d = d / np.linalg.norm(d)
    limit = params.compression_mm - params.demold_tol_mm
    # rays from points that pass beside the cast (across d) within the limit (the verdict) plus
    # report_band_mm (near misses reported exactly); a ray ends past the highest lumen point
    # along d within that reach across d, so points above the cast in their column need none
    reach = limit + params.report_band_mm + lumen.sample_cover_mm
    x = corners(refined(part, params.sample_mm))
    n_samples = len(x)
    s_end = _cast_top(_across(lumen.samples, d), lumen.samples @ d, _across(x, d), reach) + reach - x @ d
    keep = s_end > 0
    x, s_end = x[keep], s_end[keep]
    length = float(s_end.max()) if len(x) else 0.0
    if len(x) == 0:
        return DemoldCheck(name, True, _r3(d), float("inf"), 0.0, [], [], length, n_samples, 0, 0, 0,
                           time.perf_counter() - t0, "no point of the part passes beside the cast")

    s = np.zeros(len(x))
    best = np.full(len(x), np.inf)  # lowest clearance per ray
    best_s = np.zeros(len(x))
    best_q = np.zeros((len(x), 3))
    active = np.arange(len(x))
    iterations = queries = 0
    while len(active):
        iterations += 1
        queries += len(active)
        c, q = lumen(x[active] + s[active, None] * d)
        lower = c < best[active]
        idx = active[lower]
        best[idx], best_s[idx], best_q[idx] = c[lower], s[idx], q[lower]
        s[active] += np.maximum(c - limit, params.min_step_mm)
        # a ray that crossed the limit has failed: no need to follow it further
        active = active[(s[active] <= s_end[active]) & (c >= limit)]

    failed = np.flatnonzero(best < limit)
    # a failed part: its first failure along the pull; else the closest approach
    k = int(failed[np.argmin(best_s[failed])]) if len(failed) else int(np.argmin(best))
    msg = ""
    if len(failed):
        msg = (f"part {name} does not come off along {np.round(d, 3).tolist()}: after {best_s[k]:.2f} mm "
               f"its point at {_r3(x[k])} is {best[k]:.3f} mm from the lumen at {_r3(best_q[k])} "
               f"(limit {params.compression_mm} mm)")
    return DemoldCheck(name, not len(failed), _r3(d), float(best[k]), float(best_s[k]), _r3(x[k]),
                       _r3(best_q[k]), length, n_samples, len(x), iterations, queries,
                       time.perf_counter() - t0, msg)


# --- all checks ----------------------------------------------------------------------
@dataclass
class ChecksReport:
    volumes: VolumeCheck
    walls: list[WallCheck]
    demolding: list[DemoldCheck]
    failures: list[str] = field(default_factory=list)
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return not self.failures

    def to_dict(self) -> dict:
        return {"passed": self.passed, "failures": list(self.failures),
                "volumes": self.volumes.to_dict(), "walls": [w.to_dict() for w in self.walls],
                "demolding": [c.to_dict() for c in self.demolding],
                "timings_s": {k: round(v, 4) for k, v in self.timings_s.items()}}


def run_checks(body, tbt, lumen: TriMesh, parts: list[tuple[str, TriMesh, np.ndarray | None]],
               params: ChecksParams = ChecksParams(), lumen_distance: LumenDistance | None = None,
               demolded: dict[str, DemoldCheck] | None = None) -> ChecksReport:
    """(a)-(c) for the parts of a design; `body` a BodyResult, `tbt` a TBTResult, parts as
    (name, mesh, pull direction or None: a part without a direction fails (c)).
    `lumen_distance`: the lumen's distance structure if the caller has one; `demolded`: (c)
    already run by the caller on exactly these meshes and directions, by part name."""
    t0 = time.perf_counter()
    box = body.solids.get("box") or _solid(body.box, "the main body's box")
    plate = body.solids.get("plate_gross") or _solid(body.plate_gross, "the core plate")
    cavity = tbt.solids.get("gross") or _solid(tbt.gross, "the TBT gross shape")
    volumes = check_volumes({n: m for n, m, _ in parts}, box - plate, cavity, params)
    t1 = time.perf_counter()
    dist = lumen_distance or LumenDistance(lumen)
    walls = [check_walls(n, m, dist, params) for n, m, _ in parts]
    t2 = time.perf_counter()
    demold = []
    failures = []
    for n, m, direction in parts:
        if direction is None:
            failures.append(f"part {n} has no pull direction (empty cone): it needs another cut")
            continue
        done = (demolded or {}).get(n)
        demold.append(done if done is not None else check_demold(n, m, direction, dist, params))
    t3 = time.perf_counter()
    if not volumes.passed:
        failures.append(f"volumes: parts + cavity vs body rel. error {volumes.rel_error:.2g}, gap "
                        f"{volumes.gap_mm3:.3g} mm3, overlap {volumes.overlap_mm3:.3g} mm3 {volumes.overlaps}, "
                        f"outside {volumes.outside_mm3:.3g} mm3")
    for w in walls:
        if not w.passed:
            failures.append(f"walls: part {w.part} comes {w.min_distance_mm:.3f} mm from the lumen at "
                            f"{w.location} (limit {params.wall_mm - params.wall_tol_mm:.2f} mm)")
    failures += [c.message for c in demold if not c.passed]
    return ChecksReport(volumes, walls, demold, failures,
                        {"volumes": t1 - t0, "walls": t2 - t1, "demolding": t3 - t2, "total": t3 - t0})
