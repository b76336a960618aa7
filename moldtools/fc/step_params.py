"""Design parameters as FreeCAD properties: `DesignParams` flattened into one property per
number, each on the document object of the step that first uses it.

A parameter lives on the earliest step that reads it, so editing it touches that object and,
through the links, every later step: FreeCAD's recompute then re-runs exactly the steps the
parameter can change. Fields added to `DesignParams` later (another step's parameters) are
found by walking the dataclass; one whose owner is not listed goes to the first step, the
safe choice (everything recomputes). Lengths are App::PropertyLength, angles
App::PropertyAngle; a field that may be None ("automatic") gets a companion
`<Name>Automatic` boolean.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, fields, is_dataclass, replace

from moldtools.core.design_params import DesignParams
from moldtools.core.errors import InputError
from moldtools.fc.properties import Prop

# DesignParams field -> the step that first reads it (see the module docstring). `checks` and
# `pull` are read by the refinement inside the pulls step, `assembly` by its removal plans; the extra-cut limits also by the
# parts step, which replays the extra cuts of an edited design.
OWNERS: dict[str, str] = {
    "simplify_tol_mm": "tree", "wall": "tbt", "tbt": "tbt", "body": "body", "cutting": "cutting_mesh",
    "criticality": "criticality", "clean": "parts", "max_extra_cuts": "parts", "max_unlock_cuts": "parts",
    "min_extra_part_mm3": "parts", "merge_parts": "pulls", "trim_knife_edges": "pins",
    "pull": "pulls", "checks": "pulls", "core": "core", "assembly": "pulls", "vents": "vents",
    "pins": "pins",
    # read by no step, only by the report: on the last step, so a change re-runs the least
    "materials": "checks",
}
# property group of a nested record; a top-level number goes to "Design"
GROUPS: dict[str, str] = {
    "wall": "Wall", "tbt": "TBT part", "body": "Main body", "cutting": "Cutting mesh", "criticality": "Criticality",
    "clean": "Sub-parts", "pull": "Pull directions", "checks": "Checks", "core": "Core", "assembly": "Assembly",
    "vents": "Vents", "pins": "Pins", "materials": "Materials",
}
TOOLTIPS: dict[str, str] = {
    "rim_depth_mm": "The core plate pocket's rim is a part of its own, cut this far under the pocket's floor",
    "basin_wall_mm": "Least wall of core plate around the loft and around the bolt holes",
    "basin_bridge_mm": "Width of the bridge that holds the plate's centre (and the lumen) across the pouring basin",
    "bolt_clearance_mm": "Clearance hole of the bolts through the core plate (M4: 4.5)",
    "bolt_tap_mm": "Tapped hole of the bolts in the mold parts under the plate (M4: 3.3)",
    "bolt_edge_mm": "Distance of the bolt holes from the plate's edges",
    "bolt_depth_mm": "Depth of the bolts' tapped holes in the mold parts",
    "min_holding_face_mm2": "Contact faces facing one way smaller than this in all do not hold a part (below a printed road)",
    "interference_mm": "A layer two parts share that is thinner than this does not count as running into the other",
    "diameter_mm": "Diameter of the vent channels",
    "min_wall_mm": "Least mold wall between a vent and any other cast space or the lumen",
    "max_tilt_deg": "Largest tilt of a vent from straight up",
    "max_rounds": "Rounds of fill simulation and venting (a vent can show a pocket under it)",
    "voxel_mm": "Voxel of the casting fill simulation (automatic: a quarter of the wall)",
    "max_voxels": "Largest voxel grid of the fill simulation (coarsened above it)",
    "pin_diameter_mm": "Diameter of the registration pins on the shared parting faces",
    "pin_length_mm": "How far a pin reaches into the neighbouring part, all round",
    "allowance_mm": "Gap between a pin and its hole (Fortus 450mc: 0.1 mm)",
    "pin_wall_mm": "Least mold around a pin's hole (to the cavity, other parts, vents, bolt holes, the outside)",
    "pins_per_pair": "Registration pins per pair of parts sharing a parting face, where it has room (0: none)",
    "min_pin_diameter_mm": "Smaller pin (its length in proportion) tried where the pin does not fit a pair of parts",
    "min_pin_wall_mm": "Least mold around the smaller pin's hole",
    "pin_max_tilt_deg": "Largest angle between a pin (along the pull) and the parting face's normal",
    "silicone_density_g_cm3": "Density of the Shore 40A silicone, for the mass to mix",
    "mix_excess_percent": "Silicone mixed beyond the cast's own mass (cup, stirrer, degassing, basin, vents)",
    "wall_mm": "Wall thickness of the silicone cast: the lumen is offset outwards by it (paper 2.2: 2 mm)",
    "squeezed_wall_mm": "Least wall left where a mold part slides past the cast (Eq. 1's r + 0.8: 0.8 mm)",
    "simplify_tol_mm": "Douglas-Peucker tolerance of the centerline before the cutting mesh is built",
    "disk_thickness_mm": "Thickness of the connection disk on top of the trachea",
    "disk_diameter_mm": "Diameter of the connection disk (set by the locking system)",
    "loft_mm": "Upward extension of the lumen through the disk (the core's stem)",
    "offset_voxel_mm": "Voxel size of the wall offset's distance field",
    "margin_mm": "Margin of the main body around the TBT gross shape",
    "plate_thickness_mm": "Thickness of the core plate",
    "plate_inset_mm": "Inset of the core plate from the body's top face",
    "chamfer_mm": "45 deg chamfer of the main body's outer edges, so of every part's outside edges (paper: 0.5 mm; 0: sharp)",
    "grid_mm": "Grid spacing of the cutting mesh on the main plane (paper: 5 mm)",
    "overhang_mm": "How far the cutting-mesh grid extends past the body box",
    "tip_extension_mm": "Extension of the cutting mesh past each terminal end",
    "overlap_tol_mm": "Projected centerline pieces closer than this count as overlapping",
    "grid_height": "'plane': grid on the main plane (paper); 'centerline': lifted towards the centerline",
    "fixed_theta_min_deg": "One theta threshold for every branch (paper: 106 deg) instead of Eq. 1 per radius",
    "sliver_mm3": "Pieces of the booleans smaller than this are dropped as debris",
    "min_contact_mm2": "Least shared face area that counts as two pieces touching",
    "max_extra_cuts": "Most extra cuts the refinement may add where a part does not come off",
    "max_unlock_cuts": "Most extra cuts made where the parts hold each other (no removal order)",
    "min_extra_part_mm3": "An extra cut must leave both halves at least this big",
    "merge_parts": "Merge neighbouring parts whose union still comes off, keeping the removal order",
    "trim_knife_edges": "Cut off each part's places thinner than the least mold feature, away from the cast, before the pins",
    "radius_mm": "Branch radius of Eq. 1 for every facet (automatic: the nearest branch's)",
    "facet_tol_mm": "A part face is a cavity facet if it lies this close to the cavity",
    "smoothing_mm": "Normal averaging length of the cavity facets",
    "wall_tol_mm": "Tolerance of the wall check below the wall thickness",
    "demold_tol_mm": "Tolerance of the demolding check below the squeezed wall",
    "volume_rel_tol": "Relative tolerance of the volume balance check",
    "sample_mm": "Sampling step of the part faces in the checks",
    "min_step_mm": "Smallest step of the sphere tracing that locates a demolding failure",
    "min_mold_feature_mm": "Thinnest wall of a part the printer makes and a technician can pull: thinner places are reported",
    "thin_patch_mm2": "A thin place must cover at least this much of a part's surface to count",
    "report_band_mm": "Points passing within this much above the limit are moved in the check",
    "min_branch_diameter_mm": "Narrowest core branch printed without a warning",
    "overlap_mm3": "Shared volume that counts as a part running into a rigid neighbour",
    "first_travel_mm": "First travel sampled in the assembly check (then doubled)",
}
# FreeCAD property type by the unit a field's name ends with
_UNIT_TYPES = (("_mm3", "App::PropertyVolume"), ("_mm2", "App::PropertyArea"), ("_mm", "App::PropertyLength"),
               ("_deg", "App::PropertyAngle"))


@dataclass(frozen=True)
class ParamField:
    """One leaf number of DesignParams: its path, property, type and default."""

    path: tuple[str, ...]  # e.g. ("wall", "wall_mm")
    prop: str  # e.g. "Wall"
    type: str
    group: str
    owner: str  # step name
    default: typing.Any
    optional: bool  # None allowed ("automatic")

    @property
    def name(self) -> str:
        return self.path[-1]

    @property
    def auto_prop(self) -> str:
        return self.prop + "Automatic"

    def props(self) -> tuple[Prop, ...]:
        tip = TOOLTIPS.get(self.name, f"design parameter {'.'.join(self.path)}")
        out = (Prop(self.type, self.prop, self.group, tip),)
        if self.optional:
            out += (Prop("App::PropertyBool", self.auto_prop, self.group, f"Automatic {self.prop}: " + tip),)
        return out


def _prop_name(name: str) -> str:
    """wall_mm -> Wall, fixed_theta_min_deg -> FixedThetaMin, max_extra_cuts -> MaxExtraCuts."""
    for suffix, _ in _UNIT_TYPES:
        if name.endswith(suffix):
            name = name[: -len(suffix)]
            break
    return "".join(w[:1].upper() + w[1:] for w in name.split("_"))


def _leaf_type(name: str, annotation) -> tuple[str, bool] | None:
    """(FreeCAD type, optional) of a leaf field, None for a field not shown (not a number/str/bool)."""
    if typing.get_origin(annotation) is tuple:
        return None  # a tuple (the printer's envelope) is not a property: its default stands
    args = typing.get_args(annotation)
    optional = type(None) in args
    base = next((a for a in args if a is not type(None)), annotation) if args else annotation
    if base is bool:
        return "App::PropertyBool", optional
    if base is int:
        return "App::PropertyInteger", optional
    if base is str:
        return "App::PropertyString", optional
    if base is float:
        for suffix, kind in _UNIT_TYPES:
            if name.endswith(suffix):
                return kind, optional
        return "App::PropertyFloat", optional
    return None


def _walk(cls, prefix: tuple[str, ...], owner: str | None) -> list[ParamField]:
    hints = typing.get_type_hints(cls)
    default = cls()
    out = []
    for f in fields(cls):
        path = prefix + (f.name,)
        step = owner or OWNERS.get(f.name, "tree")
        hint = hints[f.name]
        if isinstance(hint, type) and is_dataclass(hint):
            out += _walk(hint, path, step)
            continue
        kind = _leaf_type(f.name, hint)
        if kind is None:
            continue
        group = GROUPS.get(prefix[0], "Design") if prefix else "Design"
        out.append(ParamField(path, _prop_name(f.name), kind[0], group, step, getattr(default, f.name), kind[1]))
    return out


def param_fields() -> list[ParamField]:
    """Every shown leaf of DesignParams, in declaration order, with unique property names."""
    out = []
    seen: set[str] = set()
    for p in _walk(DesignParams, (), None):
        if p.prop in seen:  # a second record with a field of that name: its property gets the record's name
            p = replace(p, prop=_prop_name(p.path[0]) + p.prop)
        seen.add(p.prop)
        out.append(p)
    return out


def fields_of(step: str) -> list[ParamField]:
    return [p for p in param_fields() if p.owner == step]


def set_param(obj, p: ParamField, value) -> None:
    """Write a parameter value (None: automatic) to its property."""
    if p.optional:
        setattr(obj, p.auto_prop, value is None)
    if value is not None:
        setattr(obj, p.prop, value)


def _read(obj, p: ParamField):
    if p.optional and getattr(obj, p.auto_prop):
        return None
    value = getattr(obj, p.prop)
    return float(value.Value) if hasattr(value, "Value") else value


def params_from_objects(objects_by_step: dict) -> DesignParams:
    """DesignParams from the properties of the step objects (step name -> object); a step
    whose object is missing keeps the defaults. InputError names a nonsense value."""
    values: dict[tuple[str, ...], typing.Any] = {}
    for p in param_fields():
        obj = objects_by_step.get(p.owner)
        if obj is not None and p.prop in obj.PropertiesList:
            values[p.path] = _read(obj, p)
    params = build_params(values)
    params.validate()
    return params


def build_params(values: dict[tuple[str, ...], typing.Any]) -> DesignParams:
    """DesignParams with the given leaf values (by field path), the rest default."""
    return _build(DesignParams, (), values)


def _build(cls, prefix: tuple[str, ...], values: dict):
    hints = typing.get_type_hints(cls)
    default = cls()
    kwargs = {}
    for f in fields(cls):
        path = prefix + (f.name,)
        hint = hints[f.name]
        if isinstance(hint, type) and is_dataclass(hint):
            kwargs[f.name] = _build(hint, path, values)
        elif path in values:
            kwargs[f.name] = values[path]
    return replace(default, **kwargs)


def split_kwargs(kwargs: dict) -> dict[tuple[str, ...], typing.Any]:
    """make_project's keyword arguments (leaf field names: wall_mm=2.5, or paths: tbt_loft_mm=4) by field path;
    InputError for an unknown name, listing the known ones."""
    fields_ = param_fields()
    # a leaf's own name (the first record's, if two share it) or its full path joined by "_"
    by_name = {"_".join(p.path): p for p in fields_} | {p.name: p for p in reversed(fields_)}
    out = {}
    for key, value in kwargs.items():
        if key not in by_name:
            raise InputError(f"unknown design parameter {key!r}",
                             fix="give one of " + ", ".join(sorted(by_name)))
        out[by_name[key].path] = value
    return out

