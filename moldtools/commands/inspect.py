"""`moldtools inspect LUMEN CENTERLINE`: load and check a case, print a JSON summary."""

from __future__ import annotations

import argparse
import json

from moldtools.commands.design import add_centerline_lps
from moldtools.core.case import case_summary, load_case


def _root(text: str) -> tuple[float, float, float]:
    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not X,Y,Z in mm") from None
    return x, y, z


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "inspect",
        help="check a lumen surface and a centerline, print a JSON summary",
        description="Load the lumen (STL/OBJ/PLY) and the centerline (IGES, VTK/VTP, Slicer "
                    ".mrk.json, CSV), build the centerline tree and print a JSON summary.",
    )
    p.add_argument("lumen", metavar="LUMEN", help="airway lumen surface (STL, OBJ or PLY)")
    p.add_argument("centerline", metavar="CENTERLINE", help="centerline file")
    p.add_argument("--units", choices=("mm", "cm", "m"), default=None,
                   help="the lumen file's length unit (default: mm; a size that says cm or m is refused)")
    p.add_argument("--root", type=_root, default=None, metavar="X,Y,Z",
                   help="upper end of the trachea in mm, e.g. --root=-1.3,171.5,465.5 (default: found "
                        "automatically)")
    add_centerline_lps(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    case = load_case(args.lumen, args.centerline, units=args.units, root_mm=args.root,
                     centerline_lps=args.centerline_lps)
    print(json.dumps(case_summary(case), indent=1))
    return 0
