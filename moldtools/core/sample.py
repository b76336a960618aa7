"""The built-in sample: a deterministic synthetic paediatric tracheo-bronchial tree.

A child of about 4 years (height ~100 cm, weight ~16 kg): trachea, main bronchi, the five lobar
bronchi (RUL, bronchus intermedius -> RML + RLL; LUL, LLL) and the first few millimetres of the
segmental bronchi. Frame: RAS-like, mm (+x patient right, +y anterior, +z superior); the carina
(first bifurcation point) is at the origin, the main plane is roughly the coronal (xz) plane.

Where the dimensions come from:
- Trachea diameters: Griscom NT, Wohl MEB, "Dimensions of the trachea to age 6 years related
  to height" (CT of 34 children, tidal breathing), linear fits AP = 0.0070 H + 0.05 cm and
  transverse = 0.0065 H + 0.18 cm (H = height in cm): at H = 100 cm AP 7.5 mm, transverse
  8.3 mm, so semi-axes 3.75 x 4.15 mm (equivalent radius 3.95 mm) and a transverse-wider section
  (AP/lateral 0.9), as Griscom NT, Wohl MEB, "Dimensions of the growing trachea related to age
  and gender", AJR 1986;146:233-237 also reports for children under 6.
- Trachea length: the same fit gives 0.050 H + 1.78 cm = 68 mm cricoid-to-carina at H = 100 cm.
  The manikin's lower-airway part starts at its connection disk, below the larynx held by the
  head part, so the modelled trachea is the distal 50 mm (the length the project specifies).
- Main bronchi calibres: Masters IB et al., "Airway sizes and proportions in children quantified
  by a video-bronchoscopic technique", BMC Pulm Med 2006;6:5: RMS area = 23.938 + 0.394 W mm2,
  LMS area = 20.055 + 0.263 W mm2 (W in kg): at 16 kg radius 3.1 mm (right), 2.8 mm (left).
- Branching angles to the tracheal axis: Wani TM et al., "Tracheobronchial angles in children:
  three-dimensional computed tomography-based measurements", Paediatr Anaesth 2018;28:463-467
  (45 children under 8 years): right 23-56 deg (mean 42), left 25-68 deg (mean 43). The sample
  uses right 35 deg (steeper) and left 48 deg, both inside those ranges.
- Main bronchus lengths: left longer than right in children (Coskun ZK et al., "Systematic
  literature study of trachea and bronchus morphology in children and adults", Folia Morphol
  2023;82:457-466). The commonly quoted adult lengths (right 1-2.5 cm to the upper-lobe
  take-off, left ~5 cm) scaled by about 0.5, the child/adult ratio of tracheal length, give
  right 10 mm and left 25 mm.
- Lobar and segmental calibres: Weibel's homothety ratio, each generation about 2^(-1/3) = 0.79
  of its parent (Weibel ER, Morphometry of the Human Lung, 1963), applied per branch below.
- Tracheomalacia (`malacia=True`): antero-posterior collapse of the lower half of the trachea
  to AP/lateral ~0.45, the lateral diameter widened by 10 % (the flattened "lunate" section).

The surface is what a CT segmentation gives: the zero level of an implicit field (union of tapered
tubes with rounded blind ends, smoothly blended where branches meet, flat-cut normal to the
trachea at its top) extracted by marching cubes, evaluated block by block only near the surface.
scikit-image's marching cubes per block, stitched by grid-edge keys, rather than manifold3d's
`Manifold.level_set`: that one calls a Python function per grid point over the whole box (0.7 us
per call for a bare sphere; the 1M-triangle grid alone would be ~5e8 points).
The seed varies angles (+/- 4 deg), lengths and radii (+/- 6 %) deterministically.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from moldtools.core.errors import GeometryError, InputError
from moldtools.core.geometry.mesh import TriMesh

BLEND_MM = 0.8  # fillet size where two tubes meet (smooth-min width)
_BLOCK_MM = 3.0  # marching-cubes block edge: small enough for tight per-block culling
_LIPSCHITZ = 1.2  # bound on |grad field|: measured max 1.0001 (finite differences, both variants)
_TRI_PER_AREA_VOX = 2.64  # measured: triangles * h^2 / estimated tube area
_POINT_SPACING_MM = 0.5  # centerline sampling
_FIELD_STEP = 4  # field segments use every 4th centerline point (2 mm chords)
_TOP_MARGIN_MM = 0.25  # flat cut this far above the trachea's first centerline point


@dataclass(frozen=True)
class SampleParams:
    """What varies between samples: seed (anatomy jitter), tracheomalacia, mesh size."""

    seed: int = 0
    malacia: bool = False
    target_triangles: int = 200_000


@dataclass
class Sample:
    """The sample's lumen surface, its centerline (one polyline per branch) and the true tree."""

    lumen: TriMesh
    polylines: list[np.ndarray]
    truth: dict = field(default_factory=dict)


