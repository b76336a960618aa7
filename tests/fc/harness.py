"""Script side of the FreeCAD tests: read the arguments, run `main`, write the result.

The pytest side passes a JSON file of arguments in MOLDTOOLS_FC_ARGS (FreeCAD ignores
PYTHON* variables, not the environment); the script's `main(args) -> dict` result, or the
traceback that stopped it, goes to args["result"]. FreeCAD itself reports an exception
in a script only as a log line and keeps running (the GUI stays open), hence this wrapper.
"""

from __future__ import annotations

import json
import os
import traceback


def load_args() -> dict:
    with open(os.environ["MOLDTOOLS_FC_ARGS"], encoding="utf-8") as fh:
        return json.load(fh)


def run(main, gui: bool = False) -> None:
    """Run `main(args)`, write {"ok", ...result | "error"} and print one result line;
    in the GUI, end the process (os._exit: nothing to save, no dialog can block)."""
    args = load_args()
    result: dict = {"ok": False}
    try:
        result.update(main(args))
        result["ok"] = True
    except BaseException:  # the test reports whatever stopped the script
        result["error"] = traceback.format_exc()
    finally:
        with open(args["result"], "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=1, default=str)
        print(f"MOLDTOOLS-RESULT {'ok' if result['ok'] else 'FAILED'}", flush=True)
        if gui:
            os._exit(0)


class Recomputed:
    """Names of the objects FreeCAD recomputed (a document observer's slotRecomputedObject),
    and every object property changed from a thread other than the main one (FreeCAD calls
    an observer in the thread that made the change: a worker must change none)."""

    def __init__(self) -> None:
        import threading

        self.names: list[str] = []
        self.off_main: list[str] = []
        self._main = threading.main_thread()

    def slotRecomputedObject(self, obj) -> None:
        self.names.append(obj.Name)

    def slotChangedObject(self, obj, prop) -> None:
        import threading

        if threading.current_thread() is not self._main:
            self.off_main.append(f"{obj.Name}.{prop} in {threading.current_thread().name}")


def screenshot(view, folder: str, name: str, size: tuple[int, int]) -> str:
    """The 3D view, isometric and fitted, saved as `folder/name.png`; its path."""
    import FreeCADGui as Gui

    view.viewIsometric()
    view.fitAll()
    Gui.updateGui()
    path = f"{folder}/{name}.png"
    view.saveImage(path, size[0], size[1], "White")
    return path
