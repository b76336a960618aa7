"""OCCT's default messenger prints to stdout (IGES and STEP transfer statistics): not for the
user, and `inspect` writes JSON there. `occt_quiet` lets its printers pass only failures."""

from __future__ import annotations

import contextlib
from typing import Iterator


@contextlib.contextmanager
def occt_quiet() -> Iterator[None]:
    """Within the block every printer of OCCT's default messenger passes only failures; their
    levels are put back after."""
    from OCP.Message import Message, Message_Gravity

    printers = Message.DefaultMessenger_s().Printers()
    levels = [(printers.Value(i), printers.Value(i).GetTraceLevel()) for i in range(1, printers.Length() + 1)]
    for printer, _ in levels:
        printer.SetTraceLevel(Message_Gravity.Message_Fail)
    try:
        yield
    finally:
        for printer, level in levels:
            printer.SetTraceLevel(level)
