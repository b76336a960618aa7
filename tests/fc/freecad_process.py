"""Pytest side: run a script of tests/fc in real FreeCAD, isolated from the user's set-up.

FREECAD_USER_DATA, FREECAD_USER_HOME and XDG_CONFIG_HOME point into a temporary folder whose
Mod/MoldTools links to this checkout, exactly as tools/setup.sh links it for a user; the
user's own FreeCAD set-up is neither used nor touched.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPTS = Path(__file__).resolve().parent


@dataclass
class FreeCADRun:
    result: dict
    log: str  # stdout + stderr of the FreeCAD process
    seconds: float


def require(program: str) -> str:
    path = shutil.which(program)
    if path is None:
        pytest.fail(f"{program} not found: run tools/setup.sh (installs Debian's freecad and xvfb)")
    return path


def user_dirs(tmp: Path) -> dict[str, str]:
    data = tmp / "fc-data"
    (data / "Mod").mkdir(parents=True, exist_ok=True)
    link = data / "Mod" / "MoldTools"
    if not link.exists():
        link.symlink_to(REPO, target_is_directory=True)
    home = tmp / "fc-home"
    (home / "config").mkdir(parents=True, exist_ok=True)
    # user.cfg/system.cfg follow XDG_CONFIG_HOME (FreeCAD 0.20 and 1.0 on Linux)
    return {"FREECAD_USER_DATA": f"{data}/", "FREECAD_USER_HOME": str(home),
            "XDG_CONFIG_HOME": str(home / "config")}


def run_freecad(script: str, args: dict, tmp: Path, gui: bool = False, timeout_s: float = 300) -> FreeCADRun:
    """Run tests/fc/<script> in freecadcmd (or the GUI under Xvfb) and return its result."""
    tmp.mkdir(parents=True, exist_ok=True)
    args = dict(args, result=str(tmp / f"{Path(script).stem}.result.json"), tmp=str(tmp))
    args_file = tmp / f"{Path(script).stem}.args.json"
    args_file.write_text(json.dumps(args), encoding="utf-8")
    env = dict(os.environ, MOLDTOOLS_FC_ARGS=str(args_file), QTWEBENGINE_DISABLE_SANDBOX="1", **user_dirs(tmp))
    path = str(SCRIPTS / script)
    if gui:
        cmd = [require("xvfb-run"), "-a", "-s", "-screen 0 1280x1024x24", require("freecad"), path]
    else:
        cmd = [require("freecadcmd"), path]
    start = time.perf_counter()
    # own session: on a timeout the whole group (xvfb-run, Xvfb, freecad) is ended
    proc = subprocess.Popen(cmd, env=env, cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        pytest.fail(f"FreeCAD did not finish in {timeout_s} s:\n{out.decode(errors='replace')[-4000:]}")
    log = out.decode(errors="replace")
    result_file = Path(args["result"])
    if not result_file.is_file():
        pytest.fail(f"FreeCAD wrote no result (exit {proc.returncode}):\n{log[-4000:]}")
    result = json.loads(result_file.read_text(encoding="utf-8"))
    if not result.get("ok"):
        pytest.fail(f"script {script} failed in FreeCAD:\n{result.get('error')}\n--- log ---\n{log[-3000:]}")
    return FreeCADRun(result, log, time.perf_counter() - start)
