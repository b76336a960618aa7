#!/usr/bin/env bash
# Run every test: core tests, FreeCAD App tests (freecadcmd) and GUI tests (FreeCAD under Xvfb).
set -euo pipefail
cd "$(dirname "$0")/.."
export QTWEBENGINE_DISABLE_SANDBOX=1
# two workers (the CI machines have 2 cores); a file's tests stay on one worker, so its module
# fixtures (a design, a FreeCAD session) are built once; files that share one design form one
# group (tests/conftest.py)
exec .venv/bin/python -m pytest -q -rs -n 2 --dist loadgroup "$@"
