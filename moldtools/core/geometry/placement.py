"""Where the design lies in the input's coordinates (where the scanner put the patient).

The design is made near the origin: the lumen and the centerline are moved by `-origin` when
a case is loaded (`moldtools.core.case`). Nothing it decides can then depend on where the
scanner put the patient: mesh booleans, their tolerances and a float32 snap all scale with
the distance from the origin (at 1.4 m a float32 step is 1.2e-4 mm, 16 times that at 100 mm),
and the design is a chain of choices near thresholds that such a difference can tip.

So every geometry in memory (step results, the FreeCAD objects) is in the design's place,
and what a user reads is in the input's coordinates: files and report.json are written back
by `origin` (`moldtools.core.io.design_output`, `moldtools.core.design`), and a message
names a point with `point_text`, which adds the origin that the code running the steps set with
`input_origin`.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

import numpy as np

_ORIGIN: ContextVar[np.ndarray | None] = ContextVar("moldtools_input_origin", default=None)


def design_origin(vertices: np.ndarray) -> np.ndarray:
    """The input point the design puts at its origin: the middle of the vertices' box.

    The same lumen moved by any offset gets the same design coordinates to the bit when its
    float32 corners move exactly (an offset on a coarse binary grid): the box's corners are
    corners, their mean is exact in float64, and so is each corner minus it."""
    v = np.asarray(vertices, dtype=np.float64)
    return 0.5 * (v.min(axis=0) + v.max(axis=0))


@contextmanager
def input_origin(origin: np.ndarray | None) -> Iterator[None]:
    """Within this block `point_text` gives points in the input's coordinates (`origin` added)."""
    token = _ORIGIN.set(None if origin is None else np.asarray(origin, dtype=np.float64))
    try:
        yield
    finally:
        _ORIGIN.reset(token)


def to_input(p: np.ndarray) -> np.ndarray:
    """A design point in the input's coordinates (under the current `input_origin`)."""
    origin = _ORIGIN.get()
    p = np.asarray(p, dtype=np.float64)
    return p if origin is None else p + origin


def point_text(p: np.ndarray, digits: int = 1) -> str:
    """A design point as a message names it: "(x, y, z)" in the input's coordinates, mm."""
    return "(" + ", ".join(f"{x:.{digits}f}" for x in to_input(p)) + ")"
