#!/usr/bin/env bash
# Set up MoldTools on a fresh Debian 12 (FreeCAD 0.20) or Debian 13 (FreeCAD 1.0) machine as
# root: Debian's freecad and xvfb, a .venv made from the system python that FreeCAD runs, the
# exact pip packages of requirements.lock in it, the compiled kernels warmed, and the
# workbench linked into FreeCAD's user Mod folder. Safe to run again.
#
# The venv does NOT see Debian's site-packages: pip then installs every locked package into
# it, even where Debian ships the same one (Debian 13's numpy 2.2.4 would otherwise satisfy
# a range and shadow the locked numpy). Inside FreeCAD, Init.py puts the venv's packages
# first on sys.path and FreeCAD's own (PySide, ...) stay reachable after them.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"

need=()
command -v freecadcmd >/dev/null 2>&1 || need+=(freecad)
command -v xvfb-run >/dev/null 2>&1 || need+=(xvfb xauth)
/usr/bin/python3 -c "import ensurepip, venv" >/dev/null 2>&1 || need+=(python3-venv)
if [ ${#need[@]} -gt 0 ]; then
    echo "setup: installing Debian packages: ${need[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null
fi

# FreeCAD embeds /usr/bin/python3; the venv must be made from that same interpreter, and
# without the system site-packages (a venv of an earlier set-up that had them is rebuilt).
if [ ! -x .venv/bin/python ] \
    || ! .venv/bin/python -c "import sys; sys.exit(sys.version_info[:2] != $(/usr/bin/python3 -c 'import sys; print(tuple(sys.version_info[:2]))'))" \
    || grep -qi "include-system-site-packages *= *true" .venv/pyvenv.cfg; then
    rm -rf .venv
    /usr/bin/python3 -m venv .venv
fi
pip=(.venv/bin/python -m pip --disable-pip-version-check -q)
"${pip[@]}" install --require-hashes -r requirements.lock
# the project itself, editable, with the locked setuptools (no unpinned build environment)
"${pip[@]}" install --no-deps --no-build-isolation -e .
"${pip[@]}" check >/dev/null

# numba compiles the distance kernels once (~20 s) and caches them beside the module, so a
# user's first design does not pay for it.
.venv/bin/python -m moldtools.core.geometry.distance

# Link the workbench where FreeCAD (0.20 and 1.0) scans user workbenches.
mod_dir="${FREECAD_USER_DATA:-$HOME/.local/share/FreeCAD}/Mod"
mkdir -p "$mod_dir"
ln -sfn "$here" "$mod_dir/MoldTools"
echo "setup: MoldTools ready (venv $here/.venv, workbench linked at $mod_dir/MoldTools)"
