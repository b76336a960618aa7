"""A fault of ours inside a step, in real freecadcmd (tests/fc/app_fault.py): the user sees
one message naming it and where its details are, never a traceback."""

from __future__ import annotations

import pytest

from fc.freecad_process import run_freecad

pytestmark = pytest.mark.freecad


@pytest.fixture(scope="module")
def fault(tmp_path_factory):
    from moldtools.core.sample import SampleParams, write_sample

    files = write_sample(tmp_path_factory.mktemp("sample"), SampleParams(target_triangles=20_000))
    return run_freecad("app_fault.py", {"lumen": str(files["lumen.stl"]), "centerline": str(files["centerline.csv"])},
                       tmp_path_factory.mktemp("fc-fault"))


def test_a_fault_is_one_message_and_its_traceback_is_in_the_log(fault):
    r = fault.result
    assert r["tree"].startswith("internal error (RuntimeError: injected fault)")
    assert "MoldTools-errors.log" in r["tree"] and "please report" in r["tree"]
    assert r["frame"].startswith("waiting for") and r["stamp"] == ""
    assert "Traceback (most recent call last)" in r["log"] and "injected fault" in r["log"]
    assert "Traceback" not in fault.log, fault.log[-3000:]


def test_the_step_runs_again_once_the_fault_is_gone(fault):
    again = fault.result["again"]
    assert again["tree"] == "" and again["frame"] == "" and again["stamped"]
