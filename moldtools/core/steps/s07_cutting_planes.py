"""Selective cutting planes (paper 3.3.1, 4.4, Figs 8 and 13).

The cutting plane of a critical edge contains the edge and the main plane's normal (so it is
orthogonal to both the edge's Pi plane and the main plane). It cuts only the sub-part that
holds the edge: the part of the edge's side (A or B) met first when going from the edge's
midpoint straight into that side (along +normal for A, -normal for B; the heightfield puts
exactly that side there). Sub-parts are named as in the paper: the first cut of A gives A1 and
A2; a later cut of Ak keeps Ak on the plane's positive side and names the other side A<next>.

Consecutive critical edges of one branch that one plane passes close to (within half the
branch radius) share that plane: near-parallel planes through each would leave thin wedges.

Order (Fig. 13): if the plane of C crosses the critical edge D of the same side, C would split
D's sub-part in two before D is cut, so D goes first. The a-priori order is a topological sort
of these constraints (ties in the order the edges were given); a cycle is broken by taking
the remaining edge whose plane crosses the fewest remaining edges (then the first given), and
the plane carries a warning naming the edges it crosses.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from moldtools.core.steps.s06_criticality import CriticalEdge
from moldtools.core.errors import GeometryError, InputError
from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.steps.s04_main_body import RIM
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.placement import point_text


@dataclass
class CuttingPlane:
    """Plane through a run of critical edges containing the main-plane normal. `edge` is the
    run's most critical edge, `covers` every (branch, edge) the plane stands for, `into_part`
    the unit vector from the edges into the side it cuts (+normal for A, -normal for B)."""

    origin: np.ndarray
    normal: np.ndarray
    edge: CriticalEdge
    into_part: np.ndarray
    covers: list[tuple[int, int]] = field(default_factory=list)
    warning: str | None = None

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, float).reshape(-1, 3) - self.origin) @ self.normal


def _plane(p: np.ndarray, q: np.ndarray, main_normal: np.ndarray, edge: CriticalEdge) -> CuttingPlane | None:
    """Plane through p and q containing the main-plane normal; None if p-q is along it."""
    n = np.asarray(main_normal, float) / np.linalg.norm(main_normal)
    e = np.asarray(q, float) - np.asarray(p, float)
    normal = np.cross(n, e)
    length = np.linalg.norm(normal)
    if length < 1e-9 * max(np.linalg.norm(e), 1.0):
        return None
    return CuttingPlane(0.5 * (p + q), normal / length, edge, n if edge.cut == "A" else -n, [(edge.branch, edge.edge)])


def plane_for_edge(edge: CriticalEdge, main_normal: np.ndarray) -> CuttingPlane:
    """The cutting plane of one critical edge; GeometryError for an edge along the normal."""
    plane = _plane(np.asarray(edge.p0, float), np.asarray(edge.p1, float), main_normal, edge)
    if plane is None:
        raise GeometryError(f"critical edge {edge.edge} of branch {edge.branch} is along the main-plane normal: no cutting plane")
    return plane


def _crosses(plane: CuttingPlane, edge: CriticalEdge, tol_mm: float = 1e-6) -> bool:
    """The plane separates the edge's end points (touching at an end point does not count)."""
    s0, s1 = plane.signed_distance(np.vstack([edge.p0, edge.p1]))
    return bool((s0 > tol_mm and s1 < -tol_mm) or (s0 < -tol_mm and s1 > tol_mm))


def _severity(edge: CriticalEdge) -> float:
    """How far theta is past its limit (deg)."""
    return edge.theta_min_deg - edge.theta_deg if edge.cut == "B" else edge.theta_deg - (360.0 - edge.theta_min_deg)


