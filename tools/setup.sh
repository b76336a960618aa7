#!/usr/bin/env bash
# Set up MoldTools on a fresh Debian 12 (FreeCAD 0.20) or Debian 13 (FreeCAD 1.0) machine as
# root: Debian's freecad and xvfb, a .venv made from the system python that FreeCAD runs
# (with --system-site-packages, so it also sees FreeCAD's PySide), the pip packages in it, and
# the workbench linked into FreeCAD's user Mod folder. Safe to run again.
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

# FreeCAD embeds /usr/bin/python3; the venv must be made from that same interpreter.
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import sys; sys.exit(sys.version_info[:2] != $(/usr/bin/python3 -c 'import sys; print(tuple(sys.version_info[:2]))'))"; then
    rm -rf .venv
    /usr/bin/python3 -m venv --system-site-packages .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip >/dev/null
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".[test]"

# Link the workbench where FreeCAD (0.20 and 1.0) scans user workbenches.
mod_dir="${FREECAD_USER_DATA:-$HOME/.local/share/FreeCAD}/Mod"
mkdir -p "$mod_dir"
ln -sfn "$here" "$mod_dir/MoldTools"
echo "setup: MoldTools ready (venv $here/.venv, workbench linked at $mod_dir/MoldTools)"
