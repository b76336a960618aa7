"""Ctrl-C that cannot be lost. Python raises KeyboardInterrupt wherever the signal lands, and
where that is a finalizer (numba's llvmlite objects are freed during a design) it is printed
as "Exception ignored" and dropped: the design would run on and write its files. The handler
here also records the request, and the design checks it before each step and at the running
step's checkpoints (`run_design(..., cancelled=requested)`, `moldtools.core.cancel`), so an
interrupted run stops within the step and writes nothing."""

from __future__ import annotations

import signal
import sys
import threading

_REQUESTED = threading.Event()


def _on_sigint(signum, frame) -> None:
    _REQUESTED.set()
    raise KeyboardInterrupt


def install() -> None:
    """Handle SIGINT as above (main thread only, as Python requires), and keep a Ctrl-C that a
    finalizer swallowed from printing its traceback ("Exception ignored in ..."): it is
    recorded, and the run stops with one line."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _on_sigint)
    default = sys.unraisablehook

    def hook(unraisable) -> None:
        if not issubclass(unraisable.exc_type, KeyboardInterrupt):
            default(unraisable)

    sys.unraisablehook = hook


def requested() -> bool:
    """Whether Ctrl-C was pressed since `install`."""
    return _REQUESTED.is_set()
