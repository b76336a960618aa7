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
