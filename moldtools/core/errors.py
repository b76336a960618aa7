"""The one exception type for bad user input.

Every check of user input raises `InputError` with the offending file (if any), what is
wrong and how to fix it; the CLI prints it as a single `error: ...` line and exits 2, the
FreeCAD layer shows it in a message box. Never let a traceback reach the user for bad input.
"""

from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """Bad input that the user can fix: names the file, the problem and the fix."""

    def __init__(self, problem: str, *, path: str | Path | None = None, fix: str | None = None):
        self.path = str(path) if path is not None else None
        self.problem = problem
        self.fix = fix
        super().__init__(self.message())

    def message(self) -> str:
        text = f"{self.path}: {self.problem}" if self.path else self.problem
        if self.fix:
            text += f" (fix: {self.fix})"
        return text


class GeometryError(Exception):
    """A geometric step could not produce a valid result (e.g. a part that cannot be
    demolded); the message says which part/step and where. `step` and `warnings` (those of
    the steps that ran before it) are filled in by the pipeline, so the user sees them too."""

    def __init__(self, *args: object) -> None:
        super().__init__(*args)
        self.step: str | None = None
        self.warnings: list[str] = []
