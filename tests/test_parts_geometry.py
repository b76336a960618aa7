"""Capsule-in-a-box cases shared by the parts, pull and checks tests (helpers; one sanity test).

A blind tube: lumen = capsule of radius 4 mm (a branch's inner radius, the paper's general
threshold) along z, gross = the same capsule with radius 6 (2 mm wall), body = box minus
gross, split by the plane y = y0 into A (y > y0, pulled along +y) and B (pulled along -y).
Blind ends matter: a through-hole would let both halves slide off along z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import manifold3d as m3d
import numpy as np

from moldtools.core.geometry.mesh import TriMesh

R_LUMEN = 4.0
WALL = 2.0
HALF_LENGTH = 12.0  # of the straight part; caps beyond
BOX = (36.0, 36.0, 56.0)


def capsule(radius: float, half_length: float = HALF_LENGTH, segments: int = 128):
    """Capsule along z centred at the origin, as a revolved profile (manifold3d)."""
    n = segments // 4
    arc = [(radius * math.sin(t), -half_length - radius * math.cos(t)) for t in np.linspace(0, math.pi / 2, n)]
    top = [(x, -y) for x, y in reversed(arc)]
    profile = [(0.0, -half_length - radius)] + arc[1:] + top[:-1] + [(0.0, half_length + radius)]
    return m3d.Manifold.revolve(m3d.CrossSection([profile]), segments)


@dataclass
class CapsuleCase:
    lumen: TriMesh
    gross: TriMesh
    body: object  # manifold3d solids
    box: object
    gross_m: object
    parts: dict[str, TriMesh]


def capsule_case(y0: float = 0.0, gross_radius: float = R_LUMEN + WALL) -> CapsuleCase:
    box = m3d.Manifold.cube(BOX, center=True)
    gross_m = capsule(gross_radius)
    body = box - gross_m
    a = body.trim_by_plane([0.0, 1.0, 0.0], y0)
    b = body.trim_by_plane([0.0, -1.0, 0.0], -y0)
    return CapsuleCase(TriMesh.from_manifold(capsule(R_LUMEN)), TriMesh.from_manifold(gross_m), body, box,
                       gross_m, {"A": TriMesh.from_manifold(a), "B": TriMesh.from_manifold(b)})


def wrap_split(delta_deg: float) -> float:
    """y0 at which A wraps the gross circle by delta beyond its equator."""
    return -(R_LUMEN + WALL) * math.sin(math.radians(delta_deg))


def test_capsule_case_is_a_hollow_split_box():
    case = capsule_case()
    assert case.lumen.is_watertight() and case.gross.is_watertight()
    vol_gross = math.pi * 36 * 2 * HALF_LENGTH + 4 / 3 * math.pi * 216
    assert abs(case.gross.volume() - vol_gross) / vol_gross < 5e-3
    total = sum(p.volume() for p in case.parts.values())
    assert abs(total - case.body.volume()) < 1e-6 * case.body.volume()
    assert abs(case.parts["A"].volume() - case.parts["B"].volume()) < 1e-6 * total
