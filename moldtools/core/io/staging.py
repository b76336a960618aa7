"""Write an output folder all-or-nothing: files go into a hidden temp folder beside it, which
replaces the whole folder only when every file was written and checked.

So the folder holds exactly one run's files (a smaller design never leaves an earlier run's
extra parts behind), a failed or interrupted run leaves the previous one as it was, and a
folder that holds anything MoldTools did not write is never replaced: `prepare_output`
refuses it, and an unwritable place, before any work starts.
"""

from __future__ import annotations

import contextlib
import fnmatch
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

from moldtools.core.errors import InputError

# written into every output folder: the next run may replace the folder as a whole
MARKER = ".moldtools-output"
# what MoldTools writes (a folder of only these, from before the marker existed, is ours too)
_OWN_FILES = ["part_*.stl", "core.stl", "tbt_part.stl", "mold.3mf", "part_*.step", "core.step", "assembly.step",
              "report.json", "report.html", "exploded.png", "assembled.png", "cutting_planes.png", "lumen.stl",
              "centerline.csv", "centerline.igs", "truth.json", MARKER]


def _is_ours(folder: Path) -> bool:
    names = [p.name for p in folder.iterdir()]
    return MARKER in names or all(any(fnmatch.fnmatch(n, pat) for pat in _OWN_FILES) for n in names)


def prepare_output(outdir: str | Path) -> Path:
    """The resolved folder, after checking that it can be written and replaced; InputError
    (naming the folder and the fix) if it is a file, holds files MoldTools did not write,
    or lies where nothing can be created."""
    outdir = Path(outdir).expanduser().resolve()
    if outdir.exists() and not outdir.is_dir():
        raise InputError("the output path is a file, not a folder", path=outdir,
                         fix="give a folder with -o (it is created, or replaced if MoldTools wrote it)")
    if outdir.is_dir() and not _is_ours(outdir):
        raise InputError("the output folder holds files MoldTools did not write, and it would be replaced as a whole",
                         path=outdir, fix="give a new or empty folder, or one an earlier MoldTools run wrote")
    parent = outdir.parent
    while not parent.exists():
        parent = parent.parent
    try:
        if not parent.is_dir():
            raise NotADirectoryError(f"{parent} is not a folder")
        os.rmdir(tempfile.mkdtemp(prefix=f".{outdir.name}.check.", dir=parent))
    except OSError as exc:
        raise InputError(f"the output folder cannot be created or written here ({exc.strerror or exc})",
                         path=outdir, fix="give -o a folder in a place you can write, e.g. ~/molds/case1") from exc
    return outdir


@contextlib.contextmanager
def staged_output(outdir: str | Path) -> Iterator[Path]:
    """Yield a temp folder; on success it replaces `outdir` as a whole (checked with
    `prepare_output` first). On any exception, Ctrl-C included, the temp folder is removed
    and `outdir` is left as it was (not created if it did not exist)."""
    outdir = prepare_output(outdir)
    outdir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{outdir.name}.", dir=outdir.parent))
    try:
        yield tmp
        (tmp / MARKER).write_text("Written by MoldTools: the next run into this folder replaces it as a whole.\n")
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes it private; an output folder is not
        old = None
        if outdir.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{outdir.name}.old.", dir=outdir.parent))
            os.replace(outdir, old / outdir.name)
        try:
            os.replace(tmp, outdir)
        except BaseException:
            if old is not None:
                os.replace(old / outdir.name, outdir)
            raise
        finally:
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
