"""Shared test paths. `shared/` (the paper, sample data) lies beside the checkout, in CI too."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
LIDC = SHARED / "data" / "lidc0066"


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not SHARED.is_dir():
        pytest.fail(f"shared data folder missing: {SHARED} (CI lays it beside the checkout)")
    return SHARED