# name, parent, theta (deg from the downward tracheal axis), phi (deg around it: 0 = patient
# right, 90 = anterior), length mm, radius mm, lobar. Out-of-plane: RUL posterior (phi < 0),
# RML anterior, superior segments (RB6, LB6) posterior, lingula anterior.
_ANATOMY: tuple[tuple[str, str | None, float, float, float, float, bool], ...] = (
    ("trachea", None, 0.0, 0.0, 50.0, 3.95, False),
    ("RMB", "trachea", 35.0, -10.0, 10.0, 3.10, False),
    ("LMB", "trachea", 48.0, 190.0, 25.0, 2.80, False),
    ("RUL", "RMB", 95.0, -35.0, 9.0, 2.10, True),
    ("BI", "RMB", 22.0, 5.0, 12.0, 2.50, False),
    ("RML", "BI", 60.0, 55.0, 9.0, 1.60, True),
    ("RLL", "BI", 15.0, -20.0, 8.0, 2.20, True),
    ("LUL", "LMB", 100.0, 145.0, 8.0, 2.10, True),
    ("LLL", "LMB", 35.0, 200.0, 10.0, 2.20, True),
    ("RB1", "RUL", 160.0, 20.0, 7.0, 1.40, False),
    ("RB2", "RUL", 100.0, -70.0, 7.0, 1.40, False),
    ("RB3", "RUL", 95.0, 60.0, 7.0, 1.40, False),
    ("RB4", "RML", 70.0, 25.0, 6.0, 1.20, False),
    ("RB5", "RML", 60.0, 100.0, 6.0, 1.20, False),
    ("RB6", "RLL", 95.0, -80.0, 7.0, 1.50, False),
    ("RLL-basal", "RLL", 12.0, 0.0, 10.0, 1.80, False),
    ("LUL-upper", "LUL", 150.0, 160.0, 7.0, 1.60, False),
    ("lingula", "LUL", 60.0, 120.0, 8.0, 1.40, False),
    ("LB6", "LLL", 95.0, 255.0, 7.0, 1.50, False),
    ("LLL-basal", "LLL", 15.0, 190.0, 10.0, 1.80, False),
)


def _direction(theta_deg: float, phi_deg: float) -> np.ndarray:
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), -np.cos(t)])


def _bezier(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, length_mm: float) -> np.ndarray:
    """Points every ~0.5 mm along a quadratic Bezier (gentle curvature)."""
    n = max(int(np.ceil(length_mm / _POINT_SPACING_MM)), 4) + 1
    s = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - s) ** 2 * p0 + 2 * s * (1 - s) * p1 + s**2 * p2


def _arc_length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


@dataclass
class _Branch:
    id: int
    name: str
    parent: int
    generation: int
    lobar: bool
    points: np.ndarray  # (n, 3) proximal -> distal
    radius_mm: np.ndarray  # (n,) lateral semi-axis
    ap_ratio: np.ndarray  # (n,) AP semi-axis / lateral semi-axis


