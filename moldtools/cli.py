"""`moldtools` command line: sub-commands live in `moldtools.commands`.

Bad input surfaces as one `error: ...` line on stderr and exit status 2, never a traceback;
a design that a geometric step could not make (GeometryError) as the warnings gathered so far
and one `error: ...` line, exit status 4 (nothing written; 3 is kept for a mold written with
failed checks); Ctrl-C as "interrupted, nothing written" and exit status 130 (outputs are
staged: an interrupted run leaves every output folder as it was).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from moldtools.commands import interrupt
from moldtools.core.errors import GeometryError, InputError

GEOMETRY_FAILED = 4  # exit status: a geometric step could not make the design; nothing written

# Sub-command modules, in the order `--help` lists them.
COMMANDS: list[str] = ["demo", "design", "batch", "sample", "inspect"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="moldtools",
        description="Design the multi-part mold and dissolvable core of a silicone airway cast.",
        epilog="exit status: 0 success; 2 bad input (nothing written); 3 the mold was written but failed a "
               "self-check; 4 a geometric step could not make the design (nothing written); 130 interrupted",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"moldtools.commands.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    interrupt.install()
    try:
        return int(args.run(args) or 0)
    except InputError as exc:
        print(f"error: {exc.message()}", file=sys.stderr)
        return 2
    except GeometryError as exc:
        for w in exc.warnings:
            print(f"warning: {w}", file=sys.stderr)
        where = f" (in the {exc.step} step)" if exc.step else ""
        print(f"error: {exc}{where}", file=sys.stderr)
        return GEOMETRY_FAILED
    except Exception as exc:
        if not _interrupted(exc):
            raise
        print("interrupted, nothing written", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("interrupted, nothing written", file=sys.stderr)
        return 130


def _interrupted(exc: BaseException) -> bool:
    """Whether a Ctrl-C caused `exc`: compiled code (numba, manifold3d) that was running when
    it came returns a SystemError whose cause is the KeyboardInterrupt."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


if __name__ == "__main__":
    sys.exit(main())
