"""Every parameter of the design in one record (`DesignParams`), shared by all the steps."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from moldtools.core.errors import InputError
from moldtools.core.materials import MaterialsParams
from moldtools.core.params import WallParams, check_numbers
from moldtools.core.steps.s03_tbt_part import TBTParams
from moldtools.core.steps.s04_main_body import BodyParams
from moldtools.core.steps.s05_cutting_mesh import CuttingMeshParams
from moldtools.core.steps.s06_criticality import CriticalityParams
from moldtools.core.steps.s08_mold_parts import CleanParams
from moldtools.core.steps.s09_pull import PullParams
from moldtools.core.steps.s11_checks import ChecksParams
from moldtools.core.steps.s12_core import CoreParams
from moldtools.core.steps.s13_assembly import AssemblyParams
from moldtools.core.steps.s14_vents import VentParams
from moldtools.core.steps.s15_pins import PinParams


@dataclass
class DesignParams:
    """Every parameter of the design, with the paper's values as defaults: one set for all
    the steps (the wall, which several steps use, is held once, in `wall`)."""

    wall: WallParams = field(default_factory=WallParams)
    simplify_tol_mm: float = 0.5
    tbt: TBTParams = field(default_factory=TBTParams)
    body: BodyParams = field(default_factory=BodyParams)
    cutting: CuttingMeshParams = field(default_factory=CuttingMeshParams)
    criticality: CriticalityParams = field(default_factory=CriticalityParams)
    clean: CleanParams = field(default_factory=CleanParams)
    pull: PullParams = field(default_factory=PullParams)
    core: CoreParams = field(default_factory=CoreParams)
    assembly: AssemblyParams = field(default_factory=AssemblyParams)
    checks: ChecksParams = field(default_factory=ChecksParams)
    vents: VentParams = field(default_factory=VentParams)
    pins: PinParams = field(default_factory=PinParams)
    materials: MaterialsParams = field(default_factory=MaterialsParams)
    # theta is checked only at centerline edges: a part that still fails (no pull cone, or it
    # comes too close to the cast when pulled) is cut again through where it fails
    # (`fix_planes`), at most this many extra cuts in all
    max_extra_cuts: int = 10
    # parts can still hold each other among rigid neighbours (no removal order): a locked part
    # is cut through where it is held (`s13_unlock`), at most this many cuts in all. Each kept
    # cut frees at least a min_extra_part_mm3 piece, so the budget bounds the time (a removal
    # plan per candidate, ~3 s at 200k; the search also stops when no cut frees more). 24:
    # about two cuts per part of a child airway's mold (the sample gives 9-16 parts before
    # these cuts; a cycle is often cut on both sides): at 200k seed 2 took 4, malacia 1 and
    # seed 1 12 (15 before its vertices were ordered: the count moves with the last digits), so
    # 12 left it locked once. The search is made in the design's own place (geometry.placement), so it does
    # not depend on where the scanner put the patient.
    max_unlock_cuts: int = 24
    # fewer, sturdier parts: neighbouring parts whose union still comes off, with the removal
    # order kept, are merged (`s13_merge`); off, the parts are those the cuts made
    merge_parts: bool = True
    # the knife edges away from the cast cut off the parts before the pins (`s15_knife_edges`):
    # each wedge's tip cut flat where it is thinner than the printer makes. On the final parts of
    # sample seeds 3, 4, 10 and 11 at 100k it cut the area the checks count thinner than 1 mm from
    # 1565 to 425 mm2 (227 mm2 of it one part that is a thin plate as a whole)
    trim_knife_edges: bool = True
    # an extra cut must not leave a crumb: both halves at least this big (a piece of a few mm3
    # is hard to print, to find and to place)
    min_extra_part_mm3: float = 100.0

    def validate(self) -> None:
        """InputError naming the first parameter, of any step, that makes no sense."""
        check_numbers(self, "design", non_negative=("simplify_tol_mm", "min_extra_part_mm3"))
        for name, default in (("max_extra_cuts", 10), ("max_unlock_cuts", 24)):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 0):
                raise InputError(f"design parameter {name} = {value!r} must be a whole number >= 0",
                                 fix=f"give {name} as 0 or more (its default: {default})")
        if not isinstance(self.merge_parts, bool):
            raise InputError(f"design parameter merge_parts = {self.merge_parts!r} must be true or false",
                             fix="give merge_parts as True or False (its default: True)")
        for step in (self.wall, self.tbt, self.body, self.cutting, self.criticality, self.clean, self.pull,
                     self.core, self.assembly, self.checks, self.vents, self.pins, self.materials):
            step.validate()

    def to_dict(self) -> dict:
        return asdict(self)