def _build_branches(params: SampleParams) -> list[_Branch]:
    """Centerlines and per-point cross-sections of every branch, seeded jitter included."""
    rng = np.random.default_rng(params.seed)
    branches: list[_Branch] = []
    by_name: dict[str, _Branch] = {}
    for name, parent, theta, phi, length, radius, lobar in _ANATOMY:
        jitter = rng.uniform(-1.0, 1.0, size=5)  # always drawn: the stream stays aligned
        length *= 1.0 + 0.06 * jitter[0]
        radius *= 1.0 + 0.06 * jitter[1]
        if parent is None:
            # Trachea: top anterior to the carina (the child trachea runs backwards as it
            # descends) and bowed slightly to the right, scaled to the exact arc length.
            p2 = np.zeros(3)
            p0 = np.array([0.0, 5.0 + 1.5 * jitter[2], length])
            p1 = 0.5 * (p0 + p2) + np.array([1.5 + 0.5 * jitter[3], 1.0 + 0.5 * jitter[4], 0.0])
            for _ in range(3):
                pts = _bezier(p0, p1, p2, length)
                scale = length / _arc_length(pts)
                p0, p1 = p0 * scale, p1 * scale
            pts = _bezier(p0, p1, p2, length)
            n = len(pts)
            semi_ap, semi_lat = 3.75 / 3.95 * radius, 4.15 / 3.95 * radius
            s = np.linspace(0.0, 1.0, n)  # 0 at the top, 1 at the carina
            ratio = np.full(n, semi_ap / semi_lat)
            lat = np.full(n, semi_lat)
            if params.malacia:
                w = np.clip((s - 0.3) / 0.3, 0.0, 1.0)
                w = w * w * (3 - 2 * w)  # smoothstep: collapse over the lower half
                ratio = ratio + w * (0.45 - ratio)
                lat = lat * (1.0 + 0.1 * w)
            b = _Branch(0, name, -1, 0, lobar, pts, lat, ratio)
        else:
            par = by_name[parent]
            d = _direction(theta + 4.0 * jitter[2], phi + 4.0 * jitter[3])
            start = par.points[-1]
            end = start + length * d
            perp = np.cross(d, [0.3, 0.5, 0.8])
            perp /= np.linalg.norm(perp)
            bow = 0.06 * length * jitter[4]
            pts = _bezier(start, 0.5 * (start + end) + bow * perp, end, length)
            taper = np.linspace(1.0, 0.9, len(pts))  # slight taper along each branch
            b = _Branch(len(branches), name, par.id, par.generation + 1, lobar, pts,
                        radius * taper, np.ones(len(pts)))
        branches.append(b)
        by_name[name] = b
    return branches


@dataclass
class _Segments:
    """Field primitives: tapered elliptic tube segments a->b, grouped by branch."""

    a: np.ndarray
    b: np.ndarray
    ra: np.ndarray
    rb: np.ndarray
    ka: np.ndarray
    kb: np.ndarray
    ap: np.ndarray  # unit AP direction normal to the segment
    lat: np.ndarray  # unit lateral direction
    axis: np.ndarray  # unit segment direction
    branch: np.ndarray  # branch index of each segment

    def take(self, idx: np.ndarray) -> "_Segments":
        return _Segments(*(getattr(self, f)[idx] for f in self.__dataclass_fields__))


