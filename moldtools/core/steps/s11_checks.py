"""Checks the design runs on itself (issue 3; paper 3.3.2 "assembly check"; ARCHITECTURE.md).

(a) Volumes: the parts plus the cavity fill the body (box minus the core-plate pocket):
    |sum(parts) + vol(cavity in it) - vol(it)| / vol(it) <= 1e-4; the parts are pairwise
    disjoint, leave no gap and do not intrude into the cavity (manifold3d booleans).
(b) Walls: no part comes closer than wall - 0.05 mm to the lumen.
(c) Demoldability, the truth behind the pull cones: each part, moved along its pull
    direction until it is past the cast, never comes closer to the lumen than Eq. 1's
    0.8 mm (the cast compressed to the paper's limit), within 0.05 mm.

Distances are exact (`moldtools.core.geometry.distance.MeshDistance`, a compiled BVH: ~3.5 us a point
at 0.8-2 mm from the 200k-face sample lumen on one core, measured; a KD-tree over 0.1 mm
lumen samples was no faster at that distance and only approximate). Parts are sampled at the
corners of their faces, and a face with an edge longer than `sample_mm` also at the points of
a strip triangulation of it with edges of at most `sample_mm` (`_strip_points`: slivers get
few points; no manifold refinement, which took 0.17 s a part for every check). A face's
interior can be closer to the smooth lumen than its samples by about h^2 / (8 R) (h the edge,
R the distance): < 0.02 mm on the cavity's marching-cubes faces and on 0.5 mm strip
triangles at 2 mm, ~0.04 mm at 0.75 mm.

(b) is the least distance over the samples, exact: the corners first; a long face is sampled
only if its centroid is closer than that least distance plus the face's radius (else no
point of it can be closer).

(c) A point x of the part, moved by s along d, meets the compressed cast iff the segment
x + s d (0 <= s <= s_end) passes within the limit (0.8 - 0.05 mm) of the lumen; the exact
segment-to-mesh distance gives its least clearance and where along the pull it occurs. A
point is moved only if a lumen sample within limit + `report_band_mm` (+ the samples' cover)
across d lies ahead of it along d, and only until it is that far above the highest such
sample (a grid of the cast's top across d); any other point stays farther than limit +
report_band_mm from the lumen. The least clearance over the moved points is exact, so are
the verdict and, below limit + report_band_mm, the part's least clearance (to the sampling
of the part). A failed part is reported where it first fails along the pull, as sphere
tracing finds it: from clearance c a point moves c - limit (distance is 1-Lipschitz), at
least `min_step_mm`, and the point whose first step below the limit comes after the shortest
pull is reported with the clearance at that step. Tracing cannot step below the limit before
the exact entry within it (`MeshDistance.first_within`), so the points are traced in the
order of their entries until the next entry comes after the best failure found; if no trace
steps below the limit (a dip between two steps), the least clearance is reported.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numba
import numpy as np

from moldtools.core.cancel import checkpoint
from moldtools.core.geometry.distance import MeshDistance, across_frame
from moldtools.core.errors import GeometryError
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.params import WallParams, check_numbers
from moldtools.core.steps.s08_mold_parts import boxes_touch
from moldtools.core.geometry.thickness import Thinnest
from moldtools.core.steps.s09_pull import CavitySurface
from moldtools.core.steps.s11_thickness import part_thinnest
from moldtools.core.steps.s13_assembly import AssemblyReport
from moldtools.core.geometry.placement import point_text


@dataclass
class ChecksParams:
    """wall_tol_mm: the tolerance of (b) below `WallParams.wall_mm`; demold_tol_mm: that of (c)
    below `WallParams.squeezed_wall_mm` (Eq. 1's 0.8 mm, the closest a pulled part may come to
    the lumen); volume_rel_tol: (a); sample_mm: part face sampling; min_step_mm: smallest
    step of the sphere tracing that locates a failure; report_band_mm: points passing within
    this much above the limit are moved (module docstring, (c))."""

    wall_tol_mm: float = 0.05
    demold_tol_mm: float = 0.05
    volume_rel_tol: float = 1e-4
    sample_mm: float = 0.5
    min_step_mm: float = 0.05
    report_band_mm: float = 0.5
    # min_mold_feature_mm: the thinnest wall of a part the printer makes and a technician can
    # pull without breaking it: the default, two roads of the Fortus T16 tip (0.508 mm);
    # thin_patch_mm2: a thin place must cover at least this much surface to count (the T16 road
    # squared, as AssemblyParams.min_holding_face_mm2)
    min_mold_feature_mm: float = 1.0
    thin_patch_mm2: float = 0.25

    def validate(self) -> None:
        check_numbers(self, "checks", positive=("volume_rel_tol", "sample_mm", "min_step_mm", "min_mold_feature_mm",
                                                "thin_patch_mm2"),
                      non_negative=("wall_tol_mm", "demold_tol_mm", "report_band_mm"))


def _r3(p) -> list[float]:
    return [round(float(x), 3) for x in np.asarray(p).reshape(-1)]


# --- samples of a surface ------------------------------------------------------------
@numba.njit(cache=True, nogil=True)
def _strip_points(tri: np.ndarray, spacing: float) -> np.ndarray:
    """Points of a strip triangulation of each triangle (k, 3, 3) with edges <= spacing, its
    corners excluded: from the corner opposite the shortest edge (length b), n strips
    parallel to that edge, the i-th line (i / n of the way) cut into m_i pieces, with
    n = ceil(longest / step), m_i = ceil(i b / (n step)) and step = spacing - min(b, spacing / 2).
    A triangle between two lines has a side along a line (<= min(step, b)) and sides across
    (<= step + min(step, b) <= spacing): slivers get few points."""
    k = len(tri)
    apex = np.empty(k, dtype=np.int64)
    levels = np.empty(k, dtype=np.int64)
    base = np.empty(k)
    step = np.empty(k)
    total = 0
    for f in range(k):
        edge = np.empty(3)  # edge c is opposite corner c
        for c in range(3):
            a, b = tri[f, (c + 1) % 3], tri[f, (c + 2) % 3]
            edge[c] = np.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)
        apex[f] = np.argmin(edge)
        base[f] = edge[apex[f]]
        step[f] = spacing - min(base[f], spacing / 2.0)
        levels[f] = max(1, int(np.ceil(edge.max() / step[f])))
        n = levels[f]
        for i in range(1, n + 1):
            total += max(1, int(np.ceil(i * base[f] / (n * step[f])))) + 1
        total -= 2  # the ends of the last line are corners (the apex, line 0, is never emitted)
    out = np.empty((total, 3))
    o = 0
    for f in range(k):
        a0 = tri[f, apex[f]]
        p = tri[f, (apex[f] + 1) % 3] - a0
        q = tri[f, (apex[f] + 2) % 3] - a0
        n = levels[f]
        for i in range(1, n + 1):
            m = max(1, int(np.ceil(i * base[f] / (n * step[f]))))
            for j in range(m + 1):
                if i == n and (j == 0 or j == m):
                    continue
                t = j / m
                for c in range(3):
                    out[o, c] = a0[c] + (i / n) * ((1.0 - t) * p[c] + t * q[c])
                o += 1
    return out


def _long_faces(mesh: TriMesh, spacing_mm: float) -> np.ndarray:
    """Triangles (k, 3, 3) of the faces with an edge longer than spacing_mm."""
    tri = mesh.triangles
    return tri[np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1) > spacing_mm]


def surface_samples(mesh: TriMesh, spacing_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """(corners, points inside the long faces): the mesh's used vertices, and the strip
    points of the faces with an edge longer than spacing_mm (module docstring)."""
    corners = mesh.vertices[np.unique(mesh.faces)]
    long = _long_faces(mesh, spacing_mm)
    inner = _strip_points(long, spacing_mm) if len(long) else np.zeros((0, 3))
    return corners, inner


class LumenDistance:
    """Exact distance to one lumen (MeshDistance, built once and shared by all parts), and
    samples of its surface (`surface_samples` at spacing_mm: every lumen point within
    sample_cover_mm of one) for the cast-top grid of (c)."""

    def __init__(self, lumen: TriMesh, spacing_mm: float = 0.5):
        self.distance = MeshDistance(lumen)
        self.samples = np.vstack(surface_samples(lumen, spacing_mm))
        # a point of a triangle lies within (longest edge) / sqrt(3) of a corner; the strip
        # triangles of the long faces have edges <= spacing_mm
        tri = lumen.triangles
        longest = float(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max())
        self.sample_cover_mm = min(longest, spacing_mm) / np.sqrt(3.0)

    def __call__(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(distance (n,), closest lumen point (n, 3))."""
        d, q, _ = self.distance.closest_points(np.asarray(points, float).reshape(-1, 3))
        return d, q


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