def _run_planes(edges: list[CriticalEdge], main_normal: np.ndarray, cover_fraction: float) -> list[tuple[CuttingPlane, list[int]]]:
    """One plane per run of critical edges of one branch and side (in branch order, gaps of
    uncritical edges allowed) whose vertices all lie within cover_fraction x branch radius
    (1 mm without a radius) of the plane through the run's ends: one cut opens the whole run,
    instead of near-parallel planes leaving thin wedges between them."""
    order = sorted(range(len(edges)), key=lambda i: (edges[i].branch, edges[i].edge))
    runs: list[list[int]] = []
    open_run: dict[tuple[int, str], int] = {}  # (branch, side) -> index of its last run
    for i in order:
        e = edges[i]
        key = (e.branch, e.cut)
        if key in open_run:
            run = runs[open_run[key]]
            pts = np.vstack([np.vstack([edges[k].p0, edges[k].p1]) for k in run] + [e.p0, e.p1])
            plane = _plane(np.asarray(edges[run[0]].p0, float), np.asarray(e.p1, float), main_normal, e)
            tol = cover_fraction * e.radius_mm if np.isfinite(e.radius_mm) else 1.0
            if plane is not None and np.abs(plane.signed_distance(pts)).max() <= tol:
                run.append(i)
                continue
        open_run[key] = len(runs)
        runs.append([i])
    out = []
    for run in runs:
        ends = (np.asarray(edges[run[0]].p0, float), np.asarray(edges[run[-1]].p1, float))
        worst = max(run, key=lambda k: (_severity(edges[k]), -k))
        plane = _plane(*ends, main_normal, edges[worst])
        if plane is None:
            plane = plane_for_edge(edges[worst], main_normal)
        # origin: the worst edge's midpoint moved onto the plane, so it stays on the centerline
        # (the chord's midpoint can lie far off it where the branch arcs out of the main plane)
        mid = 0.5 * (np.asarray(edges[worst].p0, float) + np.asarray(edges[worst].p1, float))
        plane.origin = mid - float(plane.signed_distance(mid)[0]) * plane.normal
        plane.covers = [(edges[k].branch, edges[k].edge) for k in run]
        out.append((plane, run))
    return out


def plan_cuts(edges: list[CriticalEdge], frame: MainFrame, cover_fraction: float = 0.5) -> list[CuttingPlane]:
    """Cutting planes for the critical edges (one per straight run, see `_run_planes`), ordered
    so that no plane crosses a critical edge of its side still to be cut (Fig. 13); see the
    module docstring for ties and cycles."""
    runs = _run_planes(edges, frame.normal, cover_fraction)
    planes = [p for p, _ in runs]
    n = len(runs)
    # must_wait[i] = runs whose cut must come before i's (i's plane crosses one of their edges)
    must_wait = [
        {j for j in range(n) if j != i and edges[runs[j][1][0]].cut == planes[i].edge.cut
         and any(_crosses(planes[i], edges[k]) for k in runs[j][1])}
        for i in range(n)
    ]
    done: set[int] = set()
    order: list[CuttingPlane] = []
    while len(done) < n:
        ready = [i for i in range(n) if i not in done and not (must_wait[i] - done)]
        if ready:
            i = ready[0]
        else:
            rest = [i for i in range(n) if i not in done]
            i = min(rest, key=lambda k: (len(must_wait[k] - done), k))
            crossed = ", ".join(f"branch {planes[j].edge.branch} edge {planes[j].edge.edge}" for j in sorted(must_wait[i] - done))
            planes[i].warning = (
                f"cutting plane of branch {planes[i].edge.branch} edge {planes[i].edge.edge} crosses critical edge(s) still to be cut "
                f"({crossed}) in a cycle of such crossings: cut first, the crossed edges' sub-parts may split in two"
            )
        done.add(i)
        order.append(planes[i])
    return order


def _first_hit(solids: list, origin: np.ndarray, direction: np.ndarray, reach_mm: float = 1e4) -> int | None:
    """Index of the solid whose surface the ray origin + t * direction (t > 0) meets first."""
    best, best_t = None, np.inf
    end = tuple(np.asarray(origin, float) + reach_mm * np.asarray(direction, float))
    for i, solid in enumerate(solids):
        hits = [h.distance for h in solid.ray_cast(tuple(np.asarray(origin, float)), end) if h.distance > 1e-12]
        if hits and min(hits) < best_t:
            best, best_t = i, min(hits)
    return best


