"""Parametric feature solids (bolt holes, vents, pins) as manifold3d polygons fine enough for print."""

from __future__ import annotations

import math

import manifold3d as m3d
import numpy as np

from moldtools.core.geometry.distance import across_frame

# chord error of a feature's circle: far below the Fortus 450mc's finest road (0.127 mm layers),
# so the polygon is the circle as printed
CHORD_MM = 0.01


def circle_segments(radius: float, chord_mm: float = CHORD_MM) -> int:
    """Segments of a circle of `radius` whose chords stay within `chord_mm` of it (at least 32,
    a multiple of 4 so the polygon is symmetric about its axes)."""
    return max(32, 4 * math.ceil(math.pi / math.acos(max(1.0 - chord_mm / radius, -1.0)) / 4))


def cylinder(start: np.ndarray, d: np.ndarray, length: float, radius: float, segments: int | None = None
             ) -> m3d.Manifold:
    """The cylinder of `radius` along unit `d` from `start` for `length` (segments: by chord error
    unless given)."""
    rot = across_frame(np.asarray(d, float))
    n = circle_segments(radius) if segments is None else segments
    return m3d.Manifold.cylinder(float(length), float(radius), float(radius), n).transform(
        np.hstack([rot.T, np.asarray(start, float)[:, None]]))