def check_walls(name: str, part: TriMesh, lumen: LumenDistance, params: ChecksParams = ChecksParams(),
                wall: WallParams = WallParams()) -> WallCheck:
    """(b): the least exact distance from the part's samples to the lumen (module docstring)."""
    checkpoint()
    t0 = time.perf_counter()
    limit = wall.wall_mm - params.wall_tol_mm
    corners = part.vertices[np.unique(part.faces)]
    d, q, _, _ = lumen.distance.query(corners, least=True)
    k = int(np.argmin(d))
    pt, dist, foot = corners[k], float(d[k]), q[k]
    n_samples = len(corners)
    long = _long_faces(part, params.sample_mm)
    if len(long):
        # a face farther than its radius beyond the least distance cannot come closer
        centre = long.mean(axis=1)
        radius = np.linalg.norm(long - centre[:, None], axis=2).max(axis=1)
        near = np.isfinite(lumen.distance.query(centre, upper_bound=dist + radius)[0])
        inner = _strip_points(long[near], params.sample_mm)
        n_samples += len(inner)
        d, q, _, _ = lumen.distance.query(inner, upper_bound=dist, least=True)
        k = int(np.argmin(d)) if len(inner) else -1
        if k >= 0 and d[k] < dist:
            pt, dist, foot = inner[k], float(d[k]), q[k]
    return WallCheck(name, bool(dist >= limit), dist, _r3(pt), _r3(foot), n_samples, time.perf_counter() - t0)


