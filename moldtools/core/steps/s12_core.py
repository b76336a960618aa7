"""The core (paper 3.4): the complete lumen and the core plate, one dissolvable solid.

The core gives the cast its lumen. It is the complete lumen (the lumen cut square at the
trachea top, and its loft up through the connection disk) joined to the core plate, which
sits in the main body's plate recess and holds the lumen in place inside the mold while the
silicone sets. The plate is the recess's own shape (`BodyResult.plate_gross`: the body's upper
face inset by `plate_inset_mm`, `plate_thickness_mm` thick), and the main body step puts its
bottom on the disk top, so the loft runs into it. It is printed in a soluble material
(Stratasys SR30, or PVA) and dissolved out of the cast.

Checked here: one watertight solid, and it holds the whole (cut) lumen. Its narrowest branch
(twice the least branch radius measured on the lumen) is reported, with a warning below
`min_branch_diameter_mm`: a soluble FDM core thinner than that breaks when the mold is
closed or the silicone poured.

The plate has the pouring basin and the bolts' clearance holes (`s12_plate_features`); the
bolts' tapped holes in the mold parts are made on the final parts (pipeline "bolts" step).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import manifold3d as m3d

from moldtools.core.errors import GeometryError, InputError
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.geometry.tree import CenterlineTree
from moldtools.core.params import check_numbers
from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.steps.s03_tbt_part import TBTResult
from moldtools.core.steps.s04_main_body import BodyResult
from moldtools.core.steps.s12_plate_features import PlateFeatures, plate_features


@dataclass
class CoreParams:
    """min_branch_diameter_mm: the narrowest core branch printed without a warning. 2 mm is
    four roads of the Fortus 450mc's finest soluble-support tip (T12SR30, ~0.5 mm road)
    across: thinner columns of SR30 snap when handled (the paper's core had none)."""

    min_branch_diameter_mm: float = 2.0
    # basin_wall_mm: the least wall of plate around the loft and between holes: 4 roads of the
    # soluble tip (as above); basin_bridge_mm: the bridge that holds the plate's centre (and the
    # lumen) is as wide as the plate is thick, so it is no weaker across than through
    basin_wall_mm: float = 2.0
    basin_bridge_mm: float = 5.0
    # M4 bolts: ISO 273 medium clearance 4.5 mm, tap drill 3.3 mm (ISO 2306, 6H); 5 mm from the
    # edges leaves 2.75 mm of plate outside the hole; 10 mm of thread in the printed part is
    # 2.5 x the diameter, the usual engagement for a plastic nut
    bolt_clearance_mm: float = 4.5
    bolt_tap_mm: float = 3.3
    bolt_edge_mm: float = 5.0
    bolt_depth_mm: float = 10.0

    def validate(self) -> None:
        check_numbers(self, "core", positive=("min_branch_diameter_mm", "basin_wall_mm", "basin_bridge_mm",
                                              "bolt_clearance_mm", "bolt_tap_mm", "bolt_edge_mm", "bolt_depth_mm"))
        if self.bolt_tap_mm >= self.bolt_clearance_mm:
            raise InputError(f"core parameter bolt_tap_mm = {self.bolt_tap_mm:g} must be smaller than "
                             f"bolt_clearance_mm = {self.bolt_clearance_mm:g}",
                             fix="give the tap drill of the bolt (3.3 for M4) and its clearance (4.5 for M4)")


@dataclass
class CoreResult:
    """The core solid (world, mm), its volume, its narrowest branch and what was noticed."""

    core: TriMesh
    volume_mm3: float
    lumen_outside_mm3: float  # lumen volume not inside the core (0 for a sound core)
    narrowest_branch: int
    narrowest_diameter_mm: float
    features: PlateFeatures | None = field(default=None, repr=False)
    warnings: list[str] = field(default_factory=list)
    solid: m3d.Manifold | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict:
        return {"volume_mm3": round(self.volume_mm3, 3), "lumen_outside_mm3": float(f"{self.lumen_outside_mm3:.3g}"),
                "narrowest_branch": self.narrowest_branch,
                "narrowest_diameter_mm": round(self.narrowest_diameter_mm, 3), "warnings": list(self.warnings)}


# the lumen may stick out of the core by no more than this fraction of its volume: the union's
# own rounding (the core is the lumen's union with the loft and plate)
_LUMEN_OUTSIDE_REL = 1e-6


def build_core(tbt: TBTResult, body: BodyResult, tree: CenterlineTree, frame: MainFrame,
               params: CoreParams = CoreParams()) -> CoreResult:
    """(Complete lumen ∪ core plate) − basin − bolt holes as one watertight solid that holds
    the whole lumen."""
    params.validate()
    complete = tbt.solids.get("complete_lumen") or tbt.complete_lumen.to_manifold()
    plate = body.solid("plate_gross")
    features = plate_features(tbt, body.plate_gross, frame, params)
    if (features.basin ^ complete).volume() > 0.0:
        raise GeometryError("core: the pouring basin would cut the lumen's loft",
                            fix="give a larger basin_wall_mm")
    solid = (complete + plate) - (features.basin + features.plate_holes)
    if solid.status() != m3d.Error.NoError or solid.is_empty():
        raise GeometryError(f"core: complete lumen and plate do not make a valid solid ({solid.status()})")
    pieces = len(solid.decompose())
    if pieces != 1:
        raise GeometryError(f"core: complete lumen and plate make {pieces} pieces, not one (the loft does not "
                            "reach the plate, or the basin's bridge is cut)")
    mesh = TriMesh.from_manifold(solid)
    if not mesh.is_watertight():
        raise GeometryError("core: the solid is not watertight")
    lumen = tbt.solids.get("lumen") or tbt.lumen.to_manifold()
    outside = (lumen - solid).volume()
    if outside > _LUMEN_OUTSIDE_REL * lumen.volume():
        raise GeometryError(f"core: {outside:.3g} mm3 of the lumen lie outside the core")
    measured = [b for b in tree.branches if b.radius_mm > 0]  # NaN (not measured) compares False
    if not measured:
        raise GeometryError("core: no branch has a measured radius (build the tree with the lumen)")
    branch = min(measured, key=lambda b: b.radius_mm)
    diameter = 2.0 * float(branch.radius_mm)
    warnings = list(features.warnings)
    if diameter < params.min_branch_diameter_mm:
        warnings.append(f"core: branch {branch.id} is {diameter:.2f} mm across, under the "
                        f"{params.min_branch_diameter_mm:g} mm a soluble core is printed without breaking; "
                        "handle it with care, or scale the airway up")
    return CoreResult(mesh, solid.volume(), outside, branch.id, diameter, features, warnings, solid)
