"""The cutting mesh (paper 3.3.1, 4.3, Fig. 12) and the split of the main body into A and B.

The cutting mesh is a heightfield over the main plane: a grid on the plane (frame local xz)
covering the body's section, with the grid points near the projected centerline removed, is
triangulated together with the projected centerline so that every centerline edge is a mesh
edge (a constrained triangulation: plain Delaunay drops edges), and the centerline vertices are
lifted back to their out-of-plane offset (local y) while the grid stays at y = 0. Each terminal
branch is extended along its end direction past the blind cap, and the trachea straight up
through the top of the body, so the surface crosses the cavity cleanly at its ends.

A heightfield holds one height per point of the plane, so branches whose projections cross or
overlap (out-of-plane anatomy) cannot all be mesh edges. Rule: of two conflicting pieces, the
branch of higher generation gives way (ties: the smaller radius, then the higher id; extension
segments give way to every real branch); its conflicting edge is dropped from the constraints
(or, for a vertex lying on another branch's projection, the vertex is dropped), with a warning
naming both branches. Dropped edges are not in `edge_faces` and get no theta.

`split_body` closes the heightfield into a solid (surface, far cap at local y = top, side walls
outside the body) and cuts the body with manifold3d: A = body inside it (+normal side), B = rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from moldtools.core.errors import GeometryError, InputError
from moldtools.core.geometry.mesh import TriMesh, box_centre
from moldtools.core.params import WallParams, check_numbers
from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.geometry.tree import CenterlineTree
from moldtools.core.geometry.placement import point_text


@dataclass
class CuttingMeshParams:
    """Parameters of the cutting mesh (lengths in mm)."""

    grid_mm: float = 5.0  # grid spacing on the main plane (paper: 5 mm)
    overhang_mm: float = 5.0  # grid extends this far past the body box, so the surface crosses it fully
    tip_extension_mm: float | None = None  # None: 1.5 x (branch radius + wall) past each terminal end
    overlap_tol_mm: float = 0.05  # projected pieces closer than this count as overlapping
    grid_height: str = "plane"  # "plane": grid on the main plane (paper); "centerline": see _grid_heights

    def validate(self) -> None:
        check_numbers(self, "cutting mesh", positive=("grid_mm", "tip_extension_mm", "overlap_tol_mm"),
                      non_negative=("overhang_mm",))
        if self.grid_height not in ("plane", "centerline"):
            raise InputError(f"grid_height={self.grid_height!r} is not known", fix='use "plane" (paper) or "centerline"')


@dataclass
class CuttingMesh:
    """The open cutting surface (world mm, normals towards A = +main-plane normal)."""

    surface: TriMesh
    edge_faces: dict[tuple[int, int], tuple[int, int]]  # (branch id, edge index) -> the two faces
    threshold_mm: float  # median projected centerline edge length (grid clearance)
    warnings: list[str] = field(default_factory=list)
    local: TriMesh | None = None  # the same surface in frame-local coordinates
    rect_local: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # x0, x1, z0, z1 of the grid
    n_centerline_edges: int = 0  # centerline edges in the tree (kept or dropped)


# --- 2D geometry helpers ------------------------------------------------------------------
def _point_segment_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances of points p (..., 2) to segments a-b (..., 2), broadcasting."""
    ab = b - a
    denom = np.einsum("...i,...i->...", ab, ab)
    t = np.einsum("...i,...i->...", p - a, ab) / np.where(denom > 0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(p - closest, axis=-1)


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])


