"""`report.html`: the design for the bench, one page that opens from the output folder.

It is made from `report.json`'s content only (so it says exactly what the report says) and
links the folder's pictures and files by relative names, so the folder can be moved or
zipped whole. Sections: the pictures (assembled, exploded, critical edges and cutting
planes), the parts table (volume, pull, triangles, box, printer fit, thinnest place, removal order), the
materials, the assembly order, the trapped air before and after the vents, the checks and the warnings, and the files.
"""

from __future__ import annotations

import html
from pathlib import Path

from moldtools.core.geometry.exploded import PLANE_COLOURS


def write_report_html(path: Path, report: dict, pictures: dict[str, str], files: dict[str, str]) -> None:
    """Write the page. `pictures`: caption -> PNG file name in the same folder; `files`:
    what was written (key -> file name), listed as links."""
    path.write_text(report_html(report, pictures, files), encoding="utf-8")


def report_html(report: dict, pictures: dict[str, str], files: dict[str, str]) -> str:
    """The page as text (see the module docstring)."""
    checks = report["checks"]
    status = "all checks passed" if checks["passed"] else f"{len(checks['failures'])} check(s) FAILED"
    parts = report["parts"]
    body = [
        f"<h1>MoldTools mold: {len(parts)} parts, {status}</h1>",
        f"<p>{len(report['critical_edges'])} critical edges, {len(report['cutting_planes'])} cutting planes, "
        f"design {report['timings_s'].get('total', 0):.1f} s. Units: mm.</p>",
        _pictures(pictures),
        "<h2>Parts</h2>", _merges(report.get("merge")), _parts_table(report),
        "<h2>Cutting planes</h2>", _planes_table(report["cutting_planes"]),
        "<h2>Materials</h2>", _materials(report["materials"]),
        "<h2>Assembly order</h2>", _assembly(report["assembly"]),
        "<h2>Trapped air</h2>", _trapped_air(report["trapped_air_mm3"]),
        "<h2>Checks</h2>", _checks(checks),
        "<h2>Warnings</h2>", _list(report["warnings"]) if report["warnings"] else "<p>None.</p>",
        "<h2>Files</h2>", _list([f'<a href="{_e(n)}">{_e(n)}</a>' for n in files.values()], escaped=True),
    ]
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>MoldTools report</title>"
            f"<style>{_CSS}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


_CSS = ("body{font-family:sans-serif;margin:1.5em;max-width:80em}table{border-collapse:collapse}"
        "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}th{background:#eee}"
        "td.l,th.l{text-align:left}figure{display:inline-block;margin:0 1em 1em 0}img{max-width:38em;"
        "border:1px solid #ccc}.bad{color:#b00;font-weight:bold}.swatch{display:inline-block;width:1em;height:1em}")


def _e(value) -> str:
    return html.escape(str(value))


def _list(items: list, escaped: bool = False) -> str:
    return "<ul>" + "".join(f"<li>{i if escaped else _e(i)}</li>" for i in items) + "</ul>"


def _pictures(pictures: dict[str, str]) -> str:
    if not pictures:
        return "<p>No pictures (written with --no-picture).</p>"
    return "".join(f'<figure><img src="{_e(f)}" alt="{_e(c)}"><figcaption>{_e(c)}</figcaption></figure>'
                   for c, f in pictures.items())


def _vec(v, nd: int = 3) -> str:
    return "none" if v is None else "(" + ", ".join(f"{x:+.{nd}f}" for x in v) + ")"


def _merges(merge: dict | None) -> str:
    if not merge or not merge["merges"]:
        return ""
    joined = ", ".join(f"{m['taken']} into {m['into']}" for m in merge["merges"])
    return f"<p>{merge['parts_before']} parts cut, {merge['parts_after']} after merging neighbours: {_e(joined)}.</p>"


