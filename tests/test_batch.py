"""`moldtools batch`: several airways from a CSV, one process each; a bad case does not stop
the others; a bad case list is refused before anything runs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from moldtools.core.io.mesh_io import read_mesh, write_stl
from moldtools.core.geometry.mesh import TriMesh
from moldtools.core.sample import SampleParams, write_sample

REPO = Path(__file__).resolve().parents[1]


def _batch(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "moldtools.cli", "batch", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=1200)


@pytest.mark.slow
def test_a_batch_designs_every_case_and_a_broken_one_fails_alone(tmp_path):
    good = write_sample(tmp_path / "good", SampleParams(seed=0, target_triangles=50_000))
    lumen = read_mesh(good["lumen.stl"])
    (tmp_path / "open").mkdir()
    write_stl(tmp_path / "open" / "lumen.stl", TriMesh(lumen.vertices, lumen.faces[10:]))  # a hole
    (tmp_path / "cases.csv").write_text("name,lumen,centerline\n"
                                        "child_a,good/lumen.stl,good/centerline.csv\n"
                                        "child_b,open/lumen.stl,good/centerline.csv\n")
    out = tmp_path / "out"
    # the design options are handed on to each case: without the assembly's cuts, child_a's mold
    # (50k triangles: a part locked by its neighbours, a failed assembly check) counts as done
    # with --allow-failed-checks
    proc = _batch(tmp_path / "cases.csv", "-o", out, "--workers", "2", "--no-picture", "--allow-failed-checks",
                  "--max-unlock-cuts", "0")
    assert proc.returncode == 3, proc.stderr  # one case failed
    summary = json.loads((out / "batch.json").read_text())
    status = {c["name"]: c for c in summary["cases"]}
    assert status["child_a"]["status"] == 0 and status["child_b"]["status"] == 2
    assert "lumen.stl" in status["child_b"]["errors"][0] and not (out / "child_b").exists()
    report = json.loads((out / "child_a" / "report.json").read_text())
    assert status["child_a"]["parts"] == len(report["parts"]) >= 2
    checks = report["checks"]
    assert not checks["passed"] and checks["failures"] and all(f.startswith("assembly: part ") for f in checks["failures"])
    for part in report["parts"]:
        assert read_mesh(out / "child_a" / part["file"]).is_watertight()
    assert "2/2 cases, 1 failed" in proc.stderr and "error: case child_b exit 2" in proc.stderr


@pytest.mark.parametrize("csv, problem", [("lumen,centerline\na.stl,b.csv\n", "header line"),
                                          ("name,lumen,centerline\nx,missing.stl,missing.csv\n", "does not exist"),
                                          ("name,lumen,centerline\n../up,a,b\n", "folder name")])
def test_a_bad_case_list_is_refused_before_anything_runs(tmp_path, csv, problem):
    (tmp_path / "cases.csv").write_text(csv)
    proc = _batch(tmp_path / "cases.csv", "-o", tmp_path / "out")
    assert proc.returncode == 2 and proc.stderr.count("error:") == 1 and problem in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "out").exists()
