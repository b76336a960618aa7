#!/usr/bin/env bash
# Regenerate requirements.lock: every pip package tools/setup.sh installs, transitive ones
# included, exact versions with hashes, one set for Python 3.11 (Debian 12) and 3.13 (Debian 13).
# Run it after changing a range in pyproject.toml, then run the tests and commit both files.
#   bash tools/lock.sh            (uses uv; installs it into a throwaway venv if missing)
set -euo pipefail
cd "$(dirname "$0")/.."
uv=$(command -v uv || true)
if [ -z "$uv" ]; then
    tmp=$(mktemp -d)
    trap 'rm -rf "$tmp"' EXIT
    python3 -m venv "$tmp/venv"
    "$tmp/venv/bin/python" -m pip install -q uv
    uv="$tmp/venv/bin/uv"
fi
"$uv" pip compile pyproject.toml tools/build-requirements.in --extra test \
    --universal --python-version 3.11 \
    --constraint tools/lock-constraints.txt --generate-hashes \
    --custom-compile-command "bash tools/lock.sh" \
    -o requirements.lock
echo "lock: $(grep -c '^[a-z]' requirements.lock) packages in requirements.lock"
