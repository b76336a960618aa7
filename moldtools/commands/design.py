"""`moldtools design LUMEN CENTERLINE -o OUTDIR`: the mold parts of one airway."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from moldtools.commands import interrupt
from moldtools.core.errors import GeometryError, InputError
from moldtools.core.io.staging import prepare_output


def add_design_options(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """Options for every design parameter (defaults: the paper's values); returns them, so
    that `moldtools batch` can hand the same options on to each case."""
    g = parser.add_argument_group("design parameters (defaults: the paper's values)")
    return [
        g.add_argument("--wall-mm", type=float, default=2.0, help="TBT wall thickness (default 2)"),
        g.add_argument("--squeezed-wall-mm", type=float, default=0.8,
                       help="least wall left where a mold part slides past the cast: Eq. 1's r + 0.8 (default "
                            "0.8). The paper's text allows 40%% compression of the 2 mm wall (1.2 mm left); its "
                            "Eq. 1 and its 106 deg threshold use 0.8 mm left, and so does this default"),
        g.add_argument("--disk-diameter-mm", type=float, default=None, help="connection disk diameter (default 30)"),
        g.add_argument("--disk-thickness-mm", type=float, default=5.0, help="connection disk thickness (default 5)"),
        g.add_argument("--loft-mm", type=float, default=5.0, help="upward extension of the lumen (default 5)"),
        g.add_argument("--margin-mm", type=float, default=5.0, help="main body margin around the TBT (default 5)"),
        g.add_argument("--plate-thickness-mm", type=float, default=5.0, help="core plate thickness (default 5)"),
        g.add_argument("--plate-inset-mm", type=float, default=5.0,
                       help="core plate inset from the body's top face (default 5)"),
        g.add_argument("--chamfer-mm", type=float, default=0.5,
                       help="45 deg chamfer of the body's outer edges, on every part (paper 3.3.2: default 0.5; 0 sharp)"),
        g.add_argument("--grid-mm", type=float, default=5.0, help="cutting-mesh grid spacing (default 5)"),
        g.add_argument("--simplify-mm", type=float, default=0.5,
                       help="Douglas-Peucker tolerance of the centerline (default 0.5)"),
        g.add_argument("--theta-min-deg", type=float, default=None,
                       help="fixed theta threshold for every branch (paper: 106); default: Eq. 1 with each "
                            "branch's radius"),
        g.add_argument("--vent-diameter-mm", type=float, default=1.5,
                       help="diameter of the vent channels from each pocket of trapped air (default 1.5)"),
        g.add_argument("--fill-voxel-mm", type=float, default=None,
                       help="voxel of the casting fill simulation that finds the trapped air (default: a quarter "
                            "of the wall, 0.5 for the 2 mm wall)"),
        g.add_argument("--pin-diameter-mm", type=float, default=3.0,
                       help="diameter of the registration pins on the shared parting faces (default 3)"),
        g.add_argument("--min-pin-diameter-mm", type=float, default=2.0,
                       help="smaller pin tried, its length in proportion and a 1 mm wall round its hole, where a "
                            "pin of --pin-diameter-mm does not fit a pair of parts (default 2; give the pin's "
                            "diameter for no smaller pins)"),
        g.add_argument("--pin-allowance-mm", type=float, default=0.1,
                       help="gap between a pin and its hole: 0.1 for the Fortus 450mc (paper 3.3.2; default 0.1)"),
        g.add_argument("--pins-per-pair", type=int, default=2,
                       help="registration pins per pair of parts sharing a parting face, where it has room "
                            "(default 2; 0: no pins)"),
        g.add_argument("--silicone-density-g-cm3", type=float, default=1.08,
                       help="density of the Shore 40A silicone, for the mass to mix (default 1.08)"),
        g.add_argument("--mix-excess-percent", type=float, default=20.0,
                       help="silicone mixed beyond the cast's own mass: cup, stirrer, degassing, basin and vents "
                            "(default 20)"),
        g.add_argument("--min-mold-feature-mm", type=float, default=1.0,
                       help="thinnest wall of a mold part the printer makes and a technician can pull (default 1: "
                            "two roads of the Fortus T16 tip); each part's thinnest place away from the cavity's "
                            "edge is reported, and thinner parts are warned"),
        g.add_argument("--max-unlock-cuts", type=int, default=24,
                       help="where parts hold each other and no removal order exists, cut locked parts through "
                            "where they are held, at most this many cuts (default 24; each cut tried costs "
                            "3-8 s at 200k triangles; 0: none, such parts are reported as locked)"),
        g.add_argument("--no-merge", action="store_true",
                       help="keep every part the cuts make; by default neighbouring parts on one side whose union "
                            "still comes off, with the removal order kept, are merged (fewer, sturdier parts)"),
        g.add_argument("--no-trim-knife-edges", action="store_true",
                       help="keep each part's places thinner than --min-mold-feature-mm away from the cast; by "
                            "default such wedges (where two cuts, or a cut and the box's side, meet at an acute "
                            "angle) lose their tip, cut flat, before the pins"),
        g.add_argument("--allow-failed-checks", action="store_true",
                       help="exit 0 even if a self-check fails (the failures are still printed as errors and in "
                            "report.json); without it such a mold is written and the exit status is 3"),
        g.add_argument("--no-picture", action="store_true",
                       help="skip the pictures (report.html is written without them)"),
        g.add_argument("--step", action="store_true",
                       help="also write STEP (tessellated AP242): part_<name>.step, core.step, assembly.step; "
                            "~5 s and ~45 MB more at 200k triangles, so only when asked"),
        g.add_argument("--step-brep", action="store_true",
                       help="write the STEP files as faceted B-rep AP214 instead (coplanar facets merged into "
                            "planar faces; slow: curved cavities stay one face per triangle)"),
    ]


def params_from_args(args: argparse.Namespace):
    """DesignParams from the options above, validated (InputError names the option)."""
    from moldtools.core.design import DesignParams
    from moldtools.core.params import WallParams

    p = DesignParams(wall=WallParams(wall_mm=args.wall_mm, squeezed_wall_mm=args.squeezed_wall_mm),
                     simplify_tol_mm=args.simplify_mm, max_unlock_cuts=args.max_unlock_cuts,
                     merge_parts=not args.no_merge, trim_knife_edges=not args.no_trim_knife_edges)
    tbt = replace(p.tbt, disk_thickness_mm=args.disk_thickness_mm, loft_mm=args.loft_mm)
    if args.disk_diameter_mm is not None:
        tbt = replace(tbt, disk_diameter_mm=args.disk_diameter_mm)
    p = replace(
        p,
        tbt=tbt,
        body=replace(p.body, margin_mm=args.margin_mm, plate_thickness_mm=args.plate_thickness_mm,
                     plate_inset_mm=args.plate_inset_mm, chamfer_mm=args.chamfer_mm),
        cutting=replace(p.cutting, grid_mm=args.grid_mm),
        criticality=replace(p.criticality, fixed_theta_min_deg=args.theta_min_deg),
        checks=replace(p.checks, min_mold_feature_mm=args.min_mold_feature_mm),
        vents=replace(p.vents, diameter_mm=args.vent_diameter_mm,
                      fill=replace(p.vents.fill, voxel_mm=args.fill_voxel_mm)),
        pins=replace(p.pins, pin_diameter_mm=args.pin_diameter_mm, allowance_mm=args.pin_allowance_mm,
                     pins_per_pair=args.pins_per_pair, min_pin_diameter_mm=args.min_pin_diameter_mm),
        materials=replace(p.materials, silicone_density_g_cm3=args.silicone_density_g_cm3,
                          mix_excess_percent=args.mix_excess_percent),
    )
    p.validate()
    return p


def step_kind(args: argparse.Namespace) -> str | None:
    """The STEP files asked for: None, "tessellated" (--step) or "brep" (--step-brep)."""
    return "brep" if args.step_brep else "tessellated" if args.step else None


def design_and_write(case, params, outdir: Path, picture: bool, step: str | None = None,
                     allow_failed: bool = False) -> int:
    """Run the design, write it, print a summary; exit status 3 if a check failed (0 if
    `allow_failed`: the user asked to keep such a mold)."""
    from moldtools.core.design import run_design
    from moldtools.core.io.design_output import write_design

    result = run_design(case, params, cancelled=interrupt.requested)
    if interrupt.requested():  # a Ctrl-C a finalizer swallowed during the last step
        raise KeyboardInterrupt
    try:
        files = write_design(outdir, result, picture=picture, step=step)
    except GeometryError as exc:  # a file that does not read back as it should: the design's warnings too
        exc.step, exc.warnings = exc.step or "write", list(result.warnings)
        raise
    t = result.timings_s
    print(f"mold: {len(result.parts)} parts, {len(result.critical_edges)} critical edges, "
          f"{len(result.cutting_planes)} cutting planes, design {t['total']:.2f} s")
    if result.merge is not None and result.merge.merges:
        print(f"  merged: {result.merge.parts_before} parts to {result.merge.parts_after} "
              f"({', '.join(f'{m.taken} into {m.into}' for m in result.merge.merges)})")
    print(f"  core: {result.core.volume_mm3 / 1000:.2f} cm3, narrowest branch {result.core.narrowest_diameter_mm:.2f} mm")
    air = result.vents.to_dict()["trapped_air_mm3"]
    print(f"  trapped air while casting: {air['before']:.1f} mm3 before the vents, {air['after']:.1f} mm3 after "
          f"({len(result.vents.vents)} vents)")
    silicone = result.materials()["silicone"]
    print(f"  silicone: {silicone['volume_mm3'] / 1000:.2f} cm3, {silicone['mass_g']:.1f} g; mix {silicone['to_mix_g']:.1f} g "
          f"(+{silicone['mix_excess_percent']:g} %)")
    a = result.assembly
    print(f"  assembly: {len(a.order)} of {len(result.parts)} parts come off, in this order: {' '.join(a.order) or '-'}"
          + (f"; locked (see the errors): {' '.join(a.locked)}" if a.locked else ""))
    if a.locked and params.max_unlock_cuts == 0:
        print("  (--max-unlock-cuts 24, the default, cuts locked parts where they are held until they come apart)")
    if result.pins is not None:
        print(f"  {result.pins.summary()}")
    for part in result.parts:
        d = part.pull.direction
        pull = "none" if d is None else "(" + ", ".join(f"{x:+.3f}" for x in d) + ")"
        print(f"  part {part.name}: {part.mesh.volume() / 1000:.2f} cm3, pull {pull}")
    for w in result.warnings:
        print(f"warning: {w}", file=sys.stderr)
    print(f"wrote {len(files)} files to {outdir}")
    if not result.checks.passed:
        for f in result.checks.failures:
            print(f"error: check failed: {f}", file=sys.stderr)
        return 0 if allow_failed else 3
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("design", help="design the mold parts of an airway (STL per part, report.json, picture)",
                       description=__doc__)
    p.add_argument("lumen", type=Path, help="lumen surface (STL, OBJ, PLY; .gz ok), mm")
    p.add_argument("centerline", type=Path, help="centerline (IGES, VTK/VTP, Slicer .mrk.json, CSV)")
    p.add_argument("-o", "--output", type=Path, required=True, help="output folder")
    p.add_argument("--units", choices=["mm", "cm", "m"], default=None, help="units of the input files (default mm)")
    p.add_argument("--scale", type=float, default=1.0,
                   help="size both inputs by this factor about the origin after reading (e.g. 0.6: adult CT to child size)")
    p.add_argument("--root", default=None, help="override the root (upper trachea end) as X,Y,Z in mm, in the files' coordinates "
                        "(before --scale)")
    add_centerline_lps(p)
    add_design_options(p)
    p.set_defaults(run=run)


def add_centerline_lps(parser: argparse.ArgumentParser) -> None:
    """--centerline-lps, shared by `design` and `inspect`."""
    parser.add_argument("--centerline-lps", action="store_true",
                        help="the centerline is in LPS and the lumen in RAS, or the reverse (a common mix-up with "
                             "3D Slicer): negate the centerline's x and y")


def parse_root(text: str | None):
    if text is None:
        return None
    try:
        xyz = tuple(float(v) for v in text.split(","))
    except ValueError:
        xyz = ()
    if len(xyz) != 3:
        raise InputError(f"--root {text!r} is not X,Y,Z", fix="give three numbers in mm, e.g. --root 1.5,-20,88")
    return xyz


def run(args: argparse.Namespace) -> int:
    from moldtools.core.case import load_case

    t0 = time.perf_counter()
    params = params_from_args(args)
    prepare_output(args.output)  # before the work: an unwritable -o fails now, not after the design
    case = load_case(args.lumen, args.centerline, units=args.units, root_mm=parse_root(args.root),
                     scale=args.scale, centerline_lps=args.centerline_lps)
    status = design_and_write(case, params, args.output, picture=not args.no_picture, step=step_kind(args),
                              allow_failed=args.allow_failed_checks)
    print(f"total {time.perf_counter() - t0:.2f} s")
    return status
