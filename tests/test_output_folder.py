"""Output folders hold exactly one run's files, are replaced all-or-nothing, are checked
before any work, and Ctrl-C leaves them as they were."""

from __future__ import annotations

import signal
import subprocess
import sys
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
    return write_sample(tmp_path_factory.mktemp("sample"), SampleParams(seed=0, target_triangles=50_000))


def test_design_refuses_an_unwritable_output_before_the_work(sample, tmp_path):
    (tmp_path / "a_file").write_text("")
    proc = _cli("design", sample["lumen.stl"], sample["centerline.csv"], "-o", tmp_path / "a_file" / "mold")
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 2
    assert err.count("error:") == 1 and "cannot be created or written" in err and "fix:" in err
    assert "Traceback" not in err and "mold:" not in out  # refused before the design ran


def test_ctrl_c_writes_nothing_and_exits_130(sample, tmp_path):
    out_dir = tmp_path / "mold"
    proc = _cli("design", sample["lumen.stl"], sample["centerline.csv"], "-o", out_dir)
    time.sleep(4.0)  # inside the design (which takes > 10 s), past the interpreter's start
    assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "interrupted, nothing written"
    assert "Traceback" not in err
    assert not out_dir.exists() and [p.name for p in tmp_path.iterdir()] == []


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
