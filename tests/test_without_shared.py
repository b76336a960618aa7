"""A clone without ../shared: tests that read its data are skipped with one reason naming the
folder, the others run (checked on one module that has both kinds); under CI they fail."""

from __future__ import annotations

import os
import subprocess
import sys

from conftest import REPO


def _pytest(tmp_path, ci: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MOLDTOOLS_SHARED=str(tmp_path / "no-shared"), CI=ci)
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", "-p", "no:xdist",
                           "tests/test_frame.py"], cwd=REPO, env=env, capture_output=True, text=True, timeout=300)


def test_missing_shared_data_skips_only_the_tests_that_read_it(tmp_path):
    proc = _pytest(tmp_path, ci="")
    assert proc.returncode == 0, proc.stdout[-3000:]
    assert f"needs the shared data folder {tmp_path / 'no-shared' / 'data'}, which is missing" in proc.stdout
    last = proc.stdout.strip().splitlines()[-1]
    assert " passed" in last and "1 skipped" in last and "failed" not in last, last


def test_missing_shared_data_fails_under_ci(tmp_path):
    proc = _pytest(tmp_path, ci="true")
    assert proc.returncode == 1 and "1 error" in proc.stdout.strip().splitlines()[-1], proc.stdout[-3000:]
