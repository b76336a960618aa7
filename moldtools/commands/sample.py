"""`moldtools sample OUTDIR`: write the built-in synthetic paediatric airway."""

from __future__ import annotations

import argparse
import time

from moldtools.core.sample import SampleParams, make_sample, save_sample


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sample",
        help="write the built-in paediatric airway sample (lumen STL, centerline CSV/IGES, truth JSON)",
        description="Write a deterministic synthetic tracheo-bronchial tree of a child of ~4 years.",
    )
    p.add_argument("outdir", metavar="OUTDIR", help="folder to write into (created if missing)")
    p.add_argument("--seed", type=int, default=SampleParams.seed, help="anatomy variation (default 0)")
    p.add_argument("--malacia", action="store_true", help="flatten the lower trachea (tracheomalacia)")
    p.add_argument("--triangles", type=int, default=SampleParams.target_triangles,
                   help="target triangle count of the lumen (default 200000)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    sample = make_sample(SampleParams(seed=args.seed, malacia=args.malacia,
                                      target_triangles=args.triangles))
    paths = save_sample(args.outdir, sample)
    mesh = sample.truth["mesh"]
    lo, hi = mesh["bbox_mm"]
    size = " x ".join(f"{b - a:.1f}" for a, b in zip(lo, hi))
    print(f"sample: {mesh['triangles']} triangles, volume {mesh['volume_mm3']:.1f} mm3, "
          f"bbox {size} mm, {len(sample.polylines)} branches, "
          f"{time.perf_counter() - t0:.2f} s")
    for path in paths.values():
        print(f"wrote {path}")
    return 0
