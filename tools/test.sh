#!/usr/bin/env bash
# Run every test: core tests, FreeCAD App tests (freecadcmd) and GUI tests (FreeCAD under Xvfb).
set -euo pipefail
cd "$(dirname "$0")/.."
export QTWEBENGINE_DISABLE_SANDBOX=1
exec .venv/bin/python -m pytest -q -rs "$@"