def _parts_table(report: dict) -> str:
    boxes = {b["name"]: b for b in report["materials"]["solids"]}
    order = {name: k + 1 for k, name in enumerate(report["assembly"]["order"])}
    rows = []
    for p in report["parts"]:
        box = boxes[p["name"]]
        fits = "yes" if box["fits_printer"] else '<span class="bad">no</span>'
        place = order.get(p["name"], '<span class="bad">locked</span>')
        thin = p.get("thinnest")
        thin = "-" if thin is None else f'{thin["thickness_mm"]:.2f} at {_vec(thin["location_mm"], 1)}'
        rows.append(f'<tr><td class="l">{_e(p["name"])}</td><td>{p["volume_mm3"] / 1000:.2f}</td>'
                    f'<td class="l">{_vec(p["pull_direction"])}</td><td>{p["triangles"]}</td>'
                    f'<td>{" x ".join(f"{s:.1f}" for s in box["size_mm"])}</td><td>{fits}</td>'
                    f'<td class="l">{thin}</td><td>{place}</td></tr>')
    return ('<table><tr><th class="l">part</th><th>volume (cm3)</th><th class="l">pull direction</th>'
            "<th>triangles</th><th>box (mm)</th><th>fits printer</th><th class=\"l\">thinnest place (mm)</th>"
            "<th>removal order</th></tr>"
            + "".join(rows) + "</table>")


def _planes_table(planes: list[dict]) -> str:
    if not planes:
        return "<p>No cutting planes: parts A and B come off as they are.</p>"
    rows = []
    for k, p in enumerate(q for q in planes if q.get("enabled", True)):
        r, g, b = (round(255 * c) for c in PLANE_COLOURS[k % len(PLANE_COLOURS)])
        rows.append(f'<tr><td class="l"><span class="swatch" style="background:rgb({r},{g},{b})"></span> {k + 1}</td>'
                    f'<td class="l">{_e(p.get("source"))}</td><td class="l">{_e(_split(p.get("splits")))}</td>'
                    f'<td class="l">{_vec(p.get("origin"), 1)}</td><td class="l">{_vec(p.get("normal"))}</td></tr>')
    return ('<p>Colours as in the critical-edges picture; planes in the order they were applied.</p>'
            '<table><tr><th class="l">plane</th><th class="l">source</th><th class="l">splits</th>'
            '<th class="l">origin</th><th class="l">normal</th></tr>' + "".join(rows) + "</table>")


def _split(splits) -> str:
    """'B -> B1, B2' from a plane record's {"from": ..., "into": [...]}."""
    if isinstance(splits, dict):
        return f"{splits.get('from')} -> {', '.join(map(str, splits.get('into') or []))}"
    return "" if splits is None else str(splits)


def _materials(m: dict) -> str:
    s, printer = m["silicone"], m["printer"]
    fit = "every printed solid fits" if printer["all_fit"] else '<span class="bad">some solids do not fit</span>'
    return (f"<p>Silicone (Shore 40A): cast {s['volume_mm3'] / 1000:.2f} cm3, {s['mass_g']:.1f} g at "
            f"{s['density_g_cm3']} g/cm3; mix <b>{s['to_mix_g']:.1f} g</b> (+{s['mix_excess_percent']:g} %).<br>"
            f"Core ({_e(m['core']['material'])}): {m['core']['volume_mm3'] / 1000:.2f} cm3. "
            f"Mold parts: {m['mold_parts']['count']}, {m['mold_parts']['volume_mm3'] / 1000:.2f} cm3.<br>"
            f"{_e(printer['name'])} envelope {' x '.join(f'{v:g}' for v in printer['envelope_mm'])} mm "
            f"({_e(printer['check'])}): {fit}.</p>")


def _assembly(a: dict) -> str:
    out = []
    if a["order"]:
        out.append("<p>Take the parts off in this order (each along its pull), then the cast with the core:</p><ol>"
                   + "".join(f"<li>{_e(n)}</li>" for n in a["order"]) + "</ol>")
    if a["locked"]:
        out.append('<p class="bad">No removal order for: ' + ", ".join(_e(n) for n in a["locked"]) + "</p>"
                   + _list([a["why"][n] for n in a["locked"]]))
    return "".join(out) or "<p>No parts.</p>"


def _trapped_air(trapped: dict) -> str:
    rows = "".join(f'<tr><td class="l">{_e(k)}</td><td>{v:.1f}</td></tr>' for k, v in trapped.items()
                   if isinstance(v, (int, float)))
    return '<table><tr><th class="l">when</th><th>trapped air (mm3)</th></tr>' + rows + "</table>"


def _checks(checks: dict) -> str:
    if checks["passed"]:
        return "<p>All checks passed.</p>"
    return '<p class="bad">Failed:</p>' + _list(checks["failures"])