def _segments(branches: list[_Branch], top_ext_mm: float) -> _Segments:
    rows = []
    for br in branches:
        keep = np.unique(np.r_[np.arange(0, len(br.points), _FIELD_STEP), len(br.points) - 1])
        pts, r, k = br.points[keep], br.radius_mm[keep], br.ap_ratio[keep]
        if br.parent < 0:
            # carry the trachea beyond its top so the flat cut meets a full section
            up = pts[0] - pts[1]
            up /= np.linalg.norm(up)
            pts = np.vstack([pts[0] + top_ext_mm * up, pts])
            r, k = np.r_[r[0], r], np.r_[k[0], k]
        for i in range(len(pts) - 1):
            rows.append((pts[i], pts[i + 1], r[i], r[i + 1], k[i], k[i + 1], br.id))
    a = np.array([row[0] for row in rows])
    b = np.array([row[1] for row in rows])
    axis = b - a
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    anterior = np.array([0.0, 1.0, 0.0])
    ap = anterior - (axis @ anterior)[:, None] * axis
    weak = np.linalg.norm(ap, axis=1) < 0.2  # segment nearly antero-posterior
    ap[weak] = np.array([1.0, 0.0, 0.0]) - axis[weak, 0:1] * axis[weak]
    ap /= np.linalg.norm(ap, axis=1, keepdims=True)
    lat = np.cross(axis, ap)
    col = lambda j: np.array([row[j] for row in rows], dtype=np.float64)  # noqa: E731
    return _Segments(a, b, col(2), col(3), col(4), col(5), ap, lat, axis,
                     np.array([row[6] for row in rows], dtype=np.int64))


def _segment_field(p: np.ndarray, s: _Segments) -> tuple[np.ndarray, np.ndarray]:
    """(n_points, n_segments) signed field of each tube segment (negative inside), and each
    point's Euclidean distance to the segment's axis.

    The field equals the Euclidean distance for round sections and stays about 1-Lipschitz for
    tapered and elliptic ones. Written with elementwise +, *, / and sqrt only (no BLAS, no
    einsum), so a point's values are bitwise the same whichever block and segment subset they
    are evaluated in.
    """
    px, py, pz = p[:, 0:1], p[:, 1:2], p[:, 2:3]
    bax, bay, baz = (s.b - s.a).T
    qx, qy, qz = px - s.a[:, 0], py - s.a[:, 1], pz - s.a[:, 2]
    t = qx * bax
    t += qy * bay
    t += qz * baz
    t /= bax * bax + bay * bay + baz * baz
    np.clip(t, 0.0, 1.0, out=t)
    qx -= t * bax
    qy -= t * bay
    qz -= t * baz
    r = t * (s.rb - s.ra)
    r += s.ra
    rk = t * (s.kb - s.ka)
    rk += s.ka
    rk *= r
    field = np.zeros_like(t)
    for vec, scale in ((s.lat, r), (s.ap, rk), (s.axis, r)):
        u = qx * vec[:, 0]
        u += qy * vec[:, 1]
        u += qz * vec[:, 2]
        u /= scale
        u *= u
        field += u
    np.sqrt(field, out=field)
    field -= 1.0
    field *= rk
    return field, np.sqrt(qx * qx + qy * qy + qz * qz)


def _branch_values(field: np.ndarray, dist: np.ndarray, branch: np.ndarray) -> np.ndarray:
    """Each branch's field at each point: that of its segment nearest to the point.

    A sweep, not a union of capped segments: where the section changes along a branch
    (taper, tracheomalacia) a union would let each segment's end cap bulge over its
    neighbour and ripple the surface. Columns are grouped by branch (`branch` sorted).
    """
    starts = np.r_[0, np.nonzero(np.diff(branch))[0] + 1, len(branch)]
    rows = np.arange(field.shape[0])
    out = np.empty((field.shape[0], len(starts) - 1))
    for g, (s0, s1) in enumerate(zip(starts[:-1], starts[1:])):
        out[:, g] = field[rows, s0 + np.argmin(dist[:, s0:s1], axis=1)]
    return out


def _two_min_blend(per_branch: np.ndarray) -> np.ndarray:
    """Smooth union: polynomial smooth-min of the two nearest branches at each point.

    Depends only on the two smallest branch values, so dropping a branch more than BLEND_MM
    above the nearest one leaves the result bit for bit unchanged (what makes the per-block
    culling exact).
    """
    if per_branch.shape[1] == 1:
        return per_branch[:, 0]
    two = np.partition(per_branch, 1, axis=1)
    m1, m2 = two[:, 0], two[:, 1]
    gap = m2 - m1
    far = gap >= BLEND_MM
    h = 0.5 + 0.5 * np.where(far, 0.0, gap) / BLEND_MM
    blended = m2 * (1.0 - h) + m1 * h - BLEND_MM * h * (1.0 - h)
    return np.where(far, m1, blended)


