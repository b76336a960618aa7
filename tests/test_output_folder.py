"""Output folders hold exactly one run's files, are replaced all-or-nothing, are checked
before any work, and Ctrl-C leaves them as they were."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from moldtools.core.errors import InputError
from moldtools.core.io.staging import MARKER, prepare_output, staged_output
from moldtools.core.sample import SampleParams, write_sample

REPO = Path(__file__).resolve().parents[1]


def _write(folder: Path, names: list[str]) -> None:
    with staged_output(folder) as tmp:
        for n in names:
            (tmp / n).write_text(n)


def test_a_second_run_replaces_the_whole_folder(tmp_path):
    out = tmp_path / "mold"
    _write(out, ["part_A1.stl", "part_A2.stl", "part_B9.stl", "report.json"])
    _write(out, ["part_A1.stl", "report.json"])
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "part_A1.stl", "report.json"])
    assert [p.name for p in tmp_path.iterdir()] == ["mold"]  # no temp folders left beside it


def test_a_failed_run_leaves_the_previous_one(tmp_path):
    out = tmp_path / "mold"
    _write(out, ["part_A1.stl", "report.json"])
    with pytest.raises(RuntimeError):
        with staged_output(out) as tmp:
            (tmp / "part_A1.stl").write_text("half written")
            raise RuntimeError("design failed")
    assert (out / "part_A1.stl").read_text() == "part_A1.stl"
    assert [p.name for p in tmp_path.iterdir()] == ["mold"]


def test_a_folder_of_other_files_is_never_replaced(tmp_path):
    (tmp_path / "thesis.docx").write_text("years of work")
    with pytest.raises(InputError, match="did not write"):
        _write(tmp_path, ["report.json"])
    assert (tmp_path / "thesis.docx").read_text() == "years of work"
    # a folder of an earlier run, from before the marker existed, is MoldTools' own
    old = tmp_path / "old"
    old.mkdir()
    (old / "part_A1.stl").write_text("x")
    (old / "report.json").write_text("{}")
    assert prepare_output(old) == old.resolve()


def test_unwritable_places_are_refused(tmp_path):
    (tmp_path / "a_file").write_text("")
    with pytest.raises(InputError, match="is a file"):
        prepare_output(tmp_path / "a_file")
    with pytest.raises(InputError, match="cannot be created or written"):
        prepare_output(tmp_path / "a_file" / "mold")
    with pytest.raises(InputError, match="cannot be created or written"):
        prepare_output("/proc/moldtools-out")


def _cli(*args, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "moldtools.cli", *map(str, args)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    return write_sample(tmp_path_factory.mktemp("sample"), SampleParams(seed=0, target_triangles=30_000))


@pytest.fixture(scope="module")
def pulls_run(sample):
    """The sample's steps up to the pulls, uncancelled: (case, params, results, seconds by step)."""
    from moldtools.core.case import load_case
    from moldtools.core.design_params import DesignParams
    from moldtools.core.pipeline import run_steps

    case, params = load_case(sample["lumen.stl"], sample["centerline.csv"]), DesignParams()
    results, timings = run_steps(case, params, until="pulls")
    assert timings["pulls"] > 10 * max(timings[s] for s in ("tree", "frame", "body", "cutting_mesh", "parts"))
    return case, params, results, timings


def test_design_refuses_an_unwritable_output_before_the_work(sample, tmp_path):
    (tmp_path / "a_file").write_text("")
    proc = _cli("design", sample["lumen.stl"], sample["centerline.csv"], "-o", tmp_path / "a_file" / "mold")
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 2
    assert err.count("error:") == 1 and "cannot be created or written" in err and "fix:" in err
    assert "Traceback" not in err and "mold:" not in out  # refused before the design ran


# `moldtools design` with each step's start and end announced on stderr (the test's spy)
_ANNOUNCED_CLI = ("import sys\n"
                  "from dataclasses import replace\n"
                  "from moldtools.core import pipeline\n"
                  "def announced(step):\n"
                  "    def run(*args):\n"
                  "        print(f'step {step.name} starts', file=sys.stderr, flush=True)\n"
                  "        out = step.run(*args)\n"
                  "        print(f'step {step.name} ends', file=sys.stderr, flush=True)\n"
                  "        return out\n"
                  "    return replace(step, run=run)\n"
                  "pipeline.STEPS = tuple(announced(s) for s in pipeline.STEPS)\n"
                  "from moldtools.cli import main\n"
                  "sys.exit(main(sys.argv[1:]))\n")


