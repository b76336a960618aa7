#!/usr/bin/env bash
# Drift check: a throwaway venv with the NEWEST versions pyproject.toml's ranges allow (not
# the lock), then the fast tests. Run it before regenerating the lock (tools/lock.sh), and
# every month or so, so a release that breaks us is seen before a user's set-up meets it.
# Not part of CI. Prints the versions it got; exits with pytest's status.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
/usr/bin/python3 -m venv "$tmp/venv"
pip=("$tmp/venv/bin/python" -m pip --disable-pip-version-check -q)
"${pip[@]}" install --upgrade pip
"${pip[@]}" install --no-cache-dir --upgrade-strategy eager ".[test]"
"$tmp/venv/bin/python" -m pip list --format=freeze | grep -iE "^(numpy|scipy|manifold3d|numba|cadquery|cadquery-ocp|vtk|scikit-image|triangle)=="
# the tests import the checkout (tests/ and moldtools/ from here), with the new packages
cd "$here"
exec "$tmp/venv/bin/python" -m pytest -q -rs -n 2 --dist loadfile -m "not slow and not freecad and not gui" -p no:cacheprovider