@dataclass
class _Field:
    segments: _Segments
    top: np.ndarray
    up: np.ndarray

    def evaluate(self, p: np.ndarray, segments: _Segments | None = None) -> np.ndarray:
        s = self.segments if segments is None else segments
        union = _two_min_blend(_branch_values(*_segment_field(p, s), s.branch))
        cut = (p[:, 0] - self.top[0]) * self.up[0] + (p[:, 1] - self.top[1]) * self.up[1] \
            + (p[:, 2] - self.top[2]) * self.up[2]
        return np.maximum(union, cut)  # flat cut at the trachea top

    def culling(self, centers: np.ndarray, half_diag: float) -> list[np.ndarray]:
        """For each cube (center, half diagonal): the segments that can matter inside it.

        Exact: a dropped segment is never the nearest of its branch anywhere in the cube
        (distance bounds), and a dropped branch is everywhere more than BLEND_MM above the
        nearest branch (field bounds, Lipschitz constant _LIPSCHITZ).
        """
        field, dist = _segment_field(centers, self.segments)
        br = self.segments.branch
        per_branch = _branch_values(field, dist, br)
        b_lb = per_branch - _LIPSCHITZ * half_diag
        b_ub = per_branch + _LIPSCHITZ * half_diag
        keep_branch = b_lb <= b_ub.min(axis=1, keepdims=True) + BLEND_MM
        starts = np.r_[0, np.nonzero(np.diff(br))[0] + 1]
        d_ub = np.minimum.reduceat(dist + half_diag, starts, axis=1)
        keep = keep_branch[:, br] & (dist - half_diag <= d_ub[:, br])
        return [np.nonzero(row)[0] for row in keep]


def _estimated_area(branches: list[_Branch]) -> float:
    area = 0.0
    for br in branches:
        a, b = br.radius_mm, br.radius_mm * br.ap_ratio
        perim = np.pi * (3 * (a + b) - np.sqrt((3 * a + b) * (a + 3 * b)))  # Ramanujan
        seg = np.linalg.norm(np.diff(br.points, axis=0), axis=1)
        area += float((0.5 * (perim[1:] + perim[:-1]) * seg).sum())
        if not any(c.parent == br.id for c in branches):
            area += 2 * np.pi * br.radius_mm[-1] ** 2
    return area