# --- (c) demolding -------------------------------------------------------------------
@dataclass
class DemoldCheck:
    part: str
    passed: bool
    direction: list[float] | None
    min_clearance_mm: float  # least over the whole pull (the start included); failed: where it first fails
    at_step_mm: float  # pull distance where that occurs
    location: list[float]  # the part's point (at its start position) that comes closest
    lumen_point: list[float]
    pull_length_mm: float  # longest pull of a point
    n_samples: int
    n_rays: int  # points moved
    iterations: int  # sphere-tracing steps locating a failure
    queries: int  # segment, entry and point queries
    time_s: float
    message: str = ""

    def to_dict(self) -> dict:
        return {"part": self.part, "passed": self.passed, "direction": self.direction,
                "min_clearance_mm": round(self.min_clearance_mm, 4), "at_step_mm": round(self.at_step_mm, 3),
                "location_mm": self.location, "lumen_point_mm": self.lumen_point,
                "pull_length_mm": round(self.pull_length_mm, 2), "n_samples": self.n_samples,
                "n_rays": self.n_rays, "iterations": self.iterations, "queries": self.queries,
                "time_s": round(self.time_s, 4), "message": self.message}


@numba.njit(cache=True, nogil=True)
def _ray_ends(samples: np.ndarray, points: np.ndarray, rot: np.ndarray, reach: float) -> np.ndarray:
    """For each point: how far it moves along d (rot's last row; rot[:2] across d) until it
    is reach above the highest lumen sample within reach of its column (-inf if none). The
    highest samples are kept on a grid of reach/2 cells dilated by two cells (never too low)."""
    cell = reach / 2.0
    ns, n = len(samples), len(points)
    s_uvh, p_uvh = np.empty((ns, 3)), np.empty((n, 3))
    for pts, out in ((samples, s_uvh), (points, p_uvh)):
        for i in range(len(pts)):
            for k in range(3):
                out[i, k] = rot[k, 0] * pts[i, 0] + rot[k, 1] * pts[i, 1] + rot[k, 2] * pts[i, 2]
    lo_u, lo_v = min(s_uvh[:, 0].min(), p_uvh[:, 0].min()), min(s_uvh[:, 1].min(), p_uvh[:, 1].min())
    nu = int((max(s_uvh[:, 0].max(), p_uvh[:, 0].max()) - lo_u) / cell) + 1
    nv = int((max(s_uvh[:, 1].max(), p_uvh[:, 1].max()) - lo_v) / cell) + 1
    top = np.full((nu, nv), -np.inf)
    for i in range(ns):
        iu, iv = int((s_uvh[i, 0] - lo_u) / cell), int((s_uvh[i, 1] - lo_v) / cell)
        top[iu, iv] = max(top[iu, iv], s_uvh[i, 2])
    wide = np.full((nu, nv), -np.inf)  # separable 5 x 5 maximum
    for iu in range(nu):
        for iv in range(nv):
            for k in range(max(0, iu - 2), min(nu, iu + 3)):
                wide[iu, iv] = max(wide[iu, iv], top[k, iv])
    for iu in range(nu):
        for iv in range(nv):
            m = -np.inf
            for k in range(max(0, iv - 2), min(nv, iv + 3)):
                m = max(m, wide[iu, k])
            top[iu, iv] = m
    ends = np.empty(n)
    for i in range(n):
        ends[i] = top[int((p_uvh[i, 0] - lo_u) / cell), int((p_uvh[i, 1] - lo_v) / cell)] + reach - p_uvh[i, 2]
    return ends


