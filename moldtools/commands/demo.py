"""`moldtools demo [OUTDIR]`: the main job on the built-in sample airway.

Writes the sample (lumen STL, centerline CSV/IGES, truth JSON) to OUTDIR/sample, reads it
back through the same import as user files, designs the mold into OUTDIR/mold and prints
the folder.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from moldtools.commands.design import add_design_options, design_and_write, params_from_args, step_kind
from moldtools.core.io.staging import prepare_output


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="run the whole design on the built-in sample airway", description=__doc__)
    p.add_argument("outdir", nargs="?", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    p.add_argument("--seed", type=int, default=0, help="sample seed (default 0)")
    p.add_argument("--malacia", action="store_true", help="flattened trachea (tracheomalacia)")
    add_design_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from moldtools.core.case import load_case
    from moldtools.core.sample import SampleParams, write_sample

    t0 = time.perf_counter()
    params = params_from_args(args)
    outdir = args.outdir.resolve()
    for folder in (outdir / "sample", outdir / "mold"):  # before the work, not after it
        prepare_output(folder)
    files = write_sample(outdir / "sample", SampleParams(seed=args.seed, malacia=args.malacia))
    print(f"sample airway (seed {args.seed}{', malacia' if args.malacia else ''}) in {outdir / 'sample'}")
    case = load_case(files["lumen.stl"], files["centerline.csv"])
    status = design_and_write(case, params, outdir / "mold", picture=not args.no_picture, step=step_kind(args),
                              allow_failed=args.allow_failed_checks)
    print(f"demo finished in {time.perf_counter() - t0:.1f} s; results in {outdir}")
    print(outdir)
    return status
