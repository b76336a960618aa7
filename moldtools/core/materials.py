"""What the bench needs to buy and print: silicone to mix, core material, and whether each
printed solid fits the printer (`report.json["materials"]`).

Silicone: the cast is the TBT part (paper 2.2: the wall offset of the lumen, the disk and the
loft, minus the complete lumen), so its volume is the silicone that sets in the mold. Its
mass uses the density of the Shore 40A silicone (a parameter; 1.08 g/cm3 is the usual data
sheet value of Shore 40A platinum silicones); what to mix adds an excess for what never
reaches the cast (see `MaterialsParams`).

Printer: each mold part and the core must fit the Stratasys Fortus 450mc build envelope
(406 x 355 x 406 mm, paper 3.3.2). The check made: the solid's box in the axes of its file
(STL/3MF, the design's coordinates) fits the envelope in one of its six axis-aligned
orientations (the box laid on any of its faces and turned by 90 deg: its sorted extents
are each within the sorted envelope). An oblique placement could fit a longer part; that is
not tried, so "fits" is sure and "does not fit" means "not without turning it obliquely".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from moldtools.core.errors import InputError
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.params import check_numbers

PRINTER = "Stratasys Fortus 450mc"


@dataclass(frozen=True)
class MaterialsParams:
    """silicone_density_g_cm3: the cast's silicone (Shore 40A platinum silicones: 1.08).
    mix_excess_percent: silicone mixed beyond the cast's own: what stays on the cup and the
    stirrer, is lost when degassing, and fills the pouring basin and the vents above the
    cavity. These losses are a few grams whatever the cast, and the cast of a child's tree
    is some tens of grams, so 20 % (a common rule for small casts) rather than the 5-10 %
    used for big ones. printer_envelope_mm: the build envelope (x, y, z) of the printer
    (Fortus 450mc: 406 x 355 x 406)."""

    silicone_density_g_cm3: float = 1.08
    mix_excess_percent: float = 20.0
    printer_envelope_mm: tuple[float, float, float] = (406.0, 355.0, 406.0)

    def validate(self) -> None:
        check_numbers(self, "materials", positive=("silicone_density_g_cm3",), non_negative=("mix_excess_percent",))
        env = self.printer_envelope_mm
        if not (len(env) == 3 and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                      and v > 0 for v in env)):
            raise InputError(f"materials parameter printer_envelope_mm = {env!r} must be three positive numbers (mm)",
                             fix="give the printer's build envelope as x, y, z in mm (Fortus 450mc: 406, 355, 406)")


def fits_envelope(size_mm: np.ndarray, envelope_mm: tuple[float, float, float]) -> bool:
    """Whether a box of these extents fits the envelope in one of its axis-aligned
    orientations: sorted extents against the sorted envelope (if the i-th smallest extent
    exceeded the i-th smallest envelope side, no permutation could place it)."""
    return bool(np.all(np.sort(np.asarray(size_mm, float)) <= np.sort(np.asarray(envelope_mm, float))))


def solid_box(name: str, mesh: TriMesh, envelope_mm: tuple[float, float, float]) -> dict:
    """A printed solid's box (file axes, mm) and whether it fits the printer."""
    lo, hi = mesh.bbox()
    size = hi - lo
    return {"name": name, "bbox_min_mm": _r(lo), "bbox_max_mm": _r(hi), "size_mm": _r(size),
            "fits_printer": fits_envelope(size, envelope_mm)}


def materials_report(cast: TriMesh, core: TriMesh, parts: dict[str, TriMesh], params: MaterialsParams) -> dict:
    """`report.json["materials"]`: silicone volume, mass and the amount to mix; the core's
    volume; the mold parts' total; each printed solid's box and printer fit."""
    silicone_mm3 = cast.volume()
    mass_g = silicone_mm3 / 1000.0 * params.silicone_density_g_cm3
    printed = {**parts, "core": core}
    boxes = [solid_box(name, mesh, params.printer_envelope_mm) for name, mesh in printed.items()]
    return {
        "silicone": {"volume_mm3": round(silicone_mm3, 3), "density_g_cm3": params.silicone_density_g_cm3,
                     "mass_g": round(mass_g, 3), "mix_excess_percent": params.mix_excess_percent,
                     "to_mix_g": round(mass_g * (1.0 + params.mix_excess_percent / 100.0), 3)},
        "core": {"volume_mm3": round(core.volume(), 3), "material": "Stratasys SR30 or PVA (soluble)"},
        "mold_parts": {"count": len(parts), "volume_mm3": round(sum(m.volume() for m in parts.values()), 3)},
        "printer": {"name": PRINTER, "envelope_mm": [float(v) for v in params.printer_envelope_mm],
                    "check": "box in the file's axes, in any of its six axis-aligned orientations",
                    "all_fit": all(b["fits_printer"] for b in boxes)},
        "solids": boxes,
    }


def _r(v: np.ndarray) -> list[float]:
    return [round(float(x), 3) for x in v]
