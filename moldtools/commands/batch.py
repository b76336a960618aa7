"""`moldtools batch CASES.csv -o OUTDIR`: design the molds of many airways, one process each.

CASES.csv has a header line and one airway per line: `name,lumen,centerline` and optionally
`units`, `scale`, `root` (X;Y;Z) and `centerline_lps` (yes: `--centerline-lps`) columns; paths are relative to the CSV's folder. Each case
is designed by `moldtools design` in a process of its own (a case that fails or crashes does
not stop the others), `--workers` at a time (default: one per core, each with its share of
the cores for its compiled kernels), into OUTDIR/<name>/. A progress bar on stderr; the
summary in OUTDIR/batch.json (case, exit status, seconds, parts, checks). Exit status 0 if
every case passed, 3 if any failed its checks or its design, 2 for a bad CASES.csv, 130 if
interrupted (the cases still running are stopped and write nothing).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from moldtools.commands.design import add_design_options, params_from_args
from moldtools.core.errors import InputError
from moldtools.core.io.staging import prepare_output

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_YES_NO = {"": False, "no": False, "false": False, "0": False, "yes": True, "true": True, "1": True}


def add_parser(sub) -> None:
    p = sub.add_parser("batch", help="design the molds of many airways listed in a CSV, one process per case",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("cases", type=Path, help="CSV: name,lumen,centerline[,units,scale,root,centerline_lps]")
    p.add_argument("-o", "--output", type=Path, required=True, help="output folder (one sub-folder per case)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="cases designed at once (default: cores)")
    p.set_defaults(run=run, design_options=add_design_options(p))


def read_cases(path: Path) -> list[dict]:
    """The cases of a CASES.csv, checked: names unique and usable as folder names, files present."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"cannot read the case list ({exc})", path=path,
                         fix="give a CSV with a header line name,lumen,centerline") from exc
    if not rows or not {"name", "lumen", "centerline"} <= set(rows[0]):
        raise InputError("the case list needs a header line with name,lumen,centerline and one case per line",
                         path=path, fix="e.g. 'name,lumen,centerline' then 'patient1,p1/lumen.stl,p1/centerline.csv'")
    cases, seen = [], set()
    for line, row in enumerate(rows, start=2):
        name = (row.get("name") or "").strip()
        if not _NAME.match(name) or name in seen:
            raise InputError(f"line {line}: case name {name!r} is empty, repeated or not usable as a folder name",
                             path=path, fix="give each case its own name of letters, digits, '_', '-' or '.'")
        seen.add(name)
        case = {"name": name}
        for key in ("lumen", "centerline"):
            file = (path.parent / (row.get(key) or "").strip()).resolve()
            if not file.is_file():
                raise InputError(f"line {line}: the {key} file {file} of case {name} does not exist", path=path,
                                 fix="give paths relative to the CSV's folder, or absolute ones")
            case[key] = file
        for key in ("units", "scale", "root"):
            if (row.get(key) or "").strip():
                case[key] = row[key].strip()
        lps = (row.get("centerline_lps") or "").strip().lower()
        if lps not in _YES_NO:
            raise InputError(f"line {line}: centerline_lps {lps!r} of case {name} is not yes or no", path=path,
                             fix="give yes (the centerline is in LPS, the lumen in RAS), no, or leave it empty")
        case["centerline_lps"] = _YES_NO[lps]
        cases.append(case)
    return cases


def _design_args(args: argparse.Namespace, options: list[argparse.Action]) -> list[str]:
    """The design options given to this batch (those not at their default), as arguments of
    each case's `moldtools design`."""
    out = []
    for action in options:
        value = getattr(args, action.dest)
        if value == action.default:
            continue
        flag = action.option_strings[0]
        out += [flag] if value is True else [flag, str(value)]
    return out


