"""Theta criticality of the cutting mesh along the centerline (paper 3.3.1, Eq. 1, Figs 6-7).

For a centerline edge e, Pi is the plane orthogonal to e's projection e_p on the main plane
through e's midpoint. The two cutting-mesh triangles sharing e cut Pi along two traces that
start on e; theta is the angle between them measured on the A side (+main-plane normal).
A flat cutting mesh gives 180 deg. theta < theta_min(r): part B wraps more than the tube
allows to be pulled out (cut B); theta > 360 - theta_min(r): part A wraps it (cut A).
theta_min(r) = 180 - 2 acos((r + c) / (r + wall)) with c = 40 % of the 2 mm wall (Eq. 1),
r = the branch's measured radius; the paper's fixed 106 deg is an option.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from moldtools.core.steps.s05_cutting_mesh import CuttingMesh
from moldtools.core.errors import InputError
from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.params import WallParams
from moldtools.core.geometry.tree import CenterlineTree

PAPER_THETA_MIN_DEG = 106.0  # paper 3.3.1: valid for inner radii up to 4 mm


def theta_min_deg(radius_mm: float, wall_mm: float = 2.0, squeezed_wall_mm: float = 0.8) -> float:
    """Eq. 1: the smallest A-side angle that lets a tube of inner radius r leave the mold,
    the wall squeezed to no less than `squeezed_wall_mm` (see moldtools.core.params).
    theta_min(4) = 106.26 deg."""
    if not (radius_mm > 0 and wall_mm > squeezed_wall_mm >= 0):
        raise InputError(
            f"theta_min needs radius > 0 and wall > squeezed wall >= 0 (got r={radius_mm}, wall={wall_mm}, "
            f"squeezed wall={squeezed_wall_mm})",
            fix="give a positive branch radius and a squeezed wall thinner than the wall",
        )
    return 180.0 - 2.0 * math.degrees(math.acos((radius_mm + squeezed_wall_mm) / (radius_mm + wall_mm)))


@dataclass
class CriticalityParams:
    """fixed_theta_min_deg: None = Eq. 1 per branch radius; a number (paper: 106) for all."""

    fixed_theta_min_deg: float | None = None

    def validate(self) -> None:
        t = self.fixed_theta_min_deg
        if t is not None and not (isinstance(t, (int, float)) and 0 < t < 180):
            raise InputError(f"criticality parameter fixed_theta_min_deg = {t!r} must lie between 0 and 180 deg",
                             fix="give e.g. --theta-min-deg 106 (the paper's value), or leave it out for Eq. 1")


@dataclass
class CriticalEdge:
    """A centerline edge whose theta needs a cutting plane in part `cut` ("A" or "B")."""

    branch: int
    edge: int
    theta_deg: float
    theta_min_deg: float
    cut: str
    p0: np.ndarray  # world mm
    p1: np.ndarray
    radius_mm: float = float("nan")  # the branch's measured radius

    def to_dict(self) -> dict:
        return {"branch": self.branch, "edge": self.edge, "theta_deg": round(self.theta_deg, 3),
                "theta_min_deg": round(self.theta_min_deg, 3), "cut": self.cut}


@dataclass
class ThetaReport:
    """theta of every evaluated centerline edge, the critical ones, and what was skipped."""

    theta_deg: dict[tuple[int, int], float]
    critical: list[CriticalEdge]
    warnings: list[str] = field(default_factory=list)


def edge_theta_deg(p0: np.ndarray, p1: np.ndarray, q_a: np.ndarray, q_b: np.ndarray) -> float:
    """theta (deg) at edge p0-p1 between triangles (p0, p1, q_a) and (p0, p1, q_b), all in
    frame-local coordinates (main plane = xz, A side = +y), measured on the A side."""
    ep = np.array([p1[0] - p0[0], 0.0, p1[2] - p0[2]])
    ep /= np.linalg.norm(ep)
    up = np.array([0.0, 1.0, 0.0])
    u = np.cross(up, ep)  # in the main plane, across the edge; (u, up) spans Pi
    e = p1 - p0
    angles = []
    for q in (q_a, q_b):
        n = np.cross(e, q - p0)
        t = np.cross(n, ep)  # trace of the triangle's plane in Pi
        w = q - p0 - np.dot(q - p0, e) / np.dot(e, e) * e  # towards the triangle, away from e
        if np.dot(t, w) < 0:
            t = -t
        angles.append(math.atan2(float(np.dot(t, up)), float(np.dot(t, u))))
    a_pos, a_neg = (angles[0], angles[1]) if math.cos(angles[0]) > math.cos(angles[1]) else (angles[1], angles[0])
    # sweep from the trace on the +u side counter-clockwise (through +up, the A side) to the other
    return math.degrees((a_neg - a_pos) % (2 * math.pi))


def evaluate_theta(cut: CuttingMesh, tree: CenterlineTree, frame: MainFrame, params: CriticalityParams = CriticalityParams(),
                   wall: WallParams = WallParams()) -> ThetaReport:
    """theta at every centerline edge that is a cutting-mesh edge; the critical ones listed."""
    params.validate()
    local = cut.local.vertices
    faces = cut.local.faces
    warnings: list[str] = []
    thetas: dict[tuple[int, int], float] = {}
    critical: list[CriticalEdge] = []
    for b in tree.branches:
        if params.fixed_theta_min_deg is not None:
            tmin = float(params.fixed_theta_min_deg)
        elif np.isfinite(b.radius_mm) and b.radius_mm > 0:
            tmin = theta_min_deg(b.radius_mm, wall.wall_mm, wall.squeezed_wall_mm)
        else:
            tmin = PAPER_THETA_MIN_DEG
            warnings.append(f"branch {b.id} has no measured radius: theta_min = {PAPER_THETA_MIN_DEG} deg (paper) used")
        pts = frame.to_local(b.points)
        for k in range(len(pts) - 1):
            key = (b.id, k)
            if key not in cut.edge_faces:
                warnings.append(f"edge {k} of branch {b.id} is not a cutting-mesh edge (projection conflict): theta not evaluated")
                continue
            p0, p1 = pts[k], pts[k + 1]
            if math.hypot(p1[0] - p0[0], p1[2] - p0[2]) < 1e-9:
                warnings.append(f"edge {k} of branch {b.id} is normal to the main plane: no Pi plane, theta not evaluated")
                continue
            third = []
            for f in cut.edge_faces[key]:
                corners = local[faces[f]]
                d = np.minimum(np.linalg.norm(corners - p0, axis=1), np.linalg.norm(corners - p1, axis=1))
                third.append(corners[int(np.argmax(d))])
            theta = edge_theta_deg(p0, p1, third[0], third[1])
            thetas[key] = theta
            side = "B" if theta < tmin else "A" if theta > 360.0 - tmin else None
            if side:
                critical.append(CriticalEdge(b.id, k, theta, tmin, side, b.points[k].copy(), b.points[k + 1].copy(), b.radius_mm))
    return ThetaReport(thetas, critical, warnings)


def find_critical_edges(cut: CuttingMesh, tree: CenterlineTree, frame: MainFrame, params: CriticalityParams = CriticalityParams(),
                        wall: WallParams = WallParams()) -> list[CriticalEdge]:
    """The critical centerline edges (see `evaluate_theta` for all thetas and the warnings)."""
    return evaluate_theta(cut, tree, frame, params, wall).critical
