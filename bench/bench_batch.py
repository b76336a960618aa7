"""Benchmark of `moldtools batch` on the 4 sample variants (seeds 0, 1, 2 and malacia), with 1
and with 2 workers, through the CLI as a lab would run it.

    .venv/bin/python bench/bench_batch.py [--triangles 200000] [--workers 1,2]

Each worker count runs the same 4 cases once (wall time of the whole batch); the scaling
figure is the 1-worker time over the N-worker time. Results go to bench/batch.json and are
written as the "## Batch" section of bench/RESULTS.md (bench_design.py keeps it).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
VARIANTS = [("seed0", 0, False), ("seed1", 1, False), ("seed2", 2, False), ("malacia", 0, True)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--triangles", type=int, default=200_000)
    ap.add_argument("--workers", default="1,2")
    args = ap.parse_args()
    from moldtools.core.sample import SampleParams, write_sample

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        lines = ["name,lumen,centerline"]
        for name, seed, malacia in VARIANTS:
            files = write_sample(root / name, SampleParams(seed=seed, malacia=malacia, target_triangles=args.triangles))
            lines.append(f"{name},{files['lumen.stl']},{files['centerline.csv']}")
        (root / "cases.csv").write_text("\n".join(lines) + "\n")
        runs = []
        for workers in (int(w) for w in args.workers.split(",")):
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "moldtools.cli", "batch", str(root / "cases.csv"),
                                   "-o", str(root / f"out{workers}"), "--workers", str(workers), "--no-picture"],
                                  capture_output=True, text=True)
            wall = time.perf_counter() - t0
            summary = json.loads((root / f"out{workers}" / "batch.json").read_text())
            runs.append({"workers": workers, "wall_s": round(wall, 2), "exit": proc.returncode,
                         "cases": {c["name"]: {"status": c["status"], "s": c["seconds"], "parts": c.get("parts")}
                                   for c in summary["cases"]}})
            print(f"{workers} worker(s): {wall:.1f} s, exit {proc.returncode}", flush=True)
    base = runs[0]["wall_s"]
    for r in runs:
        r["speedup"] = round(base / r["wall_s"], 3)
    (HERE / "batch.json").write_text(json.dumps({"triangles": args.triangles, "runs": runs}, indent=1))
    section = ["## Batch (bench/bench_batch.py)", "",
               f"The 4 sample variants (seeds 0, 1, 2, malacia; {args.triangles:,} triangles) through "
               "`moldtools batch`, one run per worker count:", "",
               "| workers | batch wall (s) | speed-up | exit |", "|---|---|---|---|"]
    section += [f"| {r['workers']} | {r['wall_s']:.1f} | {r['speedup']:.2f} | {r['exit']} |" for r in runs]
    print("\n".join(section))
    results = HERE / "RESULTS.md"
    old = results.read_text() if results.is_file() else ""
    head = old[:old.index("## Batch")].rstrip() + "\n\n" if "## Batch" in old else old + "\n"
    results.write_text(head + "\n".join(section) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
