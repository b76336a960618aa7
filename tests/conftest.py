"""Shared test paths. `shared/` (the paper, sample data) lies beside the checkout, in CI too.

A newcomer who cloned only this repository has no `../shared`: tests marked `shared_data`
are then skipped with one reason naming the folder, and everything else runs. In CI
(CI=true) a missing folder fails those tests instead, so a broken layout cannot hide them.
MOLDTOOLS_SHARED points at another copy of the folder.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("MOLDTOOLS_SHARED", REPO.parent / "shared"))
DATA = SHARED / "data"
LIDC = DATA / "lidc0066"


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    if item.get_closest_marker("shared_data") is None or DATA.is_dir():
        return
    reason = f"needs the shared data folder {DATA}, which is missing (it lies beside the checkout: ../shared/data)"
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(reason)
    pytest.skip(reason)


# Test files that read the same design (the sample, seed 0, 50k triangles, default
# parameters): they run on one worker (`--dist loadgroup`, tools/test.sh), which designs it
# once for all of them (it took 67-89 s in each of the three). Every other file is a
# group of its own, as `--dist loadfile` had it, so its module fixtures are built once.
SAMPLE_50K_GROUP = "sample_50k_design"
SAMPLE_50K_FILES = {"test_checks_sample.py", "test_pins.py", "test_plane_records.py"}


# the files that take longest (4-9 minutes of one worker each, measured), started first so
# that the two workers end together (longest first; the rest keep their order)
SLOWEST_FILES = ("test_freecad_workbench.py", "test_freecad_project.py", "test_scanner_inputs.py",
                 "test_design_cases.py", "test_design.py")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    rank = {name: i for i, name in enumerate(SLOWEST_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: a file's tests keep their order
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            group = SAMPLE_50K_GROUP if item.path.name in SAMPLE_50K_FILES else item.path.name
            item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture(scope="session")
def sample_50k_design(tmp_path_factory):
    """(case, DesignResult) of the sample (seed 0, 50k triangles) with the default parameters.
    Tests must not change it: they share it."""
    from moldtools.core.case import load_case
    from moldtools.core.design import run_design
    from moldtools.core.sample import SampleParams, write_sample

    files = write_sample(tmp_path_factory.mktemp("sample_50k"), SampleParams(seed=0, target_triangles=50_000))
    case = load_case(files["lumen.stl"], files["centerline.csv"])
    return case, run_design(case)
