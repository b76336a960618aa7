"""Each part's thinnest place (issue 9, "fewer, sturdier parts"): a part thinner than the
printer can make breaks when it is pulled off the cast, or prints as a ragged sliver.
Reported per part, with the surface area thinner than `ChecksParams.min_mold_feature_mm`;
the band within that distance of the cavity's edge (where a cutting plane meets the cavity
at a grazing angle, paper 5) is exempt: the procedure makes a wedge there that chamfering,
not the cut, must deal with.
"""

from __future__ import annotations

import numpy as np

from moldtools.core.cancel import checkpoint
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.placement import point_text
from moldtools.core.geometry.thickness import Thinnest, thinnest_place
from moldtools.core.steps.s09_pull import CavitySurface, cavity_facets


def cavity_edge_points(part: TriMesh, facets: np.ndarray) -> np.ndarray:
    """The part's vertices where its cavity facets meet its other faces (the cavity's edge)."""
    on = np.zeros(part.n_faces, dtype=bool)
    on[facets] = True
    touched = np.zeros((len(part.vertices), 2), dtype=bool)
    touched[part.faces[on].ravel(), 0] = True
    touched[part.faces[~on].ravel(), 1] = True
    return part.vertices[touched.all(axis=1)]


def part_thinnest(name: str, part: TriMesh, cavity: CavitySurface, feature_mm: float, patch_mm2: float
                  ) -> Thinnest | None:
    """The thinnest place of mold part `name` away from the cavity's edge (band: `feature_mm`)."""
    checkpoint()
    edge = cavity_edge_points(part, cavity_facets(part, cavity))
    return thinnest_place(name, part, edge, feature_mm, feature_mm, patch_mm2)


def thin_warning(thinnest: list[Thinnest]) -> list[str]:
    """One line naming the parts thinner than the printer's least feature, thinnest first."""
    thin = sorted((t for t in thinnest if t.thinner_area_mm2 > 0.0), key=lambda t: t.thickness_mm)
    if not thin:
        return []
    feature = thin[0].feature_mm
    places = "; ".join((f"{t.part} {t.thickness_mm:.2f} mm at {point_text(t.location_mm, 2)} ({t.thinner_area_mm2:.1f} mm2 under "
                        f"{feature:g} mm)") for t in thin)
    return [f"{len(thin)} of {len(thinnest)} parts are thinner than {feature:g} mm (--min-mold-feature-mm) away "
            f"from the cavity's edge, fragile to print and to pull: {places}"]