def _split(solid, plane: PlaneRecord) -> tuple[list, list, int]:
    """Split a manifold3d solid by the plane, keeping the cut local: an infinite plane through
    a non-convex part also slices off pieces far from the edge; each such stray piece is given
    back to the other side's piece it touches (across the plane), so each side stays one solid
    where that is possible. Returns (positive-side pieces, negative-side pieces, strays given back)."""
    pos, neg = solid.split_by_plane(tuple(plane.normal), float(plane.origin @ plane.normal))
    sides = [sorted(pos.decompose(), key=lambda m: -m.volume()), sorted(neg.decompose(), key=lambda m: -m.volume())]
    if len(sides[0]) <= 1 and len(sides[1]) <= 1:
        return sides[0], sides[1], 0
    # the pieces at the edge: those a ray from the edge into the part meets, just off the plane
    eps = 1e-3
    groups: list[list] = []
    for sign, pieces in zip((1.0, -1.0), sides):
        hit = _first_hit(pieces, plane.origin + sign * eps * plane.normal, plane.into_part)
        groups.append([pieces[hit if hit is not None else 0]] if pieces else [])
    strays = [(k, m) for k in (0, 1) for m in sides[k] if not any(m is g for g in groups[k])]
    given = 0
    changed = True
    while strays and changed:
        changed = False
        for item in list(strays):
            k, m = item
            other = groups[1 - k]
            for j, g in enumerate(other):
                merged = g + m
                if len(merged.decompose()) == 1:
                    other[j] = merged
                    strays.remove(item)
                    given += 1
                    changed = True
                    break
    for k, m in strays:  # touching no main piece: stays where it fell (reported as pieces)
        groups[k].append(m)
    return groups[0], groups[1], given


# where a plane came from: a critical edge's theta (paper 3.3.1), the refinement of a part
# that still did not come off the cast (moldtools.core.steps.s10_refine), a cut that frees
# parts holding each other (s13_unlock), or a user who added it
SOURCES = ("theta", "refinement", "assembly", "user")