def test_ctrl_c_during_a_long_step_stops_it_writes_nothing_and_exits_130(sample, pulls_run, tmp_path):
    """Ctrl-C a quarter into the pulls step: the design stops within it, long before the step
    would end (its uncancelled length in this process is the yardstick), exit 130, no folder."""
    step_s = pulls_run[3]["pulls"]
    out_dir = tmp_path / "mold"
    proc = subprocess.Popen([sys.executable, "-c", _ANNOUNCED_CLI, "design", sample["lumen.stl"],
                             sample["centerline.csv"], "-o", out_dir], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    seen = []
    while not seen or seen[-1] != "step pulls starts":
        line = proc.stderr.readline()
        assert line, (seen, proc.communicate(timeout=60))  # the design ended before its pulls step
        seen.append(line.strip())
    time.sleep(0.25 * step_s)
    assert proc.poll() is None
    sent = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    stopped_s = time.perf_counter() - sent
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "interrupted, nothing written"
    assert "Traceback" not in err and "step pulls ends" not in err, err
    assert stopped_s < 0.25 * step_s, (stopped_s, step_s)
    assert not out_dir.exists() and [p.name for p in tmp_path.iterdir()] == []


def test_cancel_stops_the_running_step_at_a_checkpoint(pulls_run):
    """The workbench's case: the steps run in a worker thread and the main thread asks to cancel
    (a threading.Event) a quarter into the pulls step; the step stops at its next checkpoint,
    well before its uncancelled length, and the check is gone once the run has stopped."""
    from moldtools.core.cancel import checkpoint
    from moldtools.core.pipeline import run_steps

    case, params, results, timings = pulls_run
    step_s = timings["pulls"]
    previous = {k: v for k, v in results.items() if k != "pulls"}  # the steps before are reused
    stop = threading.Event()
    out: dict = {}

    def run() -> None:
        try:
            out["results"] = run_steps(case, params, previous=previous, until="pulls", cancelled=stop.is_set)
        except KeyboardInterrupt as exc:
            out["error"] = exc
        out["ended"] = time.perf_counter()

    worker = threading.Thread(target=run)
    started = time.perf_counter()
    worker.start()
    time.sleep(0.25 * step_s)
    asked = time.perf_counter()
    stop.set()
    worker.join(timeout=3 * step_s)
    assert not worker.is_alive()
    assert "results" not in out and str(out["error"]) == "cancelled during the pulls step"
    assert out["ended"] - asked < 0.25 * step_s, (out["ended"] - asked, step_s)
    assert out["ended"] - started < 0.5 * step_s
    checkpoint()  # `stop` is still set, but no run watches it any more


def test_ctrl_c_inside_compiled_code_counts_as_an_interrupt():
    """numba and manifold3d hand a Ctrl-C back as a SystemError caused by it."""
    from moldtools.cli import _interrupted

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("CPUDispatcher(...) returned a result with an exception set") from exc
    except SystemError as wrapped:
        assert _interrupted(wrapped)
    assert not _interrupted(SystemError("a real bug"))


def test_a_cancelled_design_stops_before_its_next_step(sample):
    """The flag a swallowed Ctrl-C leaves (moldtools.commands.interrupt) stops the steps."""
    from moldtools.core.case import load_case
    from moldtools.core.design_params import DesignParams
    from moldtools.core.pipeline import run_steps

    case = load_case(sample["lumen.stl"], sample["centerline.csv"])
    asked = []

    def cancelled() -> bool:
        asked.append(len(asked))
        return len(asked) > 2  # after the tree and frame steps

    with pytest.raises(KeyboardInterrupt, match="before the tbt step"):
        run_steps(case, DesignParams(), cancelled=cancelled)
    assert len(asked) == 3


def test_a_ctrl_c_a_finalizer_swallows_is_kept_and_quiet():
    """Where Ctrl-C lands in a finalizer, Python drops it: the flag keeps it, with no traceback."""
    code = ("import gc, signal, sys\n"
            "from moldtools.commands import interrupt\n"
            "interrupt.install()\n"
            "class Freed:\n"
            "    def __del__(self):\n"
            "        signal.raise_signal(signal.SIGINT)\n"
            "Freed(); gc.collect()\n"
            "print('requested', interrupt.requested())\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == "requested True"
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr, proc.stderr
