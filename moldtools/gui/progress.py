"""Long recomputes with a Cancel button, the window responsive while they run.

`cancellable(title)` is a context manager around a recompute: each step's function runs in a
worker thread (`moldtools.fc.session.set_runner`; a step is a pure function of data and
touches no FreeCAD object), while the main thread keeps Qt's events flowing and shows a
progress dialog naming the step, with Cancel. Cancel stops the running step at its next
checkpoint (`moldtools.core.cancel`: the long steps have one per part or candidate cut; the
worker sees the click through a threading.Event set in the main thread, it never calls Qt),
and every step still to run records "cancelled"; `cancelled` is then True and the caller
aborts its transaction, so the document is exactly as it was. An edit that may be cancelled
opens its transaction with `open_edit`: the objects it found touched are the only ones left
touched after the abort (the abort restores every other object's properties, its ResultStamp
included, and FreeCAD marks them touched for that; their results are the ones they had, see
`session.result`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from contextlib import contextmanager
from typing import Any

import FreeCADGui as Gui
from PySide import QtCore, QtGui

from moldtools.core.cancel import watching
from moldtools.fc import session

# per document: the names of the objects touched (or invalid) when its open edit began
_TOUCHED_AT_OPEN: dict[str, set[str]] = {}


def touched_names(doc) -> set[str]:
    return {o.Name for o in doc.Objects if "Touched" in o.State or "Invalid" in o.State}


def open_edit(doc, name: str) -> None:
    """`doc.openTransaction(name)`, noting what was touched then (see the module docstring)."""
    doc.openTransaction(name)
    _TOUCHED_AT_OPEN[doc.Name] = touched_names(doc)


class CancellableRun:
    """The runner of one recompute (see the module docstring)."""

    def __init__(self, title: str) -> None:
        self.title = title
        self.cancelled = False
        # set in the main thread on Cancel; the worker's checkpoints read it (Qt is not thread-safe)
        self.stop = threading.Event()
        self.steps: list[str] = []
        self.dialog = QtGui.QProgressDialog(f"{title} ...", "Cancel", 0, 0, Gui.getMainWindow())
        self.dialog.setObjectName("MoldTools_Progress")
        self.dialog.setWindowTitle("MoldTools")
        self.dialog.setWindowModality(QtCore.Qt.ApplicationModal)  # no other command meanwhile
        self.dialog.setMinimumDuration(0)
        self.dialog.setAutoReset(False)

    def __call__(self, label: str, work: Callable[[], Any]) -> Any:
        if self.cancelled or self.dialog.wasCanceled():
            self.cancelled = True
            raise KeyboardInterrupt(f"cancelled before the {label} step")
        self.steps.append(label)
        self.dialog.setLabelText(f"{self.title}: {label.replace('_', ' ')} ...")
        self.dialog.show()
        out: dict[str, Any] = {}

        def run() -> None:
            try:
                out["value"] = work()
            except BaseException as exc:  # noqa: BLE001 - handed to the main thread, raised there
                out["error"] = exc

        worker = threading.Thread(target=run, name=f"MoldTools {label}", daemon=True)
        with watching(self.stop.is_set, label):
            worker.start()
            while worker.is_alive():
                QtGui.QApplication.processEvents(QtCore.QEventLoop.AllEvents, 50)
                if self.dialog.wasCanceled() and not self.cancelled:
                    self.cancelled = True
                    self.stop.set()
                    self.dialog.setLabelText(f"Cancelling: stopping the {label.replace('_', ' ')} step ...")
                    self.dialog.show()
                worker.join(0.02)
        if "error" in out:
            raise out["error"]
        if self.cancelled:
            raise KeyboardInterrupt(f"cancelled during the {label} step")
        return out["value"]

    def close(self) -> None:
        self.dialog.reset()
        self.dialog.hide()
        # off the main window at once: deleteLater waits for the event loop, which a script
        # or a nested recompute may not return to (the next run's dialog is the one found)
        self.dialog.setParent(None)
        self.dialog.deleteLater()


@contextmanager
def cancellable(title: str):
    """Run the block's recompute with the progress dialog; yields the CancellableRun."""
    run = CancellableRun(title)
    session.set_runner(run)
    try:
        yield run
    finally:
        session.set_runner(None)
        run.close()


def recompute(doc, title: str, command: str = "App.ActiveDocument.recompute()") -> bool:
    """Run `command` (a recompute, through Gui.doCommand: it replays as a macro) inside
    `cancellable(title)`; on Cancel abort `doc`'s open transaction, say so on the status bar
    and return False (the caller's edit is undone with it). The touched states the abort
    leaves are cleared but for the objects touched when the edit began (`open_edit`; without
    it, those touched when this recompute began): nothing is recomputed after a Cancel."""
    if doc.Name not in _TOUCHED_AT_OPEN:
        _TOUCHED_AT_OPEN[doc.Name] = touched_names(doc)
    with cancellable(title) as run:
        Gui.doCommand(command)
    if run.cancelled:
        abort_edit(doc)
        Gui.getMainWindow().statusBar().showMessage(f"MoldTools: {title} cancelled; the document is as it was",
                                                    10000)
    return not run.cancelled


def abort_edit(doc) -> None:
    """`doc.abortTransaction()`, and the touched states it leaves cleared but for the objects
    touched when the edit began (`open_edit`): nothing is recomputed after a Cancel."""
    before = _TOUCHED_AT_OPEN.pop(doc.Name, None)
    doc.abortTransaction()
    if before is None:
        return
    for obj in doc.Objects:
        if obj.Name not in before and ("Touched" in obj.State or "Invalid" in obj.State):
            obj.purgeTouched()
