"""Benchmark of `moldtools design` on the built-in sample at three sizes.

    .venv/bin/python bench/bench_design.py [--sizes 50000,200000,1000000] [--runs 5]

Each size runs in its own process (so peak memory is that size's own): the sample is written
and read back through the normal import, then `run_design` runs `--runs` times; every step's
median is reported, and a plane edit: the last applied cutting plane moved 0.5 mm and the
design re-run from the previous one (`run_design(..., planes=, previous=, merges=)`: its
merges made again by name), as the
workbench does when a user drags a plane. The baseline, run once in this process, is the same cavity cut done two
ways on the same part: the main-body box minus the lumen of a 20k-triangle sample, in
OpenCASCADE (the lumen sewn into a faceted B-rep solid, then BRepAlgoAPI_Cut) and in
manifold3d. Figures are quoted as seconds and as a ratio to the OpenCASCADE cut, since
machines here are noisy. Results go to bench/results.json and bench/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _sample_case(triangles: int, workdir: Path):
    from moldtools.core.case import load_case
    from moldtools.core.sample import SampleParams, write_sample

    files = write_sample(workdir / f"sample_{triangles}", SampleParams(target_triangles=triangles))
    t0 = time.perf_counter()
    case = load_case(files["lumen.stl"], files["centerline.csv"])
    return case, time.perf_counter() - t0


BATCH_HEADING = "## Batch"  # the section bench_batch.py writes into RESULTS.md


def run_size(triangles: int, runs: int) -> dict:
    """All runs of one size (called in a child process)."""
    from moldtools.core.design import DesignParams, run_design

    with tempfile.TemporaryDirectory() as tmp:
        case, load_s = _sample_case(triangles, Path(tmp))
    steps: dict[str, list[float]] = {}
    result = None
    for _ in range(runs):
        result = run_design(case, DesignParams())
        for k, v in result.timings_s.items():
            steps.setdefault(k, []).append(v)
    # a user's plane edit: the last plane that split a part moved 0.5 mm along its normal, the
    # design re-run from the previous one (only what the edit touches runs again)
    k = max(i for i, p in enumerate(result.cutting_planes) if p.splits is not None)
    edit_s = []
    for r in range(runs):
        planes = list(result.cutting_planes)
        planes[k] = replace(planes[k], origin=planes[k].origin + (0.5 + 0.1 * r) * planes[k].normal, source="user")
        t0 = time.perf_counter()
        run_design(case, planes=planes, previous=result, merges=result.merge.pairs())
        edit_s.append(time.perf_counter() - t0)
    steps["plane_edit"] = edit_s
    return {
        "triangles": case.lumen.n_faces,
        "load_s": load_s,
        "median_s": {k: statistics.median(v) for k, v in steps.items()},
        "runs": runs,
        "parts": len(result.parts),
        "critical_edges": len(result.critical_edges),
        "checks_passed": result.checks.passed,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def occt_baseline() -> dict:
    """The same box-minus-lumen cut in OpenCASCADE and in manifold3d, on a 20k-triangle lumen."""
    import manifold3d as m3d
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakePolygon, BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakeSolid, BRepBuilderAPI_Sewing
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox
    from OCP.BRepGProp import BRepGProp
    from OCP.gp import gp_Pnt
    from OCP.GProp import GProp_GProps
    from OCP.TopoDS import TopoDS

    from moldtools.core.geometry.mesh import TriMesh
    from moldtools.core.sample import SampleParams, make_sample

    lumen = make_sample(SampleParams(target_triangles=20_000)).lumen
    lo, hi = lumen.bbox()
    lo, hi = lo - 5.0, hi + 5.0

    # a fresh mesh (no cached solid): the conversion counts, as OCCT's sewing is timed apart;
    # manifold3d booleans are lazy, so the volume is asked inside the timing
    t0 = time.perf_counter()
    box = m3d.Manifold.cube(tuple(hi - lo)).translate(tuple(lo))
    cut_m = box - TriMesh(lumen.vertices.copy(), lumen.faces.copy()).to_manifold()
    manifold_volume = cut_m.volume()
    manifold_s = time.perf_counter() - t0

    t0 = time.perf_counter()
    sewing = BRepBuilderAPI_Sewing(1e-6)
    pts = [gp_Pnt(*map(float, v)) for v in lumen.vertices]
    for a, b, c in lumen.faces:
        poly = BRepBuilderAPI_MakePolygon(pts[a], pts[b], pts[c], True)
        sewing.Add(BRepBuilderAPI_MakeFace(poly.Wire(), True).Face())
    sewing.Perform()
    shell = TopoDS.Shell_s(sewing.SewedShape())
    solid = BRepBuilderAPI_MakeSolid(shell).Solid()
    sew_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    occ_box = BRepPrimAPI_MakeBox(gp_Pnt(*map(float, lo)), gp_Pnt(*map(float, hi))).Shape()
    cut = BRepAlgoAPI_Cut(occ_box, solid)
    cut.Build()
    occt_s = time.perf_counter() - t0
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(cut.Shape(), props)
    return {"lumen_triangles": lumen.n_faces, "occt_sew_s": sew_s, "occt_cut_s": occt_s,
            "manifold_cut_s": manifold_s, "occt_volume_mm3": props.Mass(), "manifold_volume_mm3": manifold_volume}


def _table(baseline: dict, sizes: list[dict]) -> str:
    base = baseline["occt_cut_s"]
    lines = [
        "# Benchmark: moldtools design on the built-in sample",
        "",
        f"Baseline (same process family, this machine): box minus a {baseline['lumen_triangles']}-triangle lumen "
        f"in OpenCASCADE: sewing {baseline['occt_sew_s']:.2f} s + cut {base:.2f} s; the same cut in manifold3d "
        f"{baseline['manifold_cut_s'] * 1000:.1f} ms (x{base / max(baseline['manifold_cut_s'], 1e-9):.0f} faster).",
        "",
        "| step | " + " | ".join(f"{s['triangles']:,} tri (s)" for s in sizes) + " |",
        "|---|" + "---|" * len(sizes),
    ]
    steps = list(sizes[-1]["median_s"].keys())
    for step in steps:
        lines.append(f"| {step} | " + " | ".join(f"{s['median_s'].get(step, float('nan')):.3f}" for s in sizes) + " |")
    lines.append("| total / OCCT cut | " + " | ".join(f"{s['median_s']['total'] / base:.3f}" for s in sizes) + " |")
    lines.append("| load (import, s) | " + " | ".join(f"{s['load_s']:.2f}" for s in sizes) + " |")
    lines.append("| peak RSS (MB) | " + " | ".join(f"{s['peak_rss_mb']:.0f}" for s in sizes) + " |")
    lines.append("| parts / critical edges | " + " | ".join(f"{s['parts']} / {s['critical_edges']}" for s in sizes) + " |")
    lines.append("")
    lines.append(f"Medians of {sizes[0]['runs']} runs per size. plane_edit: the last applied cutting plane moved "
                 "0.5 mm and the design re-run from the previous result (`run_design(case, planes=, previous=, merges=)`).")
    by = {s["triangles"] // 1000: s for s in sizes}
    lines += ["", "Targets (issue 8) and these figures:", ""]
    for label, size, key, target in (("200k in process", 200, "total", 2.0), ("1M in process", 1003, "total", 10.0),
                                     ("plane edit, 50k sample", 50, "plane_edit", 0.5),
                                     ("plane edit, 200k sample", 200, "plane_edit", 0.5)):
        if size in by:
            got = by[size]["median_s"][key]
            lines.append(f"- {label}: {got:.2f} s against <= {target:g} s ({'met' if got <= target else 'missed'})")
    if 1003 in by:
        rss = by[1003]["peak_rss_mb"] / 1024
        lines.append(f"- 1M peak memory: {rss:.2f} GB against <= 2 GB ({'met' if rss <= 2 else 'missed'})")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="50000,200000,1000000")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        print(json.dumps(run_size(args.child, args.runs)))
        return 0
    baseline = occt_baseline()
    print(f"baseline: OCCT cut {baseline['occt_cut_s']:.2f} s, manifold {baseline['manifold_cut_s']:.4f} s", flush=True)
    sizes = []
    for n in (int(s) for s in args.sizes.split(",")):
        out = subprocess.run([sys.executable, __file__, "--child", str(n), "--runs", str(args.runs)],
                             capture_output=True, text=True)
        if out.returncode != 0:
            print(out.stderr, file=sys.stderr)
            return out.returncode
        sizes.append(json.loads(out.stdout.strip().splitlines()[-1]))
        print(f"{n}: total {sizes[-1]['median_s']['total']:.3f} s", flush=True)
    (HERE / "results.json").write_text(json.dumps({"baseline": baseline, "sizes": sizes}, indent=1))
    old = (HERE / "RESULTS.md").read_text() if (HERE / "RESULTS.md").is_file() else ""
    batch = old[old.index(BATCH_HEADING):] if BATCH_HEADING in old else ""  # bench_batch.py's section stays
    (HERE / "RESULTS.md").write_text(_table(baseline, sizes) + ("\n" + batch if batch else ""))
    print(_table(baseline, sizes))
    return 0


if __name__ == "__main__":
    sys.exit(main())