@dataclass
class PlaneRecord:
    """A cutting plane as data a user can edit: where it is (`origin`, unit `normal`), which
    part it splits (`splits`; None for a theta plane not applied yet: found from its edge)
    into which two names (`into`: positive side, negative side), and where it came from
    (`source`, one of SOURCES). `into_part` points from the origin into the part it cuts
    (finds the part, and the strays an infinite plane slices off far away); `side` is "A" or
    "B"; `edge` and `covers` the centerline edges (branch, edge) it was made for. A disabled
    record is kept and skipped. A record `after_merging` (a plane the user added on the mold
    as shown) splits a part as the merges left it, after them; the others split parts as
    the cuts made them, before. A record that `joins` a part splits the union of `splits`
    and that part (two parts holding each other, parted anew: `s13_unlock`). Applying it
    fills in `note` (why it was not applied),
    `pieces` and `strays_given_back` (see `_split`)."""

    origin: np.ndarray
    normal: np.ndarray
    side: str
    source: str = "theta"
    splits: str | None = None
    into: tuple[str, str] | None = None
    into_part: np.ndarray | None = None
    edge: tuple[int, int] | None = None
    covers: list[tuple[int, int]] = field(default_factory=list)
    enabled: bool = True
    reason: str = ""
    warning: str | None = None
    note: str | None = None
    pieces: tuple[int, int] | None = None
    strays_given_back: int = 0
    after_merging: bool = False
    joins: str | None = None

    def __post_init__(self) -> None:
        self.origin = np.asarray(self.origin, dtype=float).reshape(3)
        normal = np.asarray(self.normal, dtype=float).reshape(3)
        length = float(np.linalg.norm(normal))
        if not (np.all(np.isfinite(self.origin)) and np.isfinite(length) and length > 0):
            raise InputError(f"cutting plane origin {self.origin.tolist()} / normal {normal.tolist()} is not a plane",
                             fix="give a finite origin and a non-zero normal")
        self.normal = normal / length
        if self.into_part is None:  # a user's plane: into the part across its own normal
            self.into_part = self.normal.copy()
        self.into_part = np.asarray(self.into_part, dtype=float).reshape(3)
        if self.side not in ("A", "B") or self.source not in SOURCES:
            raise InputError(f"cutting plane side {self.side!r} / source {self.source!r} is not known",
                             fix=f"side is A or B, source one of {', '.join(SOURCES)}")

    @classmethod
    def from_plane(cls, plane: CuttingPlane, source: str, splits: str | None = None, reason: str = "") -> "PlaneRecord":
        """The record of a plane planned for a critical edge (`plan_cuts`) or a refinement cut."""
        return cls(plane.origin.copy(), plane.normal.copy(), plane.edge.cut, source, splits,
                   into_part=np.asarray(plane.into_part, float).copy(), edge=(plane.edge.branch, plane.edge.edge),
                   covers=[tuple(c) for c in plane.covers], reason=reason, warning=plane.warning)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, float).reshape(-1, 3) - self.origin) @ self.normal

    def key(self) -> tuple:
        """What the cut depends on (not what applying it reported): equal keys, equal cuts."""
        return (tuple(self.origin), tuple(self.normal), self.side, self.source, self.splits, self.into,
                tuple(self.into_part), self.enabled, self.after_merging, self.joins)

    def to_dict(self) -> dict:
        """The report's form (JSON); `from_dict` reads it back."""
        d = {"origin": self.origin.tolist(), "normal": self.normal.tolist(), "side": self.side,
             "source": self.source, "enabled": self.enabled,
             # a user's plane names the part it splits before it is applied ("into": [] till then)
             "splits": (None if self.splits is None and self.into is None else
                        {"from": self.splits, "into": list(self.into or ())}
                        | ({"joins": self.joins} if self.joins is not None else {})),
             "into_part": self.into_part.tolist(),
             "edge": None if self.edge is None else {"branch": self.edge[0], "edge": self.edge[1], "cut": self.side},
             "covers": [list(c) for c in self.covers]}
        for key in ("reason", "warning", "note", "pieces"):
            value = getattr(self, key)
            if value:
                d[key] = list(value) if key == "pieces" else value
        if self.into is not None:
            d["strays_given_back"] = self.strays_given_back
        if self.after_merging:
            d["after_merging"] = True
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "PlaneRecord":
        splits = d.get("splits") or {}
        edge = d.get("edge")
        return cls(d["origin"], d["normal"], d.get("side") or (edge or {}).get("cut"), d.get("source", "user"),
                   splits.get("from"), tuple(splits["into"]) if splits.get("into") else None,
                   d.get("into_part"), None if edge is None else (int(edge["branch"]), int(edge["edge"])),
                   [tuple(c) for c in d.get("covers", [])], bool(d.get("enabled", True)), d.get("reason", ""),
                   d.get("warning"), after_merging=bool(d.get("after_merging", False)), joins=splits.get("joins"))


def split_solid(solid, plane: PlaneRecord, name: str = "the part"):
    """One part (a manifold3d solid) split by the plane as a cut splits it (`_split`: strays
    an infinite plane slices off far away given back): ([positive half, negative half],
    (pieces on each side), strays given back), the halves manifold3d solids; None if the
    plane misses it. What `apply_cuts` does to the part a plane splits, and what the
    workbench previews while that plane is moved."""
    import manifold3d as m3d

    pos, neg, given = _split(solid, plane)
    if not pos or not neg:
        return None
    # the pieces of a side are disjoint: their union is their concatenation
    halves = [m3d.Manifold.batch_boolean(pos, m3d.OpType.Add), m3d.Manifold.batch_boolean(neg, m3d.OpType.Add)]
    if any(h.status() != m3d.Error.NoError or h.is_empty() for h in halves):
        raise GeometryError(f"cutting {name} by the plane at {point_text(plane.origin, 2)} left an invalid solid")
    return halves, (len(pos), len(neg)), given


