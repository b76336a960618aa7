"""Raw centerline polylines -> rooted `CenterlineTree` (paper 4.1), and its Douglas-Peucker
simplification.

Exporters (Mimics, VMTK, Slicer, skeletonisers) give unordered polylines, some reversed, split
at arbitrary points, with small gaps at junctions; VMTK writes one line per root->end path, so
its lines share their proximal parts. The steps, each deterministic and independent of the
order and direction of the input polylines:

1. overlaps: polylines are taken longest first; a run of segments of a later polyline that
   stays within `gap_mm` of the ones already taken over at least `overlap_factor * gap_mm` is
   dropped (merging coincident segments), unless it was the only link between two pieces (a
   voxel skeleton folding back at a junction); branches meeting at a junction share points,
   not segments, and are left alone;
2. gaps: every free end within `gap_mm` of a piece it is not yet connected to is joined to it,
   to a polyline end if one is that close (exporters split at junctions), else to the nearest
   point of a segment;
3. repairs: small disconnected pieces are dropped, small loops inside one tube opened, other
   loops refused (InputError); with a lumen the portions beyond it are trimmed, points that
   graze through the wall (their subtree is inside) are put back just inside, and skeleton
   spurs (terminal branches that stay inside their parent's tube) dropped; junctions closer
   than `gap_mm` are merged (trifurcations are legal); the tree kept must reach the lumen's
   surface (`_REACH_RADII`, `_MIN_REACHED`), else the centerline does not fit its lumen
   (LPS/RAS, units, an offset) and is refused, not trimmed into another tree;
4. root: the end of the thickest terminal branch (its highest end if several are about as
   thick), or the end nearest `root_mm`; branches then run proximal -> distal, parents first,
   children longest subtree first. Radii: median distance centerline -> lumen surface per
   branch (its junction point left out), else the file's radii, else NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from moldtools.core.errors import InputError
from moldtools.core.io.centerline_io import RawCenterline
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.tree import Branch, CenterlineTree
from moldtools.core.geometry.placement import point_text

_MERGE_EPS_MM = 1e-4  # points closer than this are the same point
_INSIDE_MM = 0.5  # how far inside the wall a centerline point found outside it is put
_PAIRS_PER_BLOCK = 1 << 19  # (point, segment) pairs per block of the brute-force search
# A lumen surface point is reached by the centerline when it lies within _REACH_RADII local
# radii (the centerline point's distance to the wall) of a centerline point: 1 on a round tube
# around a centred line, the aspect ratio on a flattened one (malacia: ~2), (1 + e) / (1 - e)
# for a line off centre by e of the radius; 3 allows both. Measured: the sample reaches 100 %,
# LIDC0066 gen0-4 (its centerline runs on past the lumen) 99.2 %, its LPS mirror 15 %.
_REACH_RADII = 3.0
# The least share of the lumen's area the kept tree must reach. One terminal branch is 1.4-4 %
# of a child's gen0-4 airway, a lobe with its subtree 7-18 % (sample and LIDC0066): a stub or
# two without centerline passes with a warning, a lobe (or a whole tree) left out does not.
_MIN_REACHED = 0.9
_WARN_REACHED = 0.98
_REACH_SAMPLE_MM = 0.5  # spacing of the centerline samples the reach is measured from
_REACH_NEIGHBOURS = 16  # nearest samples looked at per surface point (junctions: thin and thick)


@dataclass(frozen=True)
class TreeParams:
    """gap_mm: largest gap bridged at a junction, also the tolerance for overlapping paths;
    root_mm: the trachea's upper end if known (the nearest centerline end is taken)."""

    gap_mm: float = 1.0
    root_mm: tuple[float, float, float] | None = None
    overlap_factor: float = 3.0  # an overlap must run this many gap_mm to be merged
    piece_fraction: float = 0.1  # disconnected pieces shorter than this share of the total are dropped