def _sphere_trace(x: np.ndarray, s_end: np.ndarray, d: np.ndarray, lumen: LumenDistance, limit: float,
                  min_step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """Rays x + s d traced to their first step below the limit (from clearance c a step of
    c - limit, at least min_step; not beyond s_end): per ray (clearance there or inf, s,
    lumen point), iterations, queries."""
    s = np.zeros(len(x))
    best = np.full(len(x), np.inf)
    best_s = np.zeros(len(x))
    best_q = np.full((len(x), 3), np.nan)
    active = np.arange(len(x))
    iterations = queries = 0
    while len(active):
        iterations += 1
        queries += len(active)
        c, q = lumen(x[active] + s[active, None] * d)
        below = c < limit
        idx = active[below]
        best[idx], best_s[idx], best_q[idx] = c[below], s[idx], q[below]
        s[active] += np.maximum(c - limit, min_step)
        active = active[(s[active] <= s_end[active]) & ~below]
    return best, best_s, best_q, iterations, queries


_TRACE_BATCH = 16  # rays traced at a time, in the order of their entries


def _first_failure(x: np.ndarray, s_end: np.ndarray, d: np.ndarray, deepest: tuple[int, float, float, np.ndarray],
                   lumen: LumenDistance, limit: float, min_step: float
                   ) -> tuple[int, float, float, np.ndarray, int, int]:
    """Of the rays x + s d (0 <= s <= s_end) of a failing part, `deepest` = (ray, clearance,
    s, lumen point) its least clearance: the ray whose sphere trace fails after the shortest
    pull, as (ray, clearance, s, lumen point, iterations, queries). A trace cannot fail before
    the ray's exact entry within the limit (`first_within`), so the rays are traced in the
    order of their entries, each only up to the best failure found so far, until the next
    entry comes after it; `deepest` stands if no trace steps below the limit."""
    best = deepest
    entry, _ = lumen.distance.first_within(x, d, np.minimum(s_end, best[2]), limit)
    order = np.argsort(entry)
    order = order[np.isfinite(entry[order])]
    iterations, queries = 0, len(x)
    for start in range(0, len(order), _TRACE_BATCH):
        batch = order[start:start + _TRACE_BATCH]
        batch = batch[entry[batch] <= best[2]]
        if not len(batch):
            break
        c, at, q, it, n = _sphere_trace(x[batch], np.minimum(s_end[batch], best[2]), d, lumen, limit, min_step)
        iterations, queries = iterations + it, queries + n
        hit = np.flatnonzero(np.isfinite(c))  # traces end at best[2]: any failure is no later
        if len(hit):
            i = hit[np.argmin(at[hit])]
            best = (int(batch[i]), float(c[i]), float(at[i]), q[i])
    return (*best, iterations, queries)


def check_demold(name: str, part: TriMesh, direction: np.ndarray, lumen: LumenDistance,
                 params: ChecksParams = ChecksParams(), wall: WallParams = WallParams()) -> DemoldCheck:
    """(c): move the part along `direction` past the cast; the closest approach to the lumen."""
    checkpoint()  # once per part and direction: the refinement's and the assembly's unit of work
    t0 = time.perf_counter()
    d = np.asarray(direction, float).reshape(3)
    d = d / np.linalg.norm(d)
    limit = wall.squeezed_wall_mm - params.demold_tol_mm
    # points that pass beside the cast within limit + report band, moved until they are past it
    reach = limit + params.report_band_mm + lumen.sample_cover_mm
    # a part is moved along many pulls in the searches; the samples are not changed here (numba
    # types a read-only array apart, so it is not marked one)
    x = part.derived(("demold samples", params.sample_mm), lambda: np.vstack(surface_samples(part, params.sample_mm)))
    n_samples = len(x)
    s_end = _ray_ends(lumen.samples, x, across_frame(d), reach)
    keep = s_end > 0
    x, s_end = x[keep], s_end[keep]
    length = float(s_end.max()) if len(x) else 0.0
    if len(x) == 0:
        return DemoldCheck(name, True, _r3(d), float("inf"), 0.0, [], [], length, n_samples, 0, 0, 0,
                           time.perf_counter() - t0, "no point of the part passes beside the cast")

    c, at, q, _ = lumen.distance.segment_query(x, d, s_end, least=True)
    k = int(np.argmin(c))
    clearance, step, foot = float(c[k]), float(at[k]), q[k]
    iterations, queries = 0, len(x)
    msg = ""
    if clearance < limit:
        k, clearance, step, foot, iterations, n = _first_failure(x, s_end, d, (k, clearance, step, foot), lumen,
                                                                 limit, params.min_step_mm)
        queries += n
        msg = (f"part {name} does not come off along {np.round(d, 3).tolist()}: after {step:.2f} mm "
               f"its point at {point_text(x[k], 3)} is {clearance:.3f} mm from the lumen at {point_text(foot, 3)} "
               f"(limit {wall.squeezed_wall_mm} mm)")
    return DemoldCheck(name, clearance >= limit, _r3(d), clearance, step, _r3(x[k]), _r3(foot), length,
                       n_samples, len(x), iterations, queries, time.perf_counter() - t0, msg)


# --- all checks ----------------------------------------------------------------------
@dataclass
class CoreCheck:
    """(d): the core (complete lumen and plate) shares no volume with any mold part: the mold
    closes around it. overlaps: mm3 by part, those above the tolerance."""

    passed: bool
    overlaps: dict[str, float]
    time_s: float

    def to_dict(self) -> dict:
        return {"passed": self.passed, "overlaps_mm3": {k: float(f"{v:.3g}") for k, v in self.overlaps.items()},
                "time_s": round(self.time_s, 4)}


# a core and a mold part that only touch share 0 mm3 up to the booleans' rounding (~1e-9 mm3);
# a real intrusion is at least one printed road (0.5 x 0.25 mm) along a mm: 0.1 mm3
_CORE_OVERLAP_MM3 = 1e-3


def check_core(core, parts: dict[str, TriMesh], known: dict[str, float] | None = None) -> CoreCheck:
    """(d) for the manifold3d core solid and the parts (`known`: overlaps already measured
    on exactly these parts and this core, by name)."""
    t0 = time.perf_counter()
    overlaps = {n: v for n, v in (known or {}).items() if v > _CORE_OVERLAP_MM3}
    for name, mesh in parts.items():
        if name in (known or {}):
            continue
        checkpoint()
        solid = _solid(mesh, f"part {name}")
        if boxes_touch(core, solid):
            v = (core ^ solid).volume()
            if v > _CORE_OVERLAP_MM3:
                overlaps[name] = v
    return CoreCheck(not overlaps, overlaps, time.perf_counter() - t0)


@dataclass
class ChecksReport:
    volumes: VolumeCheck
    walls: list[WallCheck]
    demolding: list[DemoldCheck]
    failures: list[str] = field(default_factory=list)
    timings_s: dict[str, float] = field(default_factory=dict)
    core: CoreCheck | None = None
    # the removal order's check (s13): its locked parts, each with what holds it
    assembly: AssemblyReport | None = None
    # each part's thinnest place (s11_thickness), reported, not a failure yet
    thinnest: list[Thinnest] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.failures

    def to_dict(self) -> dict:
        return {"passed": self.passed, "failures": list(self.failures),
                "volumes": self.volumes.to_dict(), "walls": [w.to_dict() for w in self.walls],
                "demolding": [c.to_dict() for c in self.demolding],
                "core": None if self.core is None else self.core.to_dict(),
                "assembly": None if self.assembly is None else {"passed": self.assembly.passed,
                                                                "locked": list(self.assembly.locked)},
                "thinnest": {t.part: t.to_dict() for t in self.thinnest},
                "timings_s": {k: round(v, 4) for k, v in self.timings_s.items()}}


def run_checks(body, tbt, lumen: TriMesh, parts: list[tuple[str, TriMesh, np.ndarray | None]],
               params: ChecksParams = ChecksParams(), wall: WallParams = WallParams(),
               lumen_distance: LumenDistance | None = None,
               demolded: dict[str, DemoldCheck] | None = None, walled: dict[str, WallCheck] | None = None,
               core=None, core_known: dict[str, float] | None = None,
               assembly: AssemblyReport | None = None, cavity_surface: CavitySurface | None = None,
               thinned: dict[str, Thinnest] | None = None) -> ChecksReport:
    """(a)-(c) for the parts of a design; `body` a BodyResult, `tbt` a TBTResult, parts as
    (name, mesh, pull direction or None: a part without a direction fails (c)).
    `lumen_distance`: the lumen's distance structure if the caller has one; `demolded` and
    `walled`: (c) and (b) already run by the caller on exactly these meshes (and directions),
    by part name. `assembly`: the removal order found (s13); a locked part fails: the mold
    cannot be taken apart, whatever the lumen lets each part do alone. `cavity_surface` (the
    TBT gross shape's, if the caller has one) gives each part's thinnest place; `thinned`:
    those already found on exactly these meshes, by part name."""
    t0 = time.perf_counter()
    box = body.solids.get("box") or _solid(body.box, "the main body's box")
    plate = body.solids.get("plate_gross") or _solid(body.plate_gross, "the core plate")
    cavity = tbt.solids.get("gross") or _solid(tbt.gross, "the TBT gross shape")
    volumes = check_volumes({n: m for n, m, _ in parts}, box - plate, cavity, params)
    t1 = time.perf_counter()
    dist = lumen_distance or LumenDistance(lumen)
    walls = [(walled or {}).get(n) or check_walls(n, m, dist, params, wall) for n, m, _ in parts]
    t2 = time.perf_counter()
    demold = []
    failures = []
    for n, m, direction in parts:
        if direction is None:
            failures.append(f"part {n} has no pull direction (empty cone): it needs another cut")
            continue
        done = (demolded or {}).get(n)
        demold.append(done if done is not None else check_demold(n, m, direction, dist, params, wall))
    t3 = time.perf_counter()
    if not volumes.passed:
        failures.append(f"volumes: parts + cavity vs body rel. error {volumes.rel_error:.2g}, gap "
                        f"{volumes.gap_mm3:.3g} mm3, overlap {volumes.overlap_mm3:.3g} mm3 {volumes.overlaps}, "
                        f"outside {volumes.outside_mm3:.3g} mm3")
    for w in walls:
        if not w.passed:
            failures.append(f"walls: part {w.part} comes {w.min_distance_mm:.3f} mm from the lumen at "
                            f"{w.location} (limit {wall.wall_mm - params.wall_tol_mm:.2f} mm)")
    failures += [c.message for c in demold if not c.passed]
    core_check = None if core is None else check_core(core, {n: m for n, m, _ in parts}, core_known)
    if core_check is not None and not core_check.passed:
        failures += [f"core: shares {v:.3g} mm3 with part {n}: the mold cannot close around it"
                     for n, v in core_check.overlaps.items()]
    if assembly is not None:
        failures += assembly.failures
    t4 = time.perf_counter()
    cavity_surface = cavity_surface or CavitySurface(tbt.gross)
    thinnest = [(thinned or {}).get(n) or part_thinnest(n, m, cavity_surface, params.min_mold_feature_mm,
                                                         params.thin_patch_mm2) for n, m, _ in parts]
    thinnest = [t for t in thinnest if t is not None]
    t5 = time.perf_counter()
    return ChecksReport(volumes, walls, demold, failures,
                        {"volumes": t1 - t0, "walls": t2 - t1, "demolding": t3 - t2, "core": t4 - t3,
                         "thickness": t5 - t4, "total": t5 - t0}, core_check, assembly, thinnest)
