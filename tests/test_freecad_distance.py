"""The compiled, multi-threaded distance queries inside real freecadcmd give the answers they give here."""

from __future__ import annotations

import numpy as np
import pytest

from fc.app_distance import queries
from fc.freecad_process import run_freecad

pytestmark = pytest.mark.freecad


@pytest.fixture(scope="module")
def in_freecad(tmp_path_factory) -> dict:
    return run_freecad("app_distance.py", {}, tmp_path_factory.mktemp("fc-distance")).result


def test_threading_layer_runs_in_freecadcmd(in_freecad):
    assert in_freecad["threading_layer"] in ("tbb", "omp", "workqueue")
    assert in_freecad["threads"] >= 1


def test_answers_equal_serial_and_pytest_side(in_freecad):
    here = queries(1)
    for kind in ("query", "segments", "entries"):
        fc_serial, fc_parallel = np.array(in_freecad["serial"][kind]), np.array(in_freecad["parallel"][kind])
        assert np.array_equal(fc_serial, fc_parallel) and np.array_equal(fc_serial, np.array(here[kind]))
    assert np.isfinite(here["query"]).all() and np.isinf(here["entries"]).any() and np.isfinite(here["entries"]).any()
