"""Pull direction of a mold part from its own cavity facets (ARCHITECTURE.md, "Reading the
paper precisely" and "Pitfalls").

The paper gives pull directions only for A and B (+/- the main-plane normal). A part comes
off the cast along d if no facet of its cavity surface moves into the silicone by more than
the silicone can give. With n_i the facet's outward normal (pointing from the part into the
cavity), the facet advances into the cast when n_i . d > 0.

Slack from Eq. 1. Eq. 1 bounds how far a part may wrap a tube of inner radius r, wall w and
squeezed wall c (the least wall left, 0.8 mm of the 2 mm: moldtools.core.params): the A-side opening theta must exceed
theta_min = 180 - 2 alpha with cos(alpha) = (r + c) / (r + w). Read on the facets: a part
that wraps the tube's outer circle (radius R = r + w) by delta beyond its equator has its
last cavity facet (the lip) at n . d = sin(delta), and the lip slides past the axis at
distance R cos(delta); the wall stays >= c while R cos(delta) >= r + c, i.e. delta <= alpha.
So every cavity facet may face the motion by up to alpha:

    n_i . d <= slack_i = sin(alpha(r_i)) = sin((180 - theta_min(r_i)) / 2)

with r_i the radius of the branch nearest to the facet (r = 4 mm: theta_min = 106.26 deg,
alpha = 36.87 deg, slack = 0.6). The cone is a model of a circular tube; bifurcations and
the carina are not circles, so `moldtools.core.steps.s11_checks.check_demolding` (moving the part) is
the truth and this cone is the way to find a direction worth checking.

Facet normals of a marching-cubes surface scatter by tens of degrees around the surface's
normal; the silicone does not see that texture, so normals are averaged over about
`smoothing_mm` of the cavity surface first (face -> vertex -> face rounds).

The LP: maximise t subject to (n_i / s_i) . d + t <= 1 for all facets, c . d = 1 (d on the
plane tangent to the unit sphere at c, so |d| >= 1 and a feasible d is feasible once
normalised), |d_k| <= 2, with rows added as they are violated (constraint generation). c starts at the nominal direction (+/- main-plane normal for
A/B) and at the direction away from the mean cavity normal, and is re-centred on the
solution until it stops moving. An empty cone (t < 0 at the best direction) means the part
needs another cut: the result says so and carries no direction.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from moldtools.core.steps.s06_criticality import theta_min_deg
from moldtools.core.geometry.distance import MeshDistance
from moldtools.core.geometry.lp import linprog_min
from moldtools.core.errors import InputError
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.params import WallParams, check_numbers
from moldtools.core.geometry.tree import CenterlineTree
from moldtools.core.geometry.placement import point_text


@dataclass
class PullParams:
    """radius_mm: None = the radius of the branch nearest to each facet, a number = one radius
    for all (4 mm gives the paper's general 106 deg); facet_tol_mm: a part face is a cavity
    facet if its centroid lies this close to the cavity surface; smoothing_mm: normal
    averaging length. The wall and squeezed wall of Eq. 1 come from `WallParams`."""

    radius_mm: float | None = None
    facet_tol_mm: float = 0.01
    smoothing_mm: float = 1.0

    def validate(self) -> None:
        check_numbers(self, "pull", positive=("radius_mm", "facet_tol_mm"), non_negative=("smoothing_mm",))


@dataclass
class PullResult:
    """direction: unit pull direction, None when the cone is empty (the part needs another
    cut); margin: min_i (slack_i - n_i . d) at the best direction found (< 0: infeasible);
    worst_point: centroid of the facet that limits the direction (mm); binding_points: the
    places (mm, >= _BINDING_APART_MM apart, most limiting first) whose facets limit it about as
    much: where the cone is empty they are the facets that face each other across the part."""

    direction: np.ndarray | None
    margin: float
    feasible: bool
    n_facets: int
    n_constraints: int
    best_direction: np.ndarray
    worst_point: np.ndarray | None
    worst_angle_deg: float
    allowed_angle_deg: float
    lp_solves: int
    time_s: float
    message: str = ""
    binding_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def to_dict(self) -> dict:
        return {
            "direction": None if self.direction is None else [round(float(x), 6) for x in self.direction],
            "feasible": self.feasible,
            "margin": round(self.margin, 6),
            "n_facets": self.n_facets,
            "n_constraints": self.n_constraints,
            "worst_point_mm": None if self.worst_point is None else [round(float(x), 3) for x in self.worst_point],
            "worst_angle_deg": round(self.worst_angle_deg, 3),
            "allowed_angle_deg": round(self.allowed_angle_deg, 3),
            "lp_solves": self.lp_solves,
            "time_s": round(self.time_s, 4),
            "message": self.message,
        }


def facet_slack(radius_mm: float, wall_mm: float = 2.0, squeezed_wall_mm: float = 0.8) -> float:
    """sin(alpha) with alpha = (180 - theta_min) / 2 from Eq. 1 (see the module docstring)."""
    alpha = math.radians(0.5 * (180.0 - theta_min_deg(radius_mm, wall_mm, squeezed_wall_mm)))
    return math.sin(alpha)


class CavitySurface:
    """The cavity surface (TBT gross shape) for facet look-ups: exact distance, and a KD-tree
    over its vertices that rules out faces far from it cheaply."""

    def __init__(self, cavity: TriMesh):
        self.mesh = cavity
        self.distance = MeshDistance(cavity)
        self.vertex_tree = cKDTree(cavity.vertices)
        tri = cavity.triangles
        self.max_edge_mm = float(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max())


def cavity_facets(part: TriMesh, cavity: CavitySurface, tol_mm: float = 0.01) -> np.ndarray:
    """Indices of the part's faces that lie on the cavity surface: centroid within `tol_mm`
    of it and facing the other way (the part's outward normal points into the cavity)."""
    centroids = part.triangles.mean(axis=1)
    # a point on a cavity face lies within one edge length of one of its corners
    reach = tol_mm + cavity.max_edge_mm
    cand = np.flatnonzero(cavity.vertex_tree.query(centroids, distance_upper_bound=reach)[0] <= reach)
    dist, _, face = cavity.distance.closest_points(centroids[cand])
    near = cand[dist <= tol_mm]
    face = face[dist <= tol_mm]
    n_part = part.face_normals()[near]
    n_cav = cavity.mesh.face_normals()[face]
    return near[np.einsum("ij,ij->i", n_part, n_cav) < -0.5]


def branch_radius_at(points: np.ndarray, tree: CenterlineTree, spacing_mm: float = 0.5) -> np.ndarray:
    """Radius (mm) of the branch whose centerline passes nearest to each point."""
    pts, radius = [], []
    for b in tree.branches:
        if not (np.isfinite(b.radius_mm) and b.radius_mm > 0):
            raise InputError(f"branch {b.id} has no measured radius, needed for the pull-direction slack",
                             fix="build the tree with the lumen (radius measured) or set a fixed radius")
        seg = np.diff(b.points, axis=0)
        for p, s in zip(b.points[:-1], seg):
            n = max(1, int(np.ceil(np.linalg.norm(s) / spacing_mm)))
            pts.append(p + np.linspace(0.0, 1.0, n, endpoint=False)[:, None] * s)
            radius.append(np.full(n, b.radius_mm))
        pts.append(b.points[-1:])
        radius.append([b.radius_mm])
    _, idx = cKDTree(np.vstack(pts)).query(np.asarray(points, float).reshape(-1, 3))
    return np.concatenate(radius)[idx]


def facet_slacks(part: TriMesh, facets: np.ndarray, tree: CenterlineTree | None,
                 params: PullParams = PullParams(), wall: WallParams = WallParams()) -> np.ndarray:
    """Slack per cavity facet: Eq. 1 with the nearest branch's radius (or params.radius_mm)."""
    if params.radius_mm is not None:
        return np.full(len(facets), facet_slack(params.radius_mm, wall.wall_mm, wall.squeezed_wall_mm))
    if tree is None:
        raise InputError("per-branch slack needs the centerline tree", fix="pass the tree or set radius_mm")
    radii = branch_radius_at(part.triangles[facets].mean(axis=1), tree)
    table = {r: facet_slack(r, wall.wall_mm, wall.squeezed_wall_mm) for r in np.unique(radii)}
    return np.array([table[r] for r in radii])


def smoothed_normals(part: TriMesh, facets: np.ndarray, smoothing_mm: float) -> np.ndarray:
    """Unit normals of the given faces, area-weighted averages over ~smoothing_mm of their
    own patch: face -> vertex -> face rounds, a random walk whose spread grows as sqrt(rounds)
    edge lengths, so (smoothing / edge)^2 rounds."""
    faces = part.faces[facets]
    n = part.face_normals(normalize=False)[facets]  # |n| = 2 area: area weighting
    if len(faces) and smoothing_mm > 0:
        tri = part.vertices[faces]
        edge = float(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).mean())
        rounds = int(np.ceil((smoothing_mm / max(edge, 1e-9)) ** 2))
        # the facets' own vertices, numbered compactly: the sums run over the cavity patch only
        _, flat = np.unique(faces.ravel(), return_inverse=True)
        flat = flat.ravel()
        faces = flat.reshape(-1, 3)
        nv = int(flat.max()) + 1
        for _ in range(rounds):
            vn = np.stack([np.bincount(flat, weights=np.repeat(n[:, k], 3), minlength=nv) for k in range(3)], axis=1)
            n = vn[faces].sum(axis=1)
            n /= max(float(np.abs(n).max()), 1e-300)  # rescale each round: sums grow ~6x per round
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(length > 0, length, 1.0)


_NO_ROWS = np.zeros((0, 3))
# A given direction slides along rigid faces if it faces none by more than this (a cosine: 6e-4
# deg, 1 um of interference per 100 mm of pull): the float32 corners of a planar parting face
# tilt its normal by ~1e-6, the LP's tolerance is 1e-7. The LP itself asks for <= 0: a
# direction at this tolerance moved along a 100 mm2 face would overlap it measurably.
RIGID_TOL = 1e-5


# the LP's objective (max t), equality's right side and bounds: |d_k| <= 2, t <= 2
_C, _B_EQ = np.array([0.0, 0.0, 0.0, -1.0]), np.array([1.0])
_LOWER, _UPPER = np.array([-2.0, -2.0, -2.0, -np.inf]), np.array([2.0, 2.0, 2.0, 2.0])


def _solve(q: np.ndarray, centre: np.ndarray, rigid: np.ndarray = _NO_ROWS) -> tuple[np.ndarray | None, int]:
    """max t s.t. q d + t <= 1, rigid d <= 0, centre . d = 1, |d_k| <= 2: the normalised d
    (None if the LP fails, e.g. the rigid rows leave no direction) and the rows used. Rows are
    added as they are violated (constraint generation): the few facets that face the motion
    most bind, the thousands of others never do. Rigid rows (faces against rigid neighbours,
    a few distinct normals) are all in from the start."""
    order = np.argsort(-(q @ centre))
    rows = order[:min(len(q), 64)]
    a_rigid = np.hstack([rigid, np.zeros((len(rigid), 1))])
    for _ in range(len(q) // 64 + 2):  # each round adds rows, so this bound is never hit
        a_ub = np.vstack([np.hstack([q[rows], np.ones((len(rows), 1))]), a_rigid])
        x = linprog_min(_C, a_ub, np.concatenate([np.ones(len(rows)), np.zeros(len(rigid))]),
                        np.array([[*centre, 0.0]]), _B_EQ, _LOWER, _UPPER)
        if x is None:
            return None, len(rows) + len(rigid)
        d, t = x[:3], x[3]
        # rows violated beyond the solver's own feasibility tolerance and not yet in the LP
        viol = np.setdiff1d(np.flatnonzero(q @ d + t > 1.0 + 1e-7), rows)
        if len(viol) == 0:
            return d / np.linalg.norm(d), len(rows) + len(rigid)
        worst = viol[np.argsort(-(q[viol] @ d))[:64]]
        rows = np.union1d(rows, worst)
    return None, len(rows) + len(rigid)


@dataclass
class ApproachLimit:
    """A constraint learnt from moving the part (the demolding check): the part's point `point`
    came too close to the lumen moving towards `toward` (unit); the pull may face `toward` by
    at most `slack` (a cosine), like a facet's normal."""

    point: np.ndarray
    toward: np.ndarray
    slack: float


@dataclass
class PartCone:
    """What the pull LP of one part needs, found once: its cavity facets' centroids (mm),
    smoothed unit normals and slacks. `solve` may then run again with learnt limits."""

    name: str
    nominal: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    slack: np.ndarray

    def solve(self, limits: list[ApproachLimit] = (), rigid: np.ndarray = _NO_ROWS,
              nominal: np.ndarray | None = None) -> PullResult:
        """The pull with learnt `limits`, rigid contact normals `rigid`, starting at `nominal`
        (default: the part's own)."""
        return cone_direction(self.points, self.normals, self.slack, self.nominal if nominal is None else nominal,
                              self.name, limits, rigid)


def part_cone(part: TriMesh, facets: np.ndarray, nominal: np.ndarray, slack: float | np.ndarray,
              smoothing_mm: float = 1.0, name: str = "part") -> PartCone:
    """The cone data of `part` from its cavity faces `facets` (indices into part.faces);
    slack per facet or one number (see the module docstring)."""
    facets = np.asarray(facets, dtype=np.int64)
    s = np.broadcast_to(np.asarray(slack, float), (len(facets),)).copy()
    if np.any(s <= 0):
        raise InputError("pull-direction slack must be > 0", fix="check the wall, the squeezed wall and the radius")
    normals = smoothed_normals(part, facets, smoothing_mm)
    return PartCone(name, np.asarray(nominal, float).reshape(3), part.triangles[facets].mean(axis=1), normals, s)


def pull_direction(part: TriMesh, facets: np.ndarray, nominal: np.ndarray,
                   slack: float | np.ndarray, smoothing_mm: float = 1.0,
                   name: str = "part", limits: list[ApproachLimit] = ()) -> PullResult:
    """The pull direction of `part` from its cavity faces `facets`, starting from `nominal`
    (see `part_cone`); `limits` are further rows of the same kind (see `ApproachLimit`)."""
    return part_cone(part, facets, nominal, slack, smoothing_mm, name).solve(limits)


# Facets whose normalised advance (n . d / slack) is within _BINDING_TOL of the largest count as
# limiting the direction: 5 % of the allowed advance, well above the LP's tolerance and the
# few-percent scatter of smoothed normals, so a facet the LP balances against the worst one is
# found (an empty cone has at least two, facing each other). Points closer than
# _BINDING_APART_MM (a facet's size on these meshes) are one place.
_BINDING_TOL = 0.05
_BINDING_APART_MM = 1.0
_BINDING_MAX = 4


def _binding_points(points: np.ndarray, advance: np.ndarray) -> np.ndarray:
    """Up to _BINDING_MAX distinct places among the facets that limit the direction."""
    near = np.flatnonzero(advance >= advance.max() - _BINDING_TOL)
    chosen: list[np.ndarray] = []
    for i in near[np.argsort(-advance[near])]:
        if all(np.linalg.norm(points[i] - c) >= _BINDING_APART_MM for c in chosen):
            chosen.append(points[i])
            if len(chosen) == _BINDING_MAX:
                break
    return np.array(chosen).reshape(-1, 3)


def cone_direction(points: np.ndarray, normals: np.ndarray, slack: np.ndarray, nominal: np.ndarray,
                   name: str = "part", limits: list[ApproachLimit] = (), rigid: np.ndarray = _NO_ROWS) -> PullResult:
    """The best pull direction for cavity facets at `points` with unit `normals` and `slack`,
    plus `limits`, starting from `nominal` (see the module docstring for the LP). `rigid`: unit
    outward normals of the part's faces that touch rigid neighbours (other mold parts, the
    core plate), which the pull may not face at all (see s13_assembly)."""
    t0 = time.perf_counter()
    nominal = np.asarray(nominal, float).reshape(3)
    nominal = nominal / np.linalg.norm(nominal)
    rigid = np.asarray(rigid, float).reshape(-1, 3)
    n_facets = len(points)

    def sliding(d: np.ndarray) -> bool:
        return not len(rigid) or float((rigid @ d).max()) <= RIGID_TOL

    if n_facets == 0 and sliding(nominal):
        return PullResult(nominal, float("inf"), True, 0, len(rigid), nominal, None, -90.0, 90.0, 0,
                          time.perf_counter() - t0, f"{name}: touches no cavity facet; nominal direction kept")
    s = slack
    if limits:
        normals = np.vstack([normals, [lim.toward for lim in limits]])
        s = np.concatenate([s, [lim.slack for lim in limits]])
        points = np.vstack([points, [lim.point for lim in limits]])
    q = normals / s[:, None]

    def rel_margin(d: np.ndarray) -> float:
        # a direction that runs into a rigid neighbour is worse than any cavity margin
        if not sliding(d):
            return -np.inf
        return float(1.0 - (q @ d).max()) if len(q) else 1.0

    mean_n = normals[:n_facets].mean(axis=0) if n_facets else np.zeros(3)
    starts = [nominal]
    if np.linalg.norm(mean_n) > 1e-6:
        starts.append(-mean_n / np.linalg.norm(mean_n))
    if len(rigid):  # away from the rigid neighbours
        away = -rigid.mean(axis=0)
        if np.linalg.norm(away) > 1e-6:
            starts.append(away / np.linalg.norm(away))
    best, best_m, solves, n_rows = nominal, rel_margin(nominal), 0, 0
    for centre in starts:
        d, m = centre, rel_margin(centre)
        for _ in range(8):
            new, rows = _solve(q, d, rigid) if len(q) else _solve(np.zeros((1, 3)), d, rigid)
            solves += 1
            n_rows = max(n_rows, rows)
            # re-centre while the true margin of the normalised direction improves
            if new is None or rel_margin(new) <= m + 1e-9:
                break
            d, m = new, rel_margin(new)
        if m > best_m:
            best, best_m = d, m
    if not sliding(best):
        k = int(np.argmax(rigid @ best))
        return PullResult(None, -1.0, False, n_facets, n_rows, best, None, 90.0, 0.0, solves,
                          time.perf_counter() - t0,
                          f"{name}: no pull direction clears both the cast and the rigid neighbours in place "
                          f"(a contact face of normal {np.round(rigid[k], 3).tolist()} is in the way)")
    if n_facets == 0:
        return PullResult(best, float("inf"), True, 0, n_rows, best, None, -90.0, 90.0, solves,
                          time.perf_counter() - t0, f"{name}: touches no cavity facet; pull away from its neighbours")
    proj = normals @ best
    k = int(np.argmax(proj - s))
    margin = float((s - proj).min())
    worst = points[k]
    worst_deg = math.degrees(math.asin(float(np.clip(proj[k], -1.0, 1.0))))
    allowed_deg = math.degrees(math.asin(float(np.clip(s[k], 0.0, 1.0))))
    feasible = margin >= 0.0
    if feasible:
        msg = f"{name}: pull along {np.round(best, 4).tolist()}, margin {margin:.3f}"
    else:
        msg = (f"{name}: no pull direction: the cavity facet at {point_text(worst, 1)} faces the best "
               f"motion by {worst_deg:.1f} deg, {allowed_deg:.1f} deg allowed; the part needs another cut")
    return PullResult(best if feasible else None, margin, feasible, n_facets, n_rows, best,
                      worst, worst_deg, allowed_deg, solves, time.perf_counter() - t0, msg,
                      _binding_points(points, q @ best))


def part_pull_cone(name: str, part: TriMesh, cavity: CavitySurface, frame, tree: CenterlineTree | None,
                   params: PullParams = PullParams(), wall: WallParams = WallParams()) -> PartCone:
    """The cone of a named mold part: its cavity facets on `cavity` (the TBT gross shape,
    built once per design and shared by its parts), Eq. 1 slack, starting from +normal for A
    parts and -normal for B parts (the paper's directions). `.solve()` gives the pull."""
    nominal = frame.normal if name.startswith("A") else -frame.normal
    facets = cavity_facets(part, cavity, params.facet_tol_mm)
    slack = facet_slacks(part, facets, tree, params, wall)
    return part_cone(part, facets, nominal, slack, params.smoothing_mm, name)