class _Progress:
    """One line on stderr, redrawn as cases finish."""

    def __init__(self, total: int) -> None:
        self.total, self.done, self.failed, self.t0 = total, 0, 0, time.perf_counter()
        self.lock = threading.Lock()
        self.draw()

    def draw(self, last: str = "") -> None:
        width = 30
        filled = int(width * self.done / max(self.total, 1))
        bar = "#" * filled + "-" * (width - filled)
        sys.stderr.write(f"\r[{bar}] {self.done}/{self.total} cases, {self.failed} failed, "
                         f"{time.perf_counter() - self.t0:.0f} s {last}".ljust(100))
        sys.stderr.flush()

    def finished(self, name: str, ok: bool) -> None:
        with self.lock:
            self.done += 1
            self.failed += not ok
            self.draw(f"(last: {name} {'ok' if ok else 'FAILED'})")
            if self.done == self.total:
                sys.stderr.write("\n")


def run(args: argparse.Namespace) -> int:
    if not (isinstance(args.workers, int) and args.workers >= 1):
        raise InputError(f"--workers {args.workers} must be 1 or more", fix="give e.g. --workers 2")
    params_from_args(args)  # nonsense parameters are refused before any case starts
    cases = read_cases(args.cases)
    out = args.output.expanduser().resolve()
    for case in cases:
        prepare_output(out / case["name"])
    out.mkdir(parents=True, exist_ok=True)
    options = _design_args(args, args.design_options)
    workers = min(args.workers, len(cases))
    # each case's compiled kernels get their share of the cores, not all of them
    env = dict(os.environ, NUMBA_NUM_THREADS=str(max(1, (os.cpu_count() or 1) // workers)))
    progress = _Progress(len(cases))
    running: set[subprocess.Popen] = set()
    stop = threading.Event()

    def design(case: dict) -> dict:
        cmd = [sys.executable, "-m", "moldtools.cli", "design", str(case["lumen"]), str(case["centerline"]),
               "-o", str(out / case["name"]), *options]
        for key in ("units", "scale"):
            if key in case:
                cmd += [f"--{key}", case[key]]
        if "root" in case:
            cmd += [f"--root={case['root'].replace(';', ',')}"]
        if case["centerline_lps"]:
            cmd += ["--centerline-lps"]
        t0 = time.perf_counter()
        if stop.is_set():
            return {"name": case["name"], "status": 130, "seconds": 0.0, "errors": ["not started: interrupted"]}
        # own session: Ctrl-C reaches the batch, which stops the cases itself
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
        running.add(proc)
        stdout, stderr = proc.communicate()
        running.discard(proc)
        seconds = time.perf_counter() - t0
        errors = [line[len("error: "):] for line in stderr.splitlines() if line.startswith("error: ")]
        summary = {"name": case["name"], "status": proc.returncode, "seconds": round(seconds, 2),
                   "folder": str(out / case["name"]), "errors": errors}
        m = re.search(r"^mold: (\d+) parts, (\d+) critical edges", stdout, re.M)
        if m:
            summary.update(parts=int(m.group(1)), critical_edges=int(m.group(2)))
        progress.finished(case["name"], proc.returncode == 0)
        return summary

    t0 = time.perf_counter()
    pool = ThreadPoolExecutor(max_workers=workers)
    try:
        results = list(pool.map(design, cases))
    except KeyboardInterrupt:
        stop.set()
        for proc in list(running):
            os.killpg(proc.pid, signal.SIGINT)  # each design stops and writes nothing
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown()
    report = {"cases": results, "workers": workers, "seconds": round(time.perf_counter() - t0, 2)}
    tmp = out / ".batch.json.tmp"
    tmp.write_text(json.dumps(report, indent=1))
    os.replace(tmp, out / "batch.json")
    failed = [r for r in results if r["status"] != 0]
    print(f"batch: {len(results) - len(failed)} of {len(results)} cases passed in {report['seconds']:.1f} s "
          f"({workers} at a time); summary in {out / 'batch.json'}")
    for r in failed:
        print(f"error: case {r['name']} exit {r['status']}: {'; '.join(r['errors']) or 'see its folder'}", file=sys.stderr)
    return 0 if not failed else 3