def _point_segment(points: np.ndarray, a: np.ndarray, b: np.ndarray, radius: float | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest segment per point: (distance, segment index, parameter t in [0, 1]). With a
    `radius`, only segments that close are looked at (KD-tree on the segment midpoints) and
    points farther from every segment get distance inf."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(points)
    dist = np.full(n, np.inf)
    seg = np.zeros(n, dtype=np.int64)
    par = np.zeros(n)
    if len(a) == 0 or n == 0:
        return dist, seg, par
    ab = b - a
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    if radius is not None:
        from scipy.spatial import cKDTree

        reach = radius + 0.5 * float(np.sqrt(ab2.max()))
        hits = cKDTree(0.5 * (a + b)).query_ball_point(points, reach)
        pi = np.repeat(np.arange(n), [len(h) for h in hits])
        if len(pi) == 0:
            return dist, seg, par
        si = np.concatenate([np.asarray(h, dtype=np.int64) for h in hits])
        t = np.clip(np.einsum("ij,ij->i", points[pi] - a[si], ab[si]) / ab2[si], 0.0, 1.0)
        d = np.linalg.norm(points[pi] - (a[si] + t[:, None] * ab[si]), axis=1)
        order = np.lexsort((d, pi))  # per point, nearest candidate first
        first = order[np.r_[True, pi[order][1:] != pi[order][:-1]]]
        ok = d[first] <= radius
        dist[pi[first[ok]]] = d[first[ok]]
        seg[pi[first[ok]]] = si[first[ok]]
        par[pi[first[ok]]] = t[first[ok]]
        return dist, seg, par
    step = max(1, _PAIRS_PER_BLOCK // len(a))
    for s in range(0, n, step):
        p = points[s:s + step]
        t = np.clip(np.einsum("pij,ij->pi", p[:, None, :] - a[None], ab) / ab2, 0.0, 1.0)
        q = a[None] + t[..., None] * ab[None]
        d = np.linalg.norm(p[:, None, :] - q, axis=2)
        j = np.argmin(d, axis=1)
        r = np.arange(len(p))
        dist[s:s + step], seg[s:s + step], par[s:s + step] = d[r, j], j, t[r, j]
    return dist, seg, par


def _arc(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length along a polyline."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


# --- 1. overlaps -----------------------------------------------------------------------------
def _remove_overlaps(lines: list[np.ndarray], radii: list[np.ndarray], params: TreeParams
                     ) -> tuple[list[np.ndarray], list[np.ndarray], list[tuple[np.ndarray, np.ndarray]]]:
    """Pieces left after dropping runs of segments that retrace polylines taken before, and
    the dropped runs (points, radii). A segment retraces when samples along it (every
    gap_mm / 2) all lie within gap_mm of the segments taken so far: two branches meeting at
    a junction share points, not segments, so they are left alone."""
    order = sorted(range(len(lines)), key=lambda i: (-_arc(lines[i])[-1], lines[i][0].tolist()))
    min_run = params.overlap_factor * params.gap_mm
    seg_a = np.empty((0, 3))
    seg_b = np.empty((0, 3))
    pieces, piece_r, dropped = [], [], []
    for i in order:
        line, rad = lines[i], radii[i]
        arc = _arc(line)
        n_seg = len(line) - 1
        covered = np.zeros(n_seg, dtype=bool)
        if len(seg_a):
            m = np.maximum(2, np.ceil(np.diff(arc) / (0.5 * params.gap_mm)).astype(int) + 1)
            owner = np.repeat(np.arange(n_seg), m)
            t = np.concatenate([np.linspace(0.0, 1.0, k) for k in m])
            samples = line[owner] + t[:, None] * (line[owner + 1] - line[owner])
            dist, _, _ = _point_segment(samples, seg_a, seg_b, radius=params.gap_mm)
            covered = np.logical_and.reduceat(dist <= params.gap_mm, np.cumsum(m) - m)
        drop = np.zeros(n_seg, dtype=bool)
        k = 0
        while k < n_seg:  # maximal runs of covered segments
            if not covered[k]:
                k += 1
                continue
            e = k
            while e + 1 < n_seg and covered[e + 1]:
                e += 1
            # a retrace is a run: one coarse step that folds back (voxel skeletons of thick
            # slices do that) is not, and dropping it would disconnect its neighbours
            if arc[e + 1] - arc[k] >= min_run:
                drop[k:e + 1] = True
                dropped.append((line[k:e + 2], rad[k:e + 2]))
            k = e + 1
        k = 0
        while k < n_seg:  # pieces: maximal runs of kept segments
            if drop[k]:
                k += 1
                continue
            e = k
            while e + 1 < n_seg and not drop[e + 1]:
                e += 1
            pieces.append(line[k:e + 2])
            piece_r.append(rad[k:e + 2])
            seg_a = np.vstack([seg_a, line[k:e + 1]])
            seg_b = np.vstack([seg_b, line[k + 1:e + 2]])
            k = e + 1
    return pieces, piece_r, dropped


# --- the point graph -------------------------------------------------------------------------
class _Graph:
    """Undirected graph of centerline points: positions, per-point radius (NaN if unknown)."""

    def __init__(self) -> None:
        self.pos: list[np.ndarray] = []
        self.rad: list[float] = []
        self.adj: list[set[int]] = []
        self.alive: list[bool] = []
        self.is_end: list[bool] = []  # an end of an input polyline (exporters split at junctions)

    def add(self, p: np.ndarray, r: float) -> int:
        self.pos.append(np.asarray(p, dtype=np.float64))
        self.rad.append(float(r))
        self.adj.append(set())
        self.alive.append(True)
        self.is_end.append(False)
        return len(self.pos) - 1

    def add_polyline(self, line: np.ndarray, rad: np.ndarray) -> tuple[int, int]:
        """Add a polyline's points and segments; returns its end nodes."""
        ids = [self.add(p, r) for p, r in zip(line, rad)]
        for i, j in zip(ids[:-1], ids[1:]):
            self.link(i, j)
        self.is_end[ids[0]] = self.is_end[ids[-1]] = True
        return ids[0], ids[-1]

    def merge_coincident(self) -> None:
        """Fold points closer than _MERGE_EPS_MM into one (the lowest index stays)."""
        from scipy.spatial import cKDTree

        alive = np.array(self.nodes())
        pairs = cKDTree(self.points(alive)).query_pairs(_MERGE_EPS_MM, output_type="ndarray")
        parent = {int(i): int(i) for i in alive}

        def find(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        for i, j in alive[pairs] if len(pairs) else []:
            ri, rj = find(int(i)), find(int(j))
            if ri != rj:
                parent[max(ri, rj)] = min(ri, rj)
        for i in alive:
            r = find(int(i))
            if r != i:
                self.merge(r, int(i))

    def link(self, i: int, j: int) -> None:
        if i != j:
            self.adj[i].add(j)
            self.adj[j].add(i)

    def unlink(self, i: int, j: int) -> None:
        self.adj[i].discard(j)
        self.adj[j].discard(i)

    def merge(self, keep: int, gone: int) -> None:
        """Fold node `gone` into `keep`."""
        for k in list(self.adj[gone]):
            self.unlink(gone, k)
            self.link(keep, k)
        self.is_end[keep] = self.is_end[keep] or self.is_end[gone]
        self.alive[gone] = False

    def remove(self, i: int) -> None:
        for k in list(self.adj[i]):
            self.unlink(i, k)
        self.alive[i] = False

    def nodes(self) -> list[int]:
        return [i for i, a in enumerate(self.alive) if a]

    def edges(self) -> np.ndarray:
        out = [(i, j) for i in self.nodes() for j in self.adj[i] if i < j]
        return np.array(out, dtype=np.int64).reshape(-1, 2)

    def points(self, idx) -> np.ndarray:
        return np.array([self.pos[i] for i in idx]).reshape(-1, 3)

    def length(self, i: int, j: int) -> float:
        return float(np.linalg.norm(self.pos[i] - self.pos[j]))


# --- 2. gaps ---------------------------------------------------------------------------------
def _connect_gaps(g: _Graph, gap_mm: float) -> int:
    """Join free ends to the graph within gap_mm, closest gaps first. Returns joins made.
    Only pieces not yet connected are joined: a bridge inside one piece would close a loop
    (a skeleton spur whose tip lies near its parent is not a gap)."""
    joins = 0
    done: set[int] = set()
    while True:
        ends = [i for i in g.nodes() if g.is_end[i]]
        free = [e for e in ends if len(g.adj[e]) == 1 and e not in done]
        if not free:
            return joins
        label = np.full(len(g.pos), -1)
        for c, comp in enumerate(_components(g)):
            label[comp] = c
        edges = g.edges()
        best = None  # (distance, end, kind, target)
        end_nodes = np.array(ends)
        end_pts = g.points(end_nodes)
        for e in free:
            p = g.pos[e]
            # ends of other pieces (exporters split polylines at the junctions)
            d_end = np.linalg.norm(end_pts - p, axis=1)
            ok = label[end_nodes] != label[e]
            cand = None
            if ok.any():
                j = int(np.argmin(np.where(ok, d_end, np.inf)))
                if d_end[j] <= gap_mm:
                    cand = (float(d_end[j]), e, "node", int(end_nodes[j]))
            if cand is None:
                mask = label[edges[:, 0]] != label[e]
                if mask.any():
                    sub = np.flatnonzero(mask)
                    a = g.points(edges[sub, 0])
                    b = g.points(edges[sub, 1])
                    d, s, t = _point_segment(p[None], a, b, radius=gap_mm)
                    if d[0] <= gap_mm:
                        cand = (float(d[0]), e, "segment", (int(sub[s[0]]), float(t[0])))
            if cand is not None and (best is None or cand[0] < best[0]):
                best = cand
        if best is None:
            return joins
        _, e, kind, target = best
        if kind == "node":
            node = target
        else:
            si, t = target
            i, j = (int(v) for v in edges[si])
            if t <= 1e-9 or g.length(i, j) * t <= _MERGE_EPS_MM:
                node = i
            elif t >= 1 - 1e-9 or g.length(i, j) * (1 - t) <= _MERGE_EPS_MM:
                node = j
            else:
                q = g.pos[i] + t * (g.pos[j] - g.pos[i])
                r = g.rad[i] + t * (g.rad[j] - g.rad[i])
                node = g.add(q, r)
                g.unlink(i, j)
                g.link(i, node)
                g.link(node, j)
        if g.length(e, node) <= _MERGE_EPS_MM:
            g.merge(node, e)
        else:
            g.link(e, node)
        done.add(e)
        joins += 1


def _restore_bridging_runs(g: _Graph, dropped: list[tuple[np.ndarray, np.ndarray]],
                           gap_mm: float) -> int:
    """Put back dropped runs whose two ends ended up in different pieces: such a run was the
    only link between them (a voxel skeleton folding back at a junction looks like a retrace),
    not a duplicate. Returns how many were put back."""
    from scipy.spatial import cKDTree

    restored: set[int] = set()
    changed = True
    while changed:
        changed = False
        alive = np.array(g.nodes())
        tree = cKDTree(g.points(alive))
        label = np.full(len(g.pos), -1)
        for c, comp in enumerate(_components(g)):
            label[comp] = c
        for k, (line, rad) in enumerate(dropped):
            if k in restored:
                continue
            dist, idx = tree.query([line[0], line[-1]])
            a, b = alive[idx]
            if (dist <= _MERGE_EPS_MM).all() and label[a] != label[b]:
                g.add_polyline(line, rad)
                g.merge_coincident()
                _connect_gaps(g, gap_mm)
                restored.add(k)
                changed = True
                break
    return len(restored)


# --- 3. components and loops ------------------------------------------------------------------
def _components(g: _Graph) -> list[list[int]]:
    seen: set[int] = set()
    comps = []
    for s in g.nodes():
        if s in seen:
            continue
        stack, comp = [s], []
        seen.add(s)
        while stack:
            i = stack.pop()
            comp.append(i)
            for k in g.adj[i]:
                if k not in seen:
                    seen.add(k)
                    stack.append(k)
        comps.append(comp)
    return comps


def _comp_length(g: _Graph, comp: list[int]) -> float:
    return sum(g.length(i, j) for i in comp for j in g.adj[i] if i < j)


def _keep_main_component(g: _Graph, params: TreeParams, warnings: list[str], path: str) -> None:
    comps = _components(g)
    if len(comps) == 1:
        return
    lengths = [_comp_length(g, c) for c in comps]
    order = np.argsort(lengths)[::-1]
    total = sum(lengths)
    for k in order[1:]:
        comp = comps[k]
        where = point_text(g.points(comp).mean(axis=0), 1)
        if lengths[k] >= params.piece_fraction * total:
            raise InputError(
                f"the centerline falls apart into {len(comps)} pieces; a piece of "
                f"{lengths[k]:.1f} mm near {where} is more than {params.gap_mm:g} mm from the rest",
                path=path, fix="close the gap in the centerline tool, or raise the gap tolerance "
                               "(TreeParams.gap_mm)")
        warnings.append(f"dropped a disconnected centerline piece of {lengths[k]:.1f} mm "
                        f"({len(comp)} points) near {where}")
        for i in comp:
            g.remove(i)


def _hub_chains(g: _Graph) -> list[list[int]]:
    """Chains between nodes of degree != 2 (each listed once)."""
    seen: set[tuple[int, int]] = set()
    out = []
    for h in g.nodes():
        if len(g.adj[h]) == 2:
            continue
        for first in sorted(g.adj[h]):
            if (h, first) in seen:
                continue
            chain = [h, first]
            while len(g.adj[chain[-1]]) == 2 and chain[-1] != h:
                a, b = g.adj[chain[-1]]
                chain.append(a if b == chain[-2] else b)
            seen.add((chain[0], chain[1]))
            seen.add((chain[-1], chain[-2]))
            out.append(chain)
    return out


def _repair_bubbles(g: _Graph, inner_r: np.ndarray, gap_mm: float, warnings: list[str]) -> None:
    """Unambiguous loops: two paths between the same two junctions that run inside one tube
    (within max(2 gap_mm, its radius) of each other: a skeleton of a segmentation with a small
    hole, or a duplicate too far apart to merge) keep the path nearer the middle of the lumen
    (larger radius; else the shorter); a ring no longer than 4 gap_mm hanging from one junction
    is dropped. Other loops are left for `_check_loops` to refuse."""
    chains = _hub_chains(g)
    groups: dict[tuple[int, int], list[list[int]]] = {}
    for c in chains:
        groups.setdefault((min(c[0], c[-1]), max(c[0], c[-1])), []).append(c)
    repaired = []
    for (u, v), cs in groups.items():
        if u == v:
            for c in cs:
                length = _arc(g.points(c))[-1]
                if length <= 4 * gap_mm:
                    for i in c[1:-1]:
                        g.remove(i)
                    repaired.append(length)
            continue
        if len(cs) < 2:
            continue

        def score(c: list[int]) -> tuple[float, float]:
            r = inner_r[c[1:-1]] if len(c) > 2 else np.array([np.nan])
            return (float(np.nanmedian(r)) if np.isfinite(r).any() else 0.0,
                    -_arc(g.points(c))[-1])

        cs = sorted(cs, key=score, reverse=True)
        keep = g.points(cs[0])
        r_keep = score(cs[0])[0]
        for c in cs[1:]:
            pts = g.points(c)
            d, _, _ = _point_segment(pts, keep[:-1], keep[1:])
            if d.max() > max(2 * gap_mm, r_keep):
                continue
            if len(c) == 2:
                g.unlink(c[0], c[1])
            for i in c[1:-1]:
                g.remove(i)
            repaired.append(_arc(pts)[-1])
    if repaired:
        lengths = ", ".join(f"{x:.1f}" for x in repaired)
        warnings.append(f"opened {len(repaired)} small loop(s) (a duplicate path inside one tube; "
                        f"lengths mm: {lengths})")


def _check_loops(g: _Graph, path: str) -> None:
    nodes = g.nodes()
    n_edges = sum(len(g.adj[i]) for i in nodes) // 2
    loops = n_edges - len(nodes) + 1
    if loops <= 0:
        return
    # find one closing edge to say where: BFS tree, the first non-tree edge met
    start = nodes[0]
    parent = {start: -1}
    queue = [start]
    where = None
    while queue and where is None:
        i = queue.pop(0)
        for k in sorted(g.adj[i]):
            if k not in parent:
                parent[k] = i
                queue.append(k)
            elif parent[i] != k:
                where = point_text(0.5 * (g.pos[i] + g.pos[k]), 1)
                break
    raise InputError(
        f"the centerline has {loops} loop(s) (e.g. near {where}); a tree is needed",
        path=path, fix="cut the loop in the centerline tool (a segmentation with holes or touching "
                       "branches skeletonises into loops) or remove the duplicated path")


# --- 4. root and rooted structure ------------------------------------------------------------
def _chains(g: _Graph, root: int) -> list[tuple[int, list[int]]]:
    """Rooted chains (parent chain index, node list from its junction outwards), parents first."""
    out: list[tuple[int, list[int]]] = []
    stack = [(-1, root, None)]
    while stack:
        parent_chain, start, prev = stack.pop()
        nxt = [k for k in g.adj[start] if k != prev] if prev is not None else sorted(g.adj[start])
        for first in sorted(nxt):
            chain = [start, first]
            while len(g.adj[chain[-1]]) == 2:
                a, b = g.adj[chain[-1]]
                chain.append(a if b == chain[-2] else b)
            out.append((parent_chain, chain))
            here = len(out) - 1
            if len(g.adj[chain[-1]]) > 2:
                stack.append((here, chain[-1], chain[-2]))
    return out


def _terminal_chains(g: _Graph) -> list[list[int]]:
    """From each end node inwards to the first junction (or the other end)."""
    out = []
    for e in g.nodes():
        if len(g.adj[e]) != 1:
            continue
        chain = [e, next(iter(g.adj[e]))]
        while len(g.adj[chain[-1]]) == 2:
            a, b = g.adj[chain[-1]]
            chain.append(a if b == chain[-2] else b)
        out.append(chain)
    return out


def _choose_root(g: _Graph, inner_r: np.ndarray, params: TreeParams, path: str) -> int:
    """The trachea's upper end: see the module docstring."""
    terms = _terminal_chains(g)
    if not terms:
        raise InputError("the centerline has no end points", path=path,
                         fix="give an open tree of polylines")
    if params.root_mm is not None:
        target = np.asarray(params.root_mm, dtype=np.float64).reshape(3)
        ends = [c[0] for c in terms]
        d = np.linalg.norm(g.points(ends) - target, axis=1)
        k = int(np.argmin(d))
        if d[k] > 10.0:
            raise InputError(f"the given root {point_text(target)} is {d[k]:.1f} mm from the "
                             f"nearest centerline end", path=path,
                             fix="give the upper end of the trachea's centerline as the root")
        return ends[k]
    # thickness of each terminal branch: median radius (lumen-measured, else from the file)
    thick = np.array([np.nanmedian(inner_r[c]) if np.isfinite(inner_r[c]).any() else np.nan
                      for c in terms])
    length = np.array([_arc(g.points(c))[-1] for c in terms])
    z = np.array([g.pos[c[0]][2] for c in terms])
    if np.isfinite(thick).any():
        cand = np.flatnonzero(thick >= 0.85 * np.nanmax(thick))
    else:
        cand = np.flatnonzero(length >= 0.5 * length.max())
    return terms[int(cand[np.argmax(z[cand])])][0]


def _rooted_parent(g: _Graph, root: int) -> dict[int, int]:
    parent = {root: -1}
    stack = [root]
    while stack:
        i = stack.pop()
        for k in g.adj[i]:
            if k not in parent:
                parent[k] = i
                stack.append(k)
    return parent


def _trim_outside(g: _Graph, root: int, sd: np.ndarray, warnings: list[str]) -> int:
    """Drop centerline beyond the lumen: every point outside whose whole distal subtree is
    outside; then outside points at the root end. Returns the (possibly new) root."""
    parent = _rooted_parent(g, root)
    order = list(parent)  # DFS discovery order: parents before children
    keep = {i: sd[i] <= 0 for i in order}
    for i in reversed(order):
        if keep[i] and parent[i] >= 0:
            keep[parent[i]] = True
    gone = [i for i in order if not keep[i]]
    if gone:
        pts = g.points(gone)
        ends_before = sum(1 for i in order if len(g.adj[i]) == 1)
        for i in gone:
            g.remove(i)
        ends_after = sum(1 for i in g.nodes() if len(g.adj[i]) == 1)
        warnings.append(f"trimmed {len(gone)} centerline points beyond the lumen "
                        f"(end points {ends_before} -> {ends_after}; max distance outside "
                        f"{sd[gone].max():.1f} mm, e.g. near {point_text(pts[0], 1)})")
    # the root end: outside points above the lumen's top (before the first junction)
    dropped = 0
    while sd[root] > 0 and len(g.adj[root]) == 1:
        nxt = next(iter(g.adj[root]))
        if len(g.adj[nxt]) != 2:
            break
        g.remove(root)
        root = nxt
        dropped += 1
    if dropped:
        warnings.append(f"trimmed {dropped} centerline points above the lumen at the root")
    return root


def _pull_inside(g: _Graph, dist, sd: np.ndarray, warnings: list[str]) -> None:
    """Move the points left outside the wall (a skeleton grazing it: their subtrees are
    inside) through their closest surface point to `_INSIDE_MM` inside, or half way to the
    surface's other side for thin tubes; `dist` is the lumen's MeshDistance."""
    outside = np.array([i for i in g.nodes() if sd[i] > 0], dtype=np.int64)
    if not len(outside):
        return
    p = g.points(outside)
    d, closest, _ = dist.closest_points(p)
    inward = (closest - p) / np.maximum(d, 1e-12)[:, None]
    # how deep the neighbours lie: a thin tube gets the point half as deep as them
    inner = np.array([max([0.0] + [-sd[k] for k in g.adj[i] if sd[k] < 0]) for i in outside])
    depth = np.minimum(_INSIDE_MM, np.maximum(0.5 * inner, 0.05))
    moved = closest + depth[:, None] * inward
    sd_new = dist.signed_distance(moved)
    ok = sd_new < 0
    for i, q, s_new in zip(outside[ok], moved[ok], sd_new[ok]):
        g.pos[i] = q
        sd[i] = s_new
    text = f"moved {int(ok.sum())} centerline point(s) that lay outside the wall"
    if ok.any():
        text += f" (by up to {d[ok].max():.2f} mm) just inside it"
    if not ok.all():
        text += f"; {int((~ok).sum())} could not be moved and stay outside"
    warnings.append(text)


def _drop_spurs(g: _Graph, root: int, inner_r: np.ndarray, gap_mm: float,
                warnings: list[str]) -> None:
    """Remove terminal branches shorter than max(gap_mm, the radius at their junction): a
    skeleton spur, or the stub of a branch cut off by the lumen's end, stays inside its
    parent's tube. One pass, all at once (no cascading into the tree)."""
    spurs = []
    for chain in _terminal_chains(g):
        if chain[0] == root or len(g.adj[chain[-1]]) < 3:
            continue
        r = inner_r[chain[-1]]
        limit = max(gap_mm, r if np.isfinite(r) else 0.0)
        length = _arc(g.points(chain))[-1]
        if length < limit:
            spurs.append((chain, length))
    for chain, _ in spurs:
        for i in chain[:-1]:
            g.remove(i)
    if spurs:
        lengths = ", ".join(f"{ln:.1f}" for _, ln in spurs)
        warnings.append(f"dropped {len(spurs)} spur(s) (terminal branches shorter than the "
                        f"radius at their junction; lengths mm: {lengths})")


def _merge_close_junctions(g: _Graph, root: int, gap_mm: float) -> int:
    """Contract branches joining two junctions closer than gap_mm (-> trifurcation); the
    proximal junction stays. Returns how many were merged."""
    merged = 0
    changed = True
    while changed:
        changed = False
        for parent_chain, chain in _chains(g, root):
            if parent_chain < 0 or len(g.adj[chain[-1]]) < 3:
                continue
            if _arc(g.points(chain))[-1] < gap_mm:
                keep = chain[0]
                for i in chain[1:]:
                    g.merge(keep, i)
                merged += 1
                changed = True
                break
    return merged


# --- the tree --------------------------------------------------------------------------------
def build_tree(raw: RawCenterline, lumen: TriMesh | None = None,
               params: TreeParams = TreeParams()) -> CenterlineTree:
    """Root, branches (ids, parents, generations), per-branch radius; see the module docstring."""
    path = raw.source
    warnings: list[str] = []
    radii = raw.radii if raw.radii is not None else [np.full(len(p), np.nan) for p in raw.polylines]
    pieces, piece_r, dropped = _remove_overlaps(
        [np.asarray(p, dtype=np.float64) for p in raw.polylines],
        [np.asarray(r, dtype=np.float64) for r in radii], params)
    g = _Graph()
    for line, rad in zip(pieces, piece_r):
        g.add_polyline(line, rad)
    g.merge_coincident()
    n_joins = _connect_gaps(g, params.gap_mm)
    n_restored = _restore_bridging_runs(g, dropped, params.gap_mm)
    if len(dropped) > n_restored:
        warnings.append(f"merged {len(dropped) - n_restored} overlapping run(s) where a polyline "
                        f"retraces another (VMTK root-to-end lines share their trunk; skeletons "
                        f"and splines fold back at junctions)")
    _keep_main_component(g, params, warnings, path)
    pts_all = np.array(g.pos)
    sd = None
    if lumen is not None:
        from moldtools.core.geometry.distance import MeshDistance

        dist = MeshDistance(lumen)
        sd = np.full(len(pts_all), np.nan)
        alive = np.array(g.nodes())
        sd[alive] = dist.signed_distance(pts_all[alive])
        inner_r = np.where(sd < 0, -sd, np.nan)
    else:
        inner_r = np.array(g.rad)
    _repair_bubbles(g, inner_r, params.gap_mm, warnings)
    _check_loops(g, path)
    root = _choose_root(g, inner_r, params, path)
    if sd is not None:
        given = g.points(g.nodes())  # the centerline as read, before any trimming
        if (sd[g.nodes()] > 0).all():
            raise _misfit(path, "no centerline point lies inside the lumen", dist, given)
        root = _trim_outside(g, root, sd, warnings)
        _pull_inside(g, dist, sd, warnings)
        inner_r = np.where(sd < 0, -sd, np.nan)
    if len(g.nodes()) < 2:
        if sd is not None:
            raise _misfit(path, "less than two centerline points are left inside the lumen", dist, given)
        raise InputError("less than two centerline points left", path=path,
                         fix="check that the centerline runs inside the lumen")
    _drop_spurs(g, root, inner_r, params.gap_mm, warnings)
    n_close = _merge_close_junctions(g, root, params.gap_mm)
    if n_close:
        warnings.append(f"merged {n_close} junction pair(s) closer than {params.gap_mm:g} mm "
                        f"(-> trifurcations)")
    if n_joins:
        warnings.append(f"bridged {n_joins} junction gap(s) of up to {params.gap_mm:g} mm")
    if sd is not None:
        _check_reach(g, dist, given, path, warnings)
    return _assemble(g, root, inner_r, warnings)


# --- the tree must fit the lumen -------------------------------------------------------------
def _lumen_reach(g_points: np.ndarray, edges: np.ndarray, dist) -> tuple[float, np.ndarray]:
    """Share of the lumen's surface area within _REACH_RADII local radii of the centerline
    (points, edges as index pairs), and the unreached surface point farthest from it in
    radii (the lumen's first vertex if all are reached). `dist`: the lumen's MeshDistance."""
    lumen = dist.mesh
    a, b = g_points[edges[:, 0]], g_points[edges[:, 1]]
    n = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / _REACH_SAMPLE_MM).astype(np.int64))
    seg = np.repeat(np.arange(len(edges)), n)
    t = np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n)
    t = t / n[seg]
    samples = np.vstack([a[seg] + t[:, None] * (b[seg] - a[seg]), g_points])
    # a sample outside the wall reaches nothing
    radius = np.maximum(-dist.signed_distance(samples), 1e-6)
    from scipy.spatial import cKDTree

    centres = lumen.triangles.mean(axis=1)
    area = lumen.face_areas()
    k = min(_REACH_NEIGHBOURS, len(samples))
    d, i = cKDTree(samples).query(centres, k=k)
    ratio = (d.reshape(len(centres), k) / radius[i.reshape(len(centres), k)]).min(axis=1)
    far = int(np.argmax(ratio))
    return float(area[ratio <= _REACH_RADII].sum() / area.sum()), centres[far]


def _check_reach(g: _Graph, dist, given: np.ndarray, path: str | None, warnings: list[str]) -> None:
    """Refuse a kept tree that leaves whole branches of the lumen without centerline (the
    centerline was trimmed into another tree: a frame or unit mismatch); warn if a little is."""
    nodes = np.array(g.nodes())
    index = np.full(len(g.pos), -1, dtype=np.int64)
    index[nodes] = np.arange(len(nodes))
    reached, far = _lumen_reach(g.points(nodes), index[g.edges()], dist)
    where = point_text(far, 1)
    if reached < _MIN_REACHED:
        raise _misfit(path, f"the centerline left inside the lumen ({len(nodes)} of {len(given)} points) reaches "
                            f"only {100 * reached:.0f} % of the lumen's surface (at least {100 * _MIN_REACHED:.0f} % "
                            f"needed; e.g. nothing near {where}): it does not fit the lumen", dist, given)
    if reached < _WARN_REACHED:
        warnings.append(f"{100 * (1 - reached):.1f} % of the lumen's surface lies farther than {_REACH_RADII:g} "
                        f"radii from the centerline (a branch without centerline?), e.g. near {where}")


def _misfit(path: str | None, problem: str, dist, given: np.ndarray) -> InputError:
    """The InputError for a centerline that does not fit its lumen, with its likeliest cause:
    an LPS/RAS mix-up (x and y negated: it fits far better mirrored), a unit mismatch (sizes
    apart by more than 2x), else an offset between the files' frames."""
    inside = float(np.mean(dist.signed_distance(given) < 0))
    mirrored = float(np.mean(dist.signed_distance(given * np.array([-1.0, -1.0, 1.0])) < 0))
    lo, hi = dist.mesh.bbox()
    size = float(np.linalg.norm(np.ptp(given, axis=0)) / max(np.linalg.norm(hi - lo), 1e-12))
    if mirrored >= 0.5 and mirrored > 2 * inside:
        return InputError(f"{problem}; with x and y negated {100 * mirrored:.0f} % of its points lie inside it "
                          f"(as given {100 * inside:.0f} %): the centerline is in LPS and the lumen in RAS "
                          "(or the other way round), a common mix-up with 3D Slicer", path=path,
                          fix="give --centerline-lps (or leave it out if given), which negates the centerline's x and y")
    if not 0.5 <= size <= 2.0:
        return InputError(f"{problem}; the centerline is {size:.3g} times the lumen's size: a unit mismatch",
                          path=path, fix="export both files in one unit, or give the lumen's with --units mm|cm|m")
    return InputError(f"{problem}; likely the files are in different frames (an offset, or LPS and RAS)",
                      path=path, fix="export both from one scene in one frame and unit; --centerline-lps negates "
                                     "the centerline's x and y")


def _assemble(g: _Graph, root: int, inner_r: np.ndarray, warnings: list[str]) -> CenterlineTree:
    """Branches from the rooted chains: BFS ids (parents first), generations, radii."""
    chains = _chains(g, root)
    # order children by the length of their subtree, longest first (order-independent)
    sub_len = [0.0] * len(chains)
    for k in reversed(range(len(chains))):
        parent_chain, chain = chains[k]
        sub_len[k] += _arc(g.points(chain))[-1]
        if parent_chain >= 0:
            sub_len[parent_chain] += sub_len[k]
    kids: dict[int, list[int]] = {}
    for k, (parent_chain, _) in enumerate(chains):
        kids.setdefault(parent_chain, []).append(k)
    order, gen = [], {}
    queue = [(k, 0) for k in kids[-1]]
    while queue:
        k, level = queue.pop(0)
        order.append(k)
        gen[k] = level
        queue += [(c, level + 1) for c in sorted(kids.get(k, []), key=lambda c: -sub_len[c])]
    new_id = {k: i for i, k in enumerate(order)}
    branches = []
    for k in order:
        parent_chain, chain = chains[k]
        r = inner_r[chain[1:]] if len(chain) > 2 else inner_r[chain]
        radius = float(np.nanmedian(r)) if np.isfinite(r).any() else float("nan")
        branches.append(Branch(
            id=new_id[k], parent=new_id.get(parent_chain, -1), generation=gen[k],
            points=g.points(chain), radius_mm=radius,
            children=[new_id[c] for c in sorted(kids.get(k, []), key=lambda c: -sub_len[c])]))
    return CenterlineTree(branches, g.pos[root].copy(), warnings)


# --- Douglas-Peucker ---------------------------------------------------------------------------
def _douglas_peucker(points: np.ndarray, tol_mm: float) -> np.ndarray:
    """Indices kept by Douglas-Peucker (first and last always)."""
    n = len(points)
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        a, b = points[i], points[j]
        d, _, _ = _point_segment(points[i + 1:j], a[None], b[None])
        k = int(np.argmax(d))
        if d[k] > tol_mm:
            m = i + 1 + k
            keep[m] = True
            stack += [(i, m), (m, j)]
    return np.flatnonzero(keep)


def simplify_tree(tree: CenterlineTree, tol_mm: float = 0.5) -> tuple[CenterlineTree, dict]:
    """Douglas-Peucker per branch (paper 4.1: 0.5 mm); a branch's ends (root, bifurcation and
    end points) are always kept. Returns the new tree and {points_before, points_after, reduction}."""
    branches = [
        Branch(b.id, b.parent, b.generation, b.points[_douglas_peucker(b.points, tol_mm)],
               b.radius_mm, list(b.children))
        for b in tree.branches
    ]
    out = CenterlineTree(branches, tree.root_point.copy(), list(tree.warnings))
    before, after = tree.n_points, out.n_points
    return out, {"points_before": before, "points_after": after, "tol_mm": tol_mm,
                 "reduction": 1.0 - after / before if before else 0.0}
