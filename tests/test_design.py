"""`moldtools design` end to end, as a user runs it: real files in, real files out.

One design of the built-in sample (a smaller lumen than the default, same anatomy) is run
through the CLI in a subprocess and its outputs are checked as geometry: every part a
watertight solid, parts + cavity filling the body, the report consistent with the files,
and the exit status consistent with the self-checks. Bad input must give exit 2, one
`error:` line and no output folder.
"""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from moldtools.core.io.mesh_io import read_mesh
from moldtools.core.io.report_html import report_html
from moldtools.core.io.step_write import read_step, solid_volume
from moldtools.core.io.threemf import read_3mf
from moldtools.core.sample import SampleParams, write_sample

from conftest import SHARED

REPO = Path(__file__).resolve().parents[1]


def _cli(*args: str | Path, timeout: int = 1500) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "moldtools.cli", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    """The sample (seed 0, 60k-triangle lumen) designed through the CLI, with STEP files, without
    the assembly's cuts (`--max-unlock-cuts 0`: at 60k some parts then hold each other), with
    the knife edges cut off (the default)."""
    root = tmp_path_factory.mktemp("design")
    files = write_sample(root / "sample", SampleParams(seed=0, target_triangles=60_000))
    out = root / "mold"
    proc = _cli("design", files["lumen.stl"], files["centerline.csv"], "-o", out, "--step", "--max-unlock-cuts", "0")
    return proc, out, files


