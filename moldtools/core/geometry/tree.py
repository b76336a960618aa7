"""The centerline tree (paper 4.1) as plain data, with JSON round-trip.

A `CenterlineTree` is a rooted tree of branches. Each branch is a polyline that starts at its
parent's end point (the bifurcation) and runs outwards; the root branch (the trachea,
generation 0) starts at the root, the upper end of the trachea. Building a tree from raw
polylines lives in `moldtools.core.steps.s01_centerline_tree`; this module only holds the data.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Branch:
    """One branch: points (n, 3) in mm from the proximal end (bifurcation or root) outwards."""

    id: int
    parent: int  # -1 for the root branch
    generation: int  # trachea = 0
    points: np.ndarray
    radius_mm: float = float("nan")  # measured from the lumen (median centerline-to-surface)
    children: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.points = np.asarray(self.points, dtype=np.float64).reshape(-1, 3)

    @property
    def length_mm(self) -> float:
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())


@dataclass
class CenterlineTree:
    """Rooted centerline tree. `branches` is ordered so that a parent precedes its children."""

    branches: list[Branch]
    root_point: np.ndarray
    warnings: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.root_point = np.asarray(self.root_point, dtype=np.float64).reshape(3)

    # --- queries -----------------------------------------------------------------------
    def branch(self, branch_id: int) -> Branch:
        for b in self.branches:
            if b.id == branch_id:
                return b
        raise KeyError(branch_id)

    @property
    def root_branch(self) -> Branch:
        return next(b for b in self.branches if b.parent < 0)

    @property
    def bifurcations(self) -> np.ndarray:
        """Points where a branch has two or more children (trifurcations count once)."""
        pts = [b.points[-1] for b in self.branches if len(b.children) >= 2]
        return np.array(pts).reshape(-1, 3)

    @property
    def endpoints(self) -> np.ndarray:
        """Distal ends of terminal branches."""
        pts = [b.points[-1] for b in self.branches if not b.children]
        return np.array(pts).reshape(-1, 3)

    @property
    def max_generation(self) -> int:
        return max(b.generation for b in self.branches)

    @property
    def n_points(self) -> int:
        """Distinct points: a child's first point is its parent's last and counts once."""
        return int(sum(len(b.points) - (0 if b.parent < 0 else 1) for b in self.branches))

    def all_points(self) -> np.ndarray:
        return np.vstack([b.points if b.parent < 0 else b.points[1:] for b in self.branches])

    def edges(self) -> list[tuple[int, int, np.ndarray, np.ndarray]]:
        """(branch id, edge index within branch, start, end) for every centerline edge."""
        out = []
        for b in self.branches:
            for i in range(len(b.points) - 1):
                out.append((b.id, i, b.points[i], b.points[i + 1]))
        return out

    # --- JSON ----------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "version": 1,
            "root_point": self.root_point.tolist(),
            "warnings": list(self.warnings),
            "branches": [
                {
                    "id": b.id,
                    "parent": b.parent,
                    "generation": b.generation,
                    "radius_mm": None if np.isnan(b.radius_mm) else float(b.radius_mm),
                    "children": list(b.children),
                    "points": b.points.round(6).tolist(),
                }
                for b in self.branches
            ],
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), separators=(",", ":"))

    @staticmethod
    def from_dict(d: dict) -> "CenterlineTree":
        branches = [
            Branch(
                id=int(b["id"]),
                parent=int(b["parent"]),
                generation=int(b["generation"]),
                points=np.array(b["points"], dtype=np.float64),
                radius_mm=float("nan") if b.get("radius_mm") is None else float(b["radius_mm"]),
                children=[int(c) for c in b.get("children", [])],
            )
            for b in d["branches"]
        ]
        return CenterlineTree(branches, np.array(d["root_point"]), list(d.get("warnings", [])))

    @staticmethod
    def from_json(text: str) -> "CenterlineTree":
        return CenterlineTree.from_dict(json.loads(text))
