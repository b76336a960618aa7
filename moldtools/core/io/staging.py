"""Write outputs all-or-nothing: into a hidden temp folder beside the target, moved into
place only when every file was written and checked."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator


@contextlib.contextmanager
def staged_output(outdir: str | Path) -> Iterator[Path]:
    """Yield a temp folder; on success its files replace same-named files in `outdir`.

    On any exception the temp folder is removed and `outdir` is left as it was (not
    created if it did not exist).
    """
    outdir = Path(outdir).resolve()
    outdir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{outdir.name}.", dir=outdir.parent))
    try:
        yield tmp
        outdir.mkdir(exist_ok=True)
        for item in tmp.iterdir():
            target = outdir / item.name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            os.replace(item, target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