@pytest.mark.slow
def test_design_writes_watertight_parts_that_fill_the_body(designed):
    proc, out, _ = designed
    assert proc.returncode in (0, 3), proc.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["version"] == 1
    for key in ("params", "main_plane", "body", "cavity", "tbt_part", "parts", "critical_edges",
                "cutting_planes", "checks", "timings_s", "cast_changes"):
        assert key in report
    assert len(report["parts"]) >= 2
    total = 0.0
    for part in report["parts"]:
        mesh = read_mesh(out / part["file"])
        assert mesh.is_watertight(), part["name"]
        assert part["watertight"] is True
        assert np.isclose(mesh.volume(), part["volume_mm3"], rtol=1e-4), part["name"]
        total += mesh.volume()
    # the parts fill the main body (box minus core-plate pocket minus cavity) exactly
    assert abs(total - report["body"]["volume_mm3"]) / report["body"]["volume_mm3"] < 1e-4
    tbt = read_mesh(out / report["tbt_part"]["file"])
    assert tbt.is_watertight() and tbt.volume() > 0
    # the core: one watertight solid, the lumen (the silicone piece's hole) and the plate
    core = read_mesh(out / report["core"]["file"])
    assert report["core"]["file"] == "core.stl" and core.is_watertight()
    assert len(core.to_manifold().decompose()) == 1 and report["checks"]["core"]["passed"]
    assert np.isclose(core.volume(), report["core"]["volume_mm3"], rtol=1e-4)
    # the plate's pouring basin (a C around the loft) and its bolts, each into a part below
    basin = report["basin"]
    assert 0 < basin["inner_radius_mm"] < basin["outer_radius_mm"] and basin["area_mm2"] > 100.0
    names = {p["name"] for p in report["parts"]}
    assert len(report["bolts"]) >= 2 and all(b["parts"] and set(b["parts"]) <= names for b in report["bolts"])
    # the knife edges cut off: parts' places thinner than 1 mm away from the cast (the body lost
    # the same volume: the balance above holds)
    edges = report["knife_edges"]
    assert edges and all(e["part"] in names and e["thin_area_mm2"] > 0.0 for e in edges)
    assert sum(e["volume_mm3"] for e in edges) > 10.0 and "knife edges:" in proc.stdout + proc.stderr
    # and what was thin there mostly is not any more: the checks' thin area of the trimmed parts
    # is a fraction of theirs before (one ray per 0.25 mm square, away from the cast)
    thinnest = report["checks"]["thinnest"]
    left = sum(thinnest[e["part"]]["area_under_1_mm_mm2"] for e in edges if e["part"] in thinnest)
    assert left < 0.5 * sum(e["thin_area_mm2"] for e in edges), (left, edges)
    # the assembly report names every part once: in the removal order, or as locked
    assembly = report["assembly"]
    assert sorted(assembly["order"] + assembly["locked"]) == sorted(p["name"] for p in report["parts"])
    assert assembly["passed"] == (not assembly["locked"])
    # one 3MF for the printer: every part and the core, by name, as in their STLs
    printed = read_3mf(out / "mold.3mf")
    assert sorted(printed) == sorted([p["name"] for p in report["parts"]] + ["core"])
    for part in report["parts"]:
        assert printed[part["name"]].is_watertight()
        assert np.isclose(printed[part["name"]].volume(), part["volume_mm3"], rtol=1e-4)
    # the main plane's normal is a unit vector and the timings are all there
    assert np.isclose(np.linalg.norm(report["main_plane"]["normal"]), 1.0)
    assert report["timings_s"]["total"] > 0
    assert (out / "exploded.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_the_report_gives_casting_up_the_trapped_air_and_the_vents(designed):
    proc, out, _ = designed
    report = json.loads((out / "report.json").read_text())
    assert np.isclose(np.linalg.norm(report["casting_up"]), 1.0)
    air = report["trapped_air_mm3"]
    assert air["before"] > 0 and air["after"] == 0.0
    assert report["vents"] and f"{air['before']:.1f} mm3 before the vents" in proc.stdout
    names = {p["name"] for p in report["parts"]} | {"core"}
    for vent in report["vents"]:
        assert vent["parts"] and set(vent["parts"]) <= names
        assert np.dot(vent["direction"], report["casting_up"]) > 0.5  # it rises all the way


@pytest.mark.slow
def test_exit_status_and_messages_follow_the_checks(designed):
    proc, out, _ = designed
    report = json.loads((out / "report.json").read_text())
    # the summary says how the mold comes apart, as the report has it
    a = report["assembly"]
    assert f"assembly: {len(a['order'])} of {len(report['parts'])} parts come off, in this order: " in proc.stdout
    line = proc.stdout.split("  assembly: ")[1].splitlines()[0].replace(";", " ").split()
    assert line[line.index("order:") + 1:][:len(a["order"])] == a["order"]
    assert set(a["locked"]) <= set(line)
    checks = report["checks"]
    assert checks["walls"], "the wall check ran on every part"
    for wall in checks["walls"]:
        assert wall["min_distance_mm"] >= 2.0 - 0.05, wall
    # at 60k triangles the sample's parts cannot all be taken off (parts locked by their
    # neighbours): a mold that cannot come apart is written but never passes silently
    assert a["locked"] and not a["passed"] and not checks["passed"]
    assert set(a["held_at_mm"]) == set(a["locked"])  # where each is held, in mm
    assert checks["assembly"] == {"passed": False, "locked": a["locked"]}
    assert proc.returncode == 3
    assert "--max-unlock-cuts 24" in proc.stdout  # the option that cuts them apart is named
    assert f"locked (see the errors): {' '.join(a['locked'])}" in proc.stdout
    for name in a["locked"]:
        line = f"error: check failed: assembly: part {name} cannot be taken off: {a['why'][name].split(': ', 2)[2]}"
        assert line in proc.stderr
        assert f"warning: assembly: part {name} " not in proc.stderr  # said once, as the error
    for failure in checks["failures"]:
        assert failure in proc.stderr
        assert "(" in failure or failure.startswith("assembly: part ")  # where: a location in mm, or the part
    for part in report["parts"]:
        d = part["pull_direction"]
        if d is not None:
            assert np.isclose(np.linalg.norm(d), 1.0, atol=1e-5)
    # every part comes from the A/B split, the pocket's rim or a recorded cut (or is an island of
    # one); a rim is a part unless it was merged into its neighbour
    merged = {m["taken"] for m in report["merge"]["merges"]}
    assert {"A_rim", "B_rim"} <= {p["name"] for p in report["parts"]} | merged
    made = {"A", "B", "A_rim", "B_rim"} | {n for p in report["cutting_planes"] if p["splits"] for n in p["splits"]["into"]}
    for part in report["parts"]:
        assert part["name"].split("_island")[0] in made, part["name"]


@pytest.mark.slow
def test_step_files_read_back_as_the_stls(designed):
    _, out, _ = designed
    report = json.loads((out / "report.json").read_text())
    names = [p["name"] for p in report["parts"]]
    assert report["step"]["kind"] == "tessellated"
    for name in names + ["core"]:
        stl = out / (f"part_{name}.stl" if name != "core" else "core.stl")
        step = stl.with_suffix(".step")
        back = read_step(step)
        assert list(back) == [name]
        assert solid_volume(back[name]) == pytest.approx(read_mesh(stl).volume(), rel=1e-3), name
    assembly = read_step(out / "assembly.step")
    assert sorted(assembly) == sorted(names + ["core"])  # one named solid per part, and the core
    assert report["step"]["files"]["assembly"]["solids"] == len(names) + 1


class _Page(HTMLParser):
    """The images of report.html, the rows of its first table (the parts) and its text."""

    def __init__(self) -> None:
        super().__init__()
        self.images, self.tables, self.cells, self.text = [], [], None, ""

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.images.append(dict(attrs)["src"])
        elif tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self.cells = self.tables[-1][-1]
            self.cells.append("")

    def handle_data(self, data):
        self.text += data
        if self.cells is not None:
            self.cells[-1] += data

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self.cells = None


@pytest.mark.slow
def test_report_html_shows_the_pictures_and_one_row_per_part(designed):
    _, out, _ = designed
    report = json.loads((out / "report.json").read_text())
    page = _Page()
    page.feed((out / "report.html").read_text(encoding="utf-8"))
    assert sorted(page.images) == ["assembled.png", "cutting_planes.png", "exploded.png"]
    for image in page.images:  # relative links to pictures in the folder
        assert (out / image).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header, *rows = page.tables[0]
    assert header[0] == "part" and [r[0] for r in rows] == [p["name"] for p in report["parts"]]
    for row, part in zip(rows, report["parts"]):
        assert float(row[1]) == pytest.approx(part["volume_mm3"] / 1000, abs=0.006)
        assert int(row[3]) == part["triangles"]
    m = report["merge"]  # the part counts before and after merging, above the table
    assert m["merges"] and (f"{m['parts_before']} parts cut, {m['parts_after']} after merging neighbours: "
                            f"{m['merges'][0]['taken']} into {m['merges'][0]['into']}") in page.text


@pytest.mark.slow
def test_report_html_reads_the_assembly_order_and_the_trapped_air(designed):
    _, out, _ = designed
    report = json.loads((out / "report.json").read_text())
    page = _Page()
    page.feed(report_html(report, {}, {"report": "report.json"}))
    assert page.images == []  # no pictures asked for, none linked
    rows = page.tables[0][1:]
    order = report["assembly"]["order"]
    for row in rows:  # the removal-order column: the place in the order, or locked
        assert row[-1] == (str(order.index(row[0]) + 1) if row[0] in order else "locked")
    # the trapped air as the report has it, before and after the vents
    trapped = [t for t in page.tables if t[0] == ["when", "trapped air (mm3)"]]
    air = report["trapped_air_mm3"]
    assert trapped and trapped[0][1:] == [["before", f"{air['before']:.1f}"], ["after", f"{air['after']:.1f}"]]
    # every locked part with the reason it cannot come off
    html = report_html(report, {}, {})
    assert all(report["assembly"]["why"][n] in html for n in report["assembly"]["locked"])


@pytest.mark.slow
def test_materials_follow_the_cast_and_the_parts(designed):
    _, out, _ = designed
    report = json.loads((out / "report.json").read_text())
    m = report["materials"]
    cast = read_mesh(out / "tbt_part.stl").volume()
    assert m["silicone"]["volume_mm3"] == pytest.approx(cast, rel=1e-5)
    assert m["silicone"]["mass_g"] == pytest.approx(cast / 1000 * 1.08, rel=1e-4)
    assert m["silicone"]["to_mix_g"] == pytest.approx(cast / 1000 * 1.08 * 1.2, rel=1e-4)
    assert m["core"]["volume_mm3"] == pytest.approx(read_mesh(out / "core.stl").volume(), rel=1e-5)
    boxes = {b["name"]: b for b in m["solids"]}
    assert sorted(boxes) == sorted([p["name"] for p in report["parts"]] + ["core"])
    for part in report["parts"]:
        lo, hi = read_mesh(out / part["file"]).bbox()
        assert np.allclose(boxes[part["name"]]["bbox_min_mm"], lo, atol=1e-3)
        assert np.allclose(boxes[part["name"]]["bbox_max_mm"], hi, atol=1e-3)
        assert boxes[part["name"]]["fits_printer"]  # a child's mold is far smaller than the Fortus


@pytest.mark.shared_data
def test_open_centimetre_lumen_is_refused_and_nothing_written(tmp_path):
    src = SHARED / "data" / "bad" / "trachea_patch_open_cm.stl.gz"
    lumen = tmp_path / "trachea.stl"
    lumen.write_bytes(gzip.decompress(src.read_bytes()))
    csv = tmp_path / "c.csv"
    csv.write_text("x,y,z\n0,0,0\n0,0,10\n")
    out = tmp_path / "out"
    proc = _cli("design", lumen, csv, "-o", out)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "trachea.stl" in lines[0]
    assert "Traceback" not in proc.stderr
    assert not out.exists()


@pytest.mark.parametrize("option", [["--wall-mm", "-1"], ["--grid-mm", "0"], ["--theta-min-deg", "200"],
                                    ["--squeezed-wall-mm", "3"], ["--squeezed-wall-mm", "0"], ["--scale", "0"],
                                    ["--scale", "nan"], ["--disk-thickness-mm", "0"], ["--margin-mm", "nan"],
                                    ["--simplify-mm", "-1"], ["--loft-mm", "inf"], ["--plate-inset-mm", "-2"],
                                    ["--vent-diameter-mm", "0"], ["--fill-voxel-mm", "-0.5"],
                                    ["--silicone-density-g-cm3", "0"], ["--mix-excess-percent", "-10"]])
def test_nonsense_parameters_are_refused(tmp_path, option):
    out = tmp_path / "out"
    proc = _cli("design", SHARED / "data" / "lidc0066" / "LIDC0066_airway_gen0-4_mm.stl",
                SHARED / "data" / "lidc0066" / "LIDC0066_centerline_mm.csv", "-o", out, *option)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("error: ") and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.slow
def test_the_assembly_cuts_free_the_parts_that_hold_each_other(designed, tmp_path):
    """The same 60k sample as the CLI designs it by default (`--max-unlock-cuts 24`): locked parts
    are cut where they are held (plane records of source "assembly") until every part comes off;
    every check passes."""
    _, first, files = designed
    locked = json.loads((first / "report.json").read_text())["assembly"]["locked"]
    out = tmp_path / "mold"
    proc = _cli("design", files["lumen.stl"], files["centerline.csv"], "-o", out, "--no-picture")
    report = json.loads((out / "report.json").read_text())
    a, checks = report["assembly"], report["checks"]
    cuts = [p for p in report["cutting_planes"] if p["source"] == "assembly"]
    assert locked and 1 <= len(cuts) <= 24 and {c["splits"]["from"] for c in cuts} & set(locked)
    assert a["passed"] and a["locked"] == [] and sorted(a["order"]) == sorted(p["name"] for p in report["parts"])
    assert checks["passed"] and proc.returncode == 0, checks["failures"]
    assert "--max-unlock-cuts 24" not in proc.stdout
    # fewer, sturdier parts: neighbours whose union comes off were merged, each union a part
    # that comes off in the order (checked above with every other part)
    m = report["merge"]
    assert m["parts_after"] == len(report["parts"]) < m["parts_before"] == m["parts_after"] + len(m["merges"])
    names = {p["name"] for p in report["parts"]}
    assert {x["into"] for x in m["merges"]} & names and not {x["taken"] for x in m["merges"]} & names
    assert f"merged: {m['parts_before']} parts to {m['parts_after']} (" in proc.stdout