def apply_cuts(parts: dict[str, TriMesh], planes: list[PlaneRecord | CuttingPlane]
               ) -> tuple[dict[str, TriMesh], list[PlaneRecord]]:
    """Cut, in order, only the sub-part each plane splits: the one it names (`splits`), else
    the one of its side met first by a ray from its origin into that side (a theta plane).
    The halves get the names the record gives (`into`), else the paper's: the first cut of A
    gives A1 and A2, a later cut of Ak keeps Ak and names the other side A<next>. Disabled
    records and planes that miss their part are skipped (with a `note`). Returns the new
    parts and the records as applied (copies; `splits`, `into`, `pieces` filled in). A
    `CuttingPlane` of `plan_cuts` is taken as its theta record.
    The solids stay manifold3d objects between cuts (manifold by construction, status checked)."""
    solids = {k: v.to_manifold() for k, v in parts.items()}
    records: list[PlaneRecord] = []
    for plane in planes:
        if isinstance(plane, CuttingPlane):
            plane = PlaneRecord.from_plane(plane, "theta")
        rec = replace(plane, note=None, pieces=None, strays_given_back=0)
        records.append(rec)
        side = rec.side
        if not rec.enabled:
            rec.note = "disabled"
            continue
        # a theta plane cuts a part around the tree, never the pocket's rim (s08 split_rims)
        names = sorted(n for n in solids if n.startswith(side) and RIM not in n)
        if rec.splits is not None:
            if rec.splits not in solids:
                rec.note = f"part {rec.splits} does not exist (an earlier plane was moved or disabled)"
                continue
            holder = rec.splits
        else:
            hit = _first_hit([solids[n] for n in names], rec.origin, rec.into_part)
            if hit is None:
                rec.note = f"no part {side}* lies on the {side} side of the edge"
                continue
            holder = names[hit]
        cut = split_solid(solids[holder], rec, f"part {holder}")
        if cut is None:
            rec.note = f"the plane misses part {holder}"
            continue
        halves, pieces, given = cut
        if rec.into is not None and holder == rec.splits:
            into = tuple(rec.into)
        elif holder == side:
            into = (f"{side}1", f"{side}2")
        else:
            used = [int(n[len(side):]) for n in solids if n.startswith(side) and n[len(side):].isdigit()]
            into = (holder, f"{side}{max(used, default=0) + 1}")
        if any(n in solids and n != holder for n in into):
            raise InputError(f"cutting plane of part {holder} names its halves {list(into)}, but a part of that "
                             "name exists already", fix="give the halves names no other part has")
        del solids[holder]
        solids[into[0]], solids[into[1]] = halves
        rec.splits, rec.into = holder, into
        rec.pieces = pieces
        rec.strays_given_back = given
    return {k: TriMesh.from_manifold(v) for k, v in solids.items()}, records


def user_plane(point: np.ndarray, tangent: np.ndarray, parts: dict[str, TriMesh], main_normal: np.ndarray,
               side: str) -> PlaneRecord:
    """A user's cutting plane through a centerline `point`, across the centerline there (its
    normal the `tangent`), splitting the part of `side` that a ray from the point meets first
    along the main normal (+ for A, - for B) laid into the plane: what a theta plane splits,
    for a plane that need not contain the main normal. InputError if the centerline runs
    along the main normal there, or no part of that side lies there."""
    n = np.asarray(tangent, float) / np.linalg.norm(tangent)
    m = np.asarray(main_normal, float) * (1.0 if side == "A" else -1.0)
    into = m - (m @ n) * n
    if np.linalg.norm(into) < 1e-6:
        raise InputError(f"the centerline at {point_text(point, 2)} runs along the main plane's normal",
                         fix="pick a point where the centerline runs across it")
    into /= np.linalg.norm(into)
    names = sorted(k for k in parts if k.startswith(side) and RIM not in k)
    hit = _first_hit([parts[k].to_manifold() for k in names], np.asarray(point, float), into)
    if hit is None:
        raise InputError(f"no part {side}* lies on the {side} side of {point_text(point, 2)}",
                         fix="pick a point on the centerline inside the mold")
    return PlaneRecord(np.asarray(point, float), n, side, "user", names[hit], into_part=into,
                       reason=f"added by the user at {point_text(point, 2)}")