def _marching_cubes(fld: _Field, lo: np.ndarray, hi: np.ndarray, h: float) -> TriMesh:
    """Zero level of `fld` on the grid lo + h*i, evaluated and meshed block by block near it."""
    from skimage.measure import marching_cubes

    n = int(np.clip(round(_BLOCK_MM / h), 8, 16))  # block edge in voxels (small arrays)
    dims = np.ceil((hi - lo) / h).astype(np.int64) + 1  # samples per axis
    nb = -(-(dims - 1) // n)
    bidx = np.stack(np.meshgrid(*(np.arange(k) for k in nb), indexing="ij"), -1).reshape(-1, 3)
    half_diag = 0.5 * np.sqrt(3.0) * n * h
    centers = lo + (bidx * n + 0.5 * n) * h
    # a block holds surface only if the field can vanish in one of its 8 sub-cubes
    sub = (bidx[:, None, :] * n + (np.indices((2, 2, 2)).reshape(3, -1).T[None] + 0.5) * (n / 2))
    sub_centers = lo + sub.reshape(-1, 3) * h
    coarse = np.concatenate([fld.evaluate(sub_centers[i : i + 4096])
                             for i in range(0, len(sub_centers), 4096)])
    band = np.nonzero((np.abs(coarse) <= _LIPSCHITZ * half_diag / 2).reshape(-1, 8).any(axis=1))[0]
    kept = fld.culling(centers[band], half_diag)
    eps = 1e-3 * h  # no sample exactly on the level: vertices stay strictly inside edges
    offsets = np.stack(np.meshgrid(*([np.arange(n + 1)] * 3), indexing="ij"), -1).reshape(-1, 3)
    all_keys, all_pos, all_faces, base = [], [], [], 0
    for bi, keep in zip(band, kept):
        o = bidx[bi] * n
        segs = fld.segments.take(keep)
        gidx = o + offsets
        inside = (gidx < dims).all(axis=1)
        vals = np.full(len(offsets), 10.0 * h)
        vals[inside] = fld.evaluate(lo + gidx[inside] * h, segs)
        vals[np.abs(vals) < eps] = eps
        vol = vals.reshape(n + 1, n + 1, n + 1)
        if vol.min() > 0 or vol.max() < 0:
            continue
        verts, faces, _, _ = marching_cubes(vol, 0.0)
        # identify each vertex by its grid edge (cell index + axis) so blocks stitch exactly
        frac = np.abs(verts - np.round(verts))
        ax = np.argmax(frac, axis=1)
        cell = np.round(verts).astype(np.int64)
        rows = np.arange(len(verts))
        cell[rows, ax] = np.floor(verts[rows, ax]).astype(np.int64)
        step = np.eye(3, dtype=np.int64)[ax]
        f0 = vol[cell[:, 0], cell[:, 1], cell[:, 2]]
        c1 = cell + step
        f1 = vol[c1[:, 0], c1[:, 1], c1[:, 2]]
        g = o + cell
        pos = lo + (g + (f0 / (f0 - f1))[:, None] * step) * h
        all_keys.append(((g[:, 0] * dims[1] + g[:, 1]) * dims[2] + g[:, 2]) * 3 + ax)
        all_pos.append(pos)
        all_faces.append(faces.astype(np.int64) + base)
        base += len(verts)
    if not all_faces:
        raise GeometryError("sample: the implicit airway field has no surface on the grid")
    keys = np.concatenate(all_keys)
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    faces = inverse.reshape(-1)[np.concatenate(all_faces)]
    distinct = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[distinct]  # none expected (no sample lies on the level), but never keep one
    mesh = TriMesh(np.concatenate(all_pos)[first], faces)
    if mesh.volume() < 0:
        mesh = TriMesh(mesh.vertices, mesh.faces[:, ::-1].copy())
    return mesh


def _check_closed(mesh: TriMesh) -> None:
    """One closed, outward, genus-0 manifold solid, or GeometryError.

    manifold3d refuses any mesh that is not a closed oriented 2-manifold, so building the
    Manifold is the watertightness check.
    """
    try:
        solid = mesh.to_manifold()
    except ValueError as exc:
        raise GeometryError(f"sample: marching cubes gave an invalid lumen ({exc})") from exc
    if solid.genus() != 0 or len(solid.decompose()) != 1 or solid.volume() <= 0:
        raise GeometryError(
            f"sample: lumen is not one outward genus-0 solid (genus {solid.genus()}, "
            f"{len(solid.decompose())} components, volume {solid.volume():.1f} mm3)"
        )


def make_sample(params: SampleParams = SampleParams()) -> Sample:
    """Build the sample airway: lumen mesh, centerline polylines and the true tree."""
    if params.seed < 0:
        raise InputError(f"seed {params.seed} is negative", fix="use --seed 0 or a positive integer")
    if not 10_000 <= int(params.target_triangles) <= 5_000_000:
        raise InputError(f"target triangles {params.target_triangles} out of range",
                         fix="use --triangles between 10000 and 5000000")
    t0 = time.perf_counter()
    branches = _build_branches(params)
    trachea = branches[0]
    up = trachea.points[0] - trachea.points[1]
    up /= np.linalg.norm(up)
    # the flat cut lies just above the first centerline point, so the whole centerline is
    # strictly inside the lumen (a centerline importer would trim a point on the cut)
    top = trachea.points[0] + _TOP_MARGIN_MM * up
    h = float(np.sqrt(_TRI_PER_AREA_VOX * _estimated_area(branches) / params.target_triangles))
    segs = _segments(branches, top_ext_mm=2.0 * float(trachea.radius_mm[0]))
    fld = _Field(segs, top, up)
    rmax = float(np.max(np.r_[segs.ra, segs.rb]))
    pts = np.vstack([segs.a, segs.b])
    lo = np.floor((pts.min(axis=0) - rmax - 3 * h) / h) * h
    hi = pts.max(axis=0) + rmax + 3 * h
    lumen = _marching_cubes(fld, lo, hi, h)
    _check_closed(lumen)
    polylines = [br.points.copy() for br in branches]
    truth = _truth(params, branches, lumen, h, top, up)
    truth["build_s"] = round(time.perf_counter() - t0, 3)
    return Sample(lumen, polylines, truth)


def _truth(params: SampleParams, branches: list[_Branch], lumen: TriMesh, h: float,
           top: np.ndarray, up: np.ndarray) -> dict:
    r6 = lambda a: np.round(np.asarray(a, dtype=np.float64), 6).tolist()  # noqa: E731
    trachea = branches[0]
    lower = trachea.ap_ratio[len(trachea.ap_ratio) // 2 :]
    lo, hi = lumen.bbox()
    return {
        "version": 1,
        "units": "mm",
        "frame": "+x patient right, +y anterior, +z superior; carina at the origin",
        "params": asdict(params),
        "trachea": {
            "top": r6(top),
            "axis": r6(up),
            "top_note": f"centre of the flat top cut; the centerline starts {_TOP_MARGIN_MM} mm below it",
            "axis_note": "unit normal of the flat top cut, pointing out of the lumen (upwards)",
            "length_mm": round(_arc_length(trachea.points), 4),
            "radius_mm": round(float(np.sqrt(trachea.radius_mm[0] ** 2 * trachea.ap_ratio[0])), 4),
            "ap_lat_ratio_lower_half": round(float(lower.min()), 4),
        },
        "branches": [
            {
                "id": br.id,
                "parent": br.parent,
                "generation": br.generation,
                "name": br.name,
                "lobar": br.lobar,
                "radius_mm": round(float(np.mean(np.sqrt(br.radius_mm**2 * br.ap_ratio))), 4),
                "length_mm": round(_arc_length(br.points), 4),
                "points": r6(br.points),
            }
            for br in branches
        ],
        "mesh": {
            "triangles": lumen.n_faces,
            "volume_mm3": round(lumen.volume(), 3),
            "bbox_mm": [r6(lo), r6(hi)],
            "voxel_mm": round(h, 6),
        },
    }


def write_sample(outdir: str | Path, params: SampleParams = SampleParams()) -> dict[str, Path]:
    """Build the sample and write lumen.stl, centerline.csv, centerline.igs, truth.json."""
    return save_sample(outdir, make_sample(params))


def save_sample(outdir: str | Path, sample: Sample) -> dict[str, Path]:
    """Write an already built sample into `outdir` (staged: all files or none)."""
    from moldtools.core.io.iges_write import write_iges_curves
    from moldtools.core.io.mesh_io import write_stl
    from moldtools.core.io.staging import staged_output

    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise InputError("exists and is not a folder", path=outdir, fix="give a folder path")
    names = ("lumen.stl", "centerline.csv", "centerline.igs", "truth.json")
    with staged_output(outdir) as tmp:
        write_stl(tmp / names[0], sample.lumen, name="moldtools sample lumen")
        with open(tmp / names[1], "w", newline="\n") as fh:
            fh.write("x,y,z,branch\n")
            for bid, pl in enumerate(sample.polylines):
                fh.writelines(f"{x:.6f},{y:.6f},{z:.6f},{bid}\n" for x, y, z in pl)
        write_iges_curves(tmp / names[2], sample.polylines, kind="cubic")
        truth = {k: v for k, v in sample.truth.items() if k != "build_s"}  # byte-identical files
        (tmp / names[3]).write_text(json.dumps(truth, indent=1) + "\n")
    return {name: outdir.resolve() / name for name in names}