def _first_crossing(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Smallest t in [0, 1] where p + t (q - p) meets one of the segments a-b; inf if none."""
    if len(a) == 0:
        return math.inf
    r, s = q - p, b - a
    den = r[0] * s[:, 1] - r[1] * s[:, 0]
    ok = np.abs(den) > 1e-12
    den = np.where(ok, den, 1.0)
    w = a - p
    t = (w[:, 0] * s[:, 1] - w[:, 1] * s[:, 0]) / den
    u = (w[:, 0] * r[1] - w[:, 1] * r[0]) / den
    hit = ok & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    return float(t[hit].min()) if hit.any() else math.inf


def _dist_to_segments(points: np.ndarray, seg_a: np.ndarray, seg_b: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """For each point, the distance to the nearest of the segments."""
    out = np.full(len(points), np.inf)
    if len(seg_a) == 0:
        return out
    for s in range(0, len(points), chunk):
        p = points[s : s + chunk, None, :]
        out[s : s + chunk] = _point_segment_dist(p, seg_a[None], seg_b[None]).min(axis=1)
    return out


# --- centerline graph in the plane --------------------------------------------------------
@dataclass
class _Graph:
    local: np.ndarray  # (n, 3) vertex positions, frame-local
    segments: list[tuple[int, int]]  # vertex index pairs
    seg_key: list[tuple[int, int] | None]  # (branch id, edge index), None for extensions
    seg_branch: list[int]  # branch id (extensions: their branch)
    seg_is_ext: list[bool]


def _centerline_graph(tree: CenterlineTree, frame: MainFrame) -> tuple[_Graph, dict[int, int], int]:
    """Deduplicated centerline vertices (a child's first point is its parent's last);
    also each branch's last vertex and the root vertex."""
    local: list[np.ndarray] = []
    last_index: dict[int, int] = {}
    g = _Graph(np.zeros((0, 3)), [], [], [], [])
    for b in tree.branches:
        pts = frame.to_local(b.points)
        if len(pts) < 2:
            raise InputError(f"centerline branch {b.id} has {len(pts)} point(s)", fix="give every branch at least two points")
        idx = []
        for k, p in enumerate(pts):
            if k == 0 and b.parent >= 0 and b.parent in last_index:
                idx.append(last_index[b.parent])
                continue
            idx.append(len(local))
            local.append(p)
        last_index[b.id] = idx[-1]
        for k in range(len(idx) - 1):
            g.segments.append((idx[k], idx[k + 1]))
            g.seg_key.append((b.id, k))
            g.seg_branch.append(b.id)
            g.seg_is_ext.append(False)
    g.local = np.array(local).reshape(-1, 3)
    return g, last_index, 0  # parents come first: the root branch's first point is vertex 0


def _add_extensions(g: _Graph, tree: CenterlineTree, frame: MainFrame, last_index: dict[int, int], root_vertex: int, rect,
                    params: CuttingMeshParams, wall_mm: float, threshold: float) -> None:
    """Terminal ends along their end direction past the cap; trachea straight up to the grid top."""
    x0, x1, z0, z1 = rect
    inset = 0.25 * params.grid_mm
    P, S = g.local[:, [0, 2]], np.array(g.segments)
    new = []
    for b in tree.branches:
        if b.children:
            continue
        pts = frame.to_local(b.points)
        d = pts[-1] - pts[-2]
        d /= max(np.linalg.norm(d), 1e-12)
        r = b.radius_mm if np.isfinite(b.radius_mm) else threshold
        length = params.tip_extension_mm if params.tip_extension_mm is not None else 1.5 * (r + wall_mm)
        end = pts[-1] + length * d
        # keep the end inside the grid rectangle (shorten along the same direction)
        scale = 1.0
        for axis, lo, hi in ((0, x0 + inset, x1 - inset), (2, z0 + inset, z1 - inset)):
            if end[axis] > hi and d[axis] > 0:
                scale = min(scale, (hi - pts[-1][axis]) / (end[axis] - pts[-1][axis]))
            if end[axis] < lo and d[axis] < 0:
                scale = min(scale, (lo - pts[-1][axis]) / (end[axis] - pts[-1][axis]))
        # stop halfway to the first other branch the extension would cross in projection
        v0 = last_index[b.id]
        others = [k for k, (a, c) in enumerate(g.segments) if v0 not in (a, c)]
        seg_a = np.vstack([P[S[others, 0]]] + [P[[v]] for v, _, _ in new])
        seg_b = np.vstack([P[S[others, 1]]] + [e[None, [0, 2]] for _, e, _ in new])
        t = _first_crossing(pts[-1][[0, 2]], (pts[-1] + scale * length * d)[[0, 2]], seg_a, seg_b)
        scale *= min(1.0, 0.5 * t)
        new.append((v0, pts[-1] + max(scale, 0.0) * length * d, b.id))
    root = tree.root_branch
    top = frame.to_local(root.points[:1])[0].copy()
    top[2] = z1  # on the grid's top edge: the trachea's cut runs out through the top of the body
    new.append((root_vertex, top, root.id))
    for start, end, bid in new:
        g.segments.append((start, len(g.local)))
        g.local = np.vstack([g.local, end[None]])
        g.seg_key.append(None)
        g.seg_branch.append(bid)
        g.seg_is_ext.append(True)


def _priority(tree: CenterlineTree) -> dict[int, tuple]:
    """Smaller key wins a projection conflict: lower generation, larger radius, lower id."""
    out = {}
    for b in tree.branches:
        r = b.radius_mm if np.isfinite(b.radius_mm) else 0.0
        out[b.id] = (b.generation, -r, b.id)
    return out


def _resolve_conflicts(g: _Graph, tree: CenterlineTree, tol: float) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Keep-masks for vertices and segments so the kept projection is a plane straight-line graph."""
    P = g.local[:, [0, 2]]
    S = np.array(g.segments, dtype=np.int64)
    prio = _priority(tree)
    seg_prio = [((1,) if ext else (0,)) + prio[bid] for bid, ext in zip(g.seg_branch, g.seg_is_ext)]
    # a vertex is as strong as the strongest segment using it
    vert_prio: list[tuple] = [(2,)] * len(P)
    for (a, b), sp in zip(S, seg_prio):
        vert_prio[a] = min(vert_prio[a], sp)
        vert_prio[b] = min(vert_prio[b], sp)
    keep_v = np.ones(len(P), dtype=bool)
    keep_s = np.ones(len(S), dtype=bool)
    clashes: dict[tuple[int, int], list[str]] = {}

    def note(winner: int, loser: int, what: str) -> None:
        clashes.setdefault((winner, loser), []).append(what)

    def desc(k: int) -> str:
        key = g.seg_key[k]
        return f"edge {key[1]} of branch {key[0]}" if key else f"the end extension of branch {g.seg_branch[k]}"

    # 1. vertices on top of vertices
    dvv = np.linalg.norm(P[:, None] - P[None], axis=-1)
    for i, j in zip(*np.nonzero(np.triu(dvv < tol, k=1))):
        if not (keep_v[i] and keep_v[j]):
            continue
        lose, win = (j, i) if vert_prio[i] <= vert_prio[j] else (i, j)
        keep_v[lose] = False
        note(vert_prio[win][-1], vert_prio[lose][-1], f"a vertex of branch {vert_prio[lose][-1]} coincides with one of branch {vert_prio[win][-1]}")
    # 2. vertices on segments they do not belong to
    dvs = _point_segment_dist(P[:, None], P[S[:, 0]][None], P[S[:, 1]][None])
    incident = (S[None, :, 0] == np.arange(len(P))[:, None]) | (S[None, :, 1] == np.arange(len(P))[:, None])
    for v, s in zip(*np.nonzero((dvs < tol) & ~incident)):
        if not (keep_v[v] and keep_s[s]):
            continue
        vb, sb = vert_prio[v][-1], g.seg_branch[s]
        if vert_prio[v] < seg_prio[s]:
            keep_s[s] = False
            note(vb, sb, f"{desc(s)} touches a vertex of branch {vb}")
        else:
            keep_v[v] = False
            note(sb, vb, f"a vertex of branch {vb} lies on {desc(s)}")
    keep_s &= keep_v[S[:, 0]] & keep_v[S[:, 1]]
    # 3. segments crossing or overlapping segments
    A, B = P[S[:, 0]], P[S[:, 1]]
    ai, bi, aj, bj = A[:, None], B[:, None], A[None], B[None]
    o1, o2 = _orient(ai, bi, aj), _orient(ai, bi, bj)
    o3, o4 = _orient(aj, bj, ai), _orient(aj, bj, bi)
    proper = (o1 * o2 < 0) & (o3 * o4 < 0)
    d = np.minimum.reduce([_point_segment_dist(aj, ai, bi), _point_segment_dist(bj, ai, bi),
                           _point_segment_dist(ai, aj, bj), _point_segment_dist(bi, aj, bj)])
    share = (S[:, None, 0] == S[None, :, 0]) | (S[:, None, 0] == S[None, :, 1]) | (S[:, None, 1] == S[None, :, 0]) | (S[:, None, 1] == S[None, :, 1])
    # segments sharing a vertex conflict only if they fold onto each other
    fold = np.zeros_like(share)
    si, sj = np.nonzero(share)
    for i, j in zip(si, sj):
        if i >= j:
            continue
        common = set(S[i]) & set(S[j])
        if len(common) == 2:
            fold[i, j] = True
            continue
        c = common.pop()
        oi = S[i][0] if S[i][1] == c else S[i][1]
        oj = S[j][0] if S[j][1] == c else S[j][1]
        if _point_segment_dist(P[oi], P[S[j][0]], P[S[j][1]]) < tol or _point_segment_dist(P[oj], P[S[i][0]], P[S[i][1]]) < tol:
            fold[i, j] = True
    conflict = np.triu((~share & (proper | (d < tol))) | fold, k=1)
    for i, j in zip(*np.nonzero(conflict)):
        if not (keep_s[i] and keep_s[j]):
            continue
        lose, win = (j, i) if seg_prio[i] <= seg_prio[j] else (i, j)
        keep_s[lose] = False
        note(g.seg_branch[win], g.seg_branch[lose], f"{desc(lose)} crosses {desc(win)}")
    warnings = []
    for (win, lose), items in sorted(clashes.items()):
        who = f"branch {lose} folds onto itself" if win == lose else f"branches {win} and {lose} cross or overlap"
        warnings.append(
            f"{who} in projection on the main plane (out-of-plane anatomy): branch {lose} gives way "
            f"({'; '.join(sorted(set(items)))}); dropped pieces are not cutting-mesh edges and get no theta"
        )
    return keep_v, keep_s, warnings


def _grid_heights(grid: np.ndarray, g: _Graph, mode: str) -> np.ndarray:
    """Out-of-plane height of the grid points. "plane" (the paper): 0. "centerline": an
    inverse-square-distance blend of the heights of the nearest points of every projected
    centerline edge, so the surface follows the tree's own height instead of ridging or
    valleying down to the plane beside each branch that lies off it."""
    if mode == "plane":
        return np.zeros(len(grid))
    if mode != "centerline":
        raise InputError(f"grid_height={mode!r} is not known", fix='use "plane" (paper) or "centerline"')
    S = np.array([s for s, ext in zip(g.segments, g.seg_is_ext) if not ext])
    a, b = g.local[S[:, 0]], g.local[S[:, 1]]
    ab = (b - a)[:, [0, 2]]
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    t = np.clip(((grid[:, None, :] - a[None, :, [0, 2]]) * ab[None]).sum(-1) / denom[None], 0.0, 1.0)
    near = a[None] + t[..., None] * (b - a)[None]  # (grid, segments, 3)
    d2 = ((grid[:, None, :] - near[..., [0, 2]]) ** 2).sum(-1)
    w = 1.0 / np.maximum(d2, 1e-12)
    return (w * near[..., 1]).sum(1) / w.sum(1)


def build_cutting_mesh(tree: CenterlineTree, frame: MainFrame, body, params: CuttingMeshParams = CuttingMeshParams(),
                       wall: WallParams = WallParams()) -> CuttingMesh:
    """Constrained, lifted cutting mesh over the body's section (see module docstring).

    `tree`: the simplified centerline (Douglas-Peucker 0.5 mm); `body`: a `BodyResult` (only its
    box bounds local_min/local_max in the frame are used). GeometryError if the tree leaves the
    box or the projected centerline cannot be made a plane graph."""
    import triangle

    params.validate()
    g, last_index, root_vertex = _centerline_graph(tree, frame)
    n_cl = len(g.segments)
    P = g.local[:, [0, 2]]
    S = np.array(g.segments)
    proj_len = np.linalg.norm(P[S[:, 1]] - P[S[:, 0]], axis=1)
    threshold = float(np.median(proj_len))
    lo, hi = np.asarray(body.local_min, float), np.asarray(body.local_max, float)
    ov = params.overhang_mm
    rect = (lo[0] - ov, hi[0] + ov, lo[2] - ov, hi[2] + ov)
    if (P[:, 0].min() <= rect[0] or P[:, 0].max() >= rect[1] or P[:, 1].min() <= rect[2] or P[:, 1].max() >= rect[3]):
        raise GeometryError("the centerline leaves the main body's section: the body box must enclose the tree")
    _add_extensions(g, tree, frame, last_index, root_vertex, rect, params, wall.wall_mm, threshold)
    keep_v, keep_s, warnings = _resolve_conflicts(g, tree, params.overlap_tol_mm)

    # grid on the main plane, without the points near the projected centerline
    nx = max(int(math.ceil((rect[1] - rect[0]) / params.grid_mm)), 1) + 1
    nz = max(int(math.ceil((rect[3] - rect[2]) / params.grid_mm)), 1) + 1
    gx, gz = np.meshgrid(np.linspace(rect[0], rect[1], nx), np.linspace(rect[2], rect[3], nz), indexing="ij")
    grid = np.column_stack([gx.ravel(), gz.ravel()])
    P = g.local[:, [0, 2]]
    S_all = np.array(g.segments)
    S_keep = S_all[keep_s]
    d = _dist_to_segments(grid, P[S_all[:, 0]], P[S_all[:, 1]])
    corner = ((grid[:, 0] == rect[0]) | (grid[:, 0] == rect[1])) & ((grid[:, 1] == rect[2]) | (grid[:, 1] == rect[3]))
    grid = grid[(d >= threshold) | (corner & (d >= params.overlap_tol_mm))]

    # constrained triangulation of kept centerline vertices + grid
    vid = np.full(len(P), -1)
    vid[keep_v] = np.arange(int(keep_v.sum()))
    pts2 = np.vstack([P[keep_v], grid])
    segs = vid[S_keep]
    tri = triangle.triangulate({"vertices": pts2, "segments": segs}, "pcQ")
    if len(tri["vertices"]) != len(pts2):
        raise GeometryError(f"constrained triangulation added {len(tri['vertices']) - len(pts2)} Steiner point(s): projected centerline still self-intersects")
    faces = np.asarray(tri["triangles"], dtype=np.int64)[:, ::-1]  # triangle is CCW in (x, z): flip so normals face +y (A)
    y = np.concatenate([g.local[keep_v, 1], _grid_heights(grid, g, params.grid_height)])
    local_v = np.column_stack([pts2[:, 0], y, pts2[:, 1]])

    # which two faces share each kept centerline edge
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    face_of = np.repeat(np.arange(len(faces)), 3)
    ekey = e[:, 0] * len(pts2) + e[:, 1]
    order = np.argsort(ekey, kind="stable")
    ekey, face_of = ekey[order], face_of[order]
    edge_faces: dict[tuple[int, int], tuple[int, int]] = {}
    for (a, b), key, kept in zip(S_all, g.seg_key, keep_s):
        if key is None or not kept:
            continue
        u, v = sorted((int(vid[a]), int(vid[b])))
        lo_i, hi_i = np.searchsorted(ekey, [u * len(pts2) + v, u * len(pts2) + v + 0.5])
        f = face_of[lo_i:hi_i]
        if len(f) != 2:
            raise GeometryError(f"centerline edge {key} is used by {len(f)} cutting-mesh faces, expected 2")
        edge_faces[key] = (int(f[0]), int(f[1]))
    local = TriMesh(local_v, faces)
    surface = local.transformed(frame.local_to_world())
    return CuttingMesh(surface, edge_faces, threshold, warnings, local, rect, n_cl)


def _upper_solid(cut: CuttingMesh, y_top: float) -> TriMesh:
    """Frame-local closed solid between the cutting surface and the plane y = y_top:
    the surface, a far cap and vertical side walls along the grid rectangle's border."""
    v, f = cut.local.vertices, cut.local.faces
    n = len(v)
    f_surf = f[:, ::-1]  # the surface's normals face +y; the solid lies above it
    cap_v = v.copy()
    cap_v[:, 1] = y_top
    # border edges are used by one face; a wall quad joins each to its copy on the cap
    directed = f_surf[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, inv, cnt = np.unique(np.sort(directed, axis=1), axis=0, return_inverse=True, return_counts=True)
    border = directed[cnt[inv.ravel()] == 1]
    a, b = border[:, 0], border[:, 1]
    walls = np.vstack([np.column_stack([b, a, a + n]), np.column_stack([b, a + n, b + n])])
    return TriMesh(np.vstack([v, cap_v]), np.vstack([f_surf, f + n, walls]))


class BodySplit(tuple):
    """(A, B) as a plain tuple, plus `.warnings` naming the islands each side came out with."""

    warnings: list[str]

    def __new__(cls, a: TriMesh, b: TriMesh, warnings: list[str]) -> "BodySplit":
        obj = super().__new__(cls, (a, b))
        obj.warnings = warnings
        return obj


# islands named in the warning, largest first: a body a tangled cutting mesh shatters into
# dozens of crumbs (84 on one child airway) gets a line a person can read
_ISLANDS_NAMED = 5


def _solid_pieces(solid, name: str, warnings: list[str], sliver_mm3: float = 1e-6) -> TriMesh:
    """The solid without zero-volume boolean slivers; islands left are named in `warnings`.
    manifold3d's results are manifold by construction; their status is checked. Each island
    is located by its bounding box, not its mesh: the work stays one pass over the pieces
    however many a tangled cut leaves."""
    import manifold3d as m3d

    if solid.status() != m3d.Error.NoError:
        raise GeometryError(f"part {name} of the body split is not a valid solid: {solid.status()}")
    pieces = sorted(solid.decompose(), key=lambda m: -m.volume())
    # a piece of no volume, or of negative volume (an inverted shell), is a boolean artefact
    kept = [m for m in pieces if m.volume() > sliver_mm3]
    if len(kept) < len(pieces):
        warnings.append(f"part {name}: dropped {len(pieces) - len(kept)} sliver(s) of the boolean "
                        f"(no volume, or an inverted shell)")
    if not kept:
        raise GeometryError(f"part {name} of the body split is empty: the cutting mesh misses the body")
    if len(kept) > 1:
        named = kept[1:1 + _ISLANDS_NAMED]
        where = ", ".join(f"{m.volume():.1f} mm3 at {point_text(box_centre(m), 1)}" for m in named)
        more = f" and {len(kept) - 1 - len(named)} more" if len(kept) - 1 > len(named) else ""
        warnings.append(f"part {name} has {len(kept) - 1} island(s) besides its main piece ({kept[0].volume():.1f} mm3): "
                        f"{where}{more}")
    return TriMesh.from_manifold(solid if len(kept) == len(pieces) else m3d.Manifold.batch_boolean(kept, m3d.OpType.Add))


def split_body(body: TriMesh, cut: CuttingMesh, frame: MainFrame) -> BodySplit:
    """Split the body by the cutting surface: (A on the +main-plane-normal side, B).

    Zero-volume slivers of the boolean are dropped; islands (pieces trapped between
    branches) stay and are named in `.warnings` for `parts.clean_parts` to merge or report.
    Raises GeometryError if either side is empty or not a solid.
    """
    if cut.local is None:
        raise GeometryError("cutting mesh has no local vertices (build it with build_cutting_mesh)")
    body_local_y = frame.to_local(body.vertices)[:, 1]
    y_top = max(float(body_local_y.max()), float(cut.local.vertices[:, 1].max())) + 10.0
    upper = _upper_solid(cut, y_top)
    if upper.volume() < 0:
        upper = TriMesh(upper.vertices, upper.faces[:, ::-1])
    upper = upper.transformed(frame.local_to_world())
    solid = body.to_manifold()
    try:
        up = upper.to_manifold()
    except ValueError as exc:
        raise GeometryError(f"closing the cutting mesh into a solid failed: {exc}") from exc
    warnings: list[str] = []
    a = _solid_pieces(solid ^ up, "A", warnings)
    b = _solid_pieces(solid - up, "B", warnings)
    return BodySplit(a, b, warnings)
