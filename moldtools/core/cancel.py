"""Cancelling a step while it runs: the long steps call `checkpoint()` once per part or per
candidate cut, and it raises KeyboardInterrupt when the run's cancellation check says so.

The check is process-wide, not a ContextVar: the workbench runs a step's function in a
worker thread while its main thread watches the Cancel button, and a context variable set in
one thread is not seen in another. `watching(check, step)` installs the check (the CLI's
Ctrl-C flag, the workbench's Cancel) for the block; outside any such block `checkpoint()`
does nothing. KeyboardInterrupt is what a Ctrl-C raises: the CLI and the step objects
already handle it as "stopped by the user, nothing kept".
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass


@dataclass(frozen=True)
class _Watch:
    check: Callable[[], bool] | None  # None: never cancelled
    step: str  # the running step, for the message


# replaced as a whole (one assignment, atomic for the threads that read it), never mutated
_current = _Watch(None, "")


@contextmanager
def watching(check: Callable[[], bool] | None, step: str) -> Iterator[None]:
    """`checkpoint()` asks `check()` while the block runs `step`; the watch before is restored
    after. `check` None keeps the one installed around (a run inside a cancellable one)."""
    global _current
    before = _current
    _current = _Watch(check if check is not None else before.check, step)
    try:
        yield
    finally:
        _current = before


def checkpoint() -> None:
    """KeyboardInterrupt if the installed check asks to cancel (see the module docstring);
    cheap (one call of the check), so a loop may call it once per part."""
    watch = _current
    if watch.check is not None and watch.check():
        raise KeyboardInterrupt(f"cancelled during the {watch.step} step")
