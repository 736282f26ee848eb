"""The `smcgen` command: generated, verified embedded C for a robot's sliding-mode controller,
from its model file. `smcgen run` is the main job.

Bad input ends in one line `smcgen: error: FILE: FIELD: REASON` and exit code 2, no traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from smcgen import __version__, pinned
from smcgen.derive.errors import ModelError
from smcgen.laws import LawError

from .commands import checks, code, common, identification, session, simulation

# One module per flow (smcgen/commands/): each registers its commands, arguments beside handlers.
FLOWS = (code, checks, simulation, identification, session)


def parser() -> argparse.ArgumentParser:
    summary = " ".join(__doc__.split("\n\n")[0].split())  # the docstring's first paragraph
    p = argparse.ArgumentParser(prog="smcgen", description=summary)
    p.add_argument("--version", action="version", version=f"smcgen {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for flow in FLOWS:
        flow.register(sub)
    p.description = f"{summary} Commands: {', '.join(sub.choices)}."  # every one registered
    return p


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser().parse_args(argv)
    if getattr(args, "pinned", False) and not pinned.is_pinned(os.environ):
        return pinned.run_pinned(argv)  # an optimiser's or a fit's output: smcgen/pinned.py
    try:
        for option, folder in (("json", False), ("output", False), ("csv", True),
                               ("plot", True), ("work", True)):
            common.check_output(getattr(args, option, None), f"--{option}", folder)
        return args.func(args)
    except (ModelError, LawError) as exc:  # LawError: a law folder on SMCGEN_LAW_PATH
        print(f"smcgen: error: {common.one_line(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file the user named could not be read or written
        where = exc.filename or "(file)"
        print(f"smcgen: error: {common.one_line(f'{where}: (file): {exc.strerror or exc}')}",
              file=sys.stderr)
        return 2
    except FloatingPointError as exc:  # PlantDiverged (simulate/loop.py): a run, not the input
        why = ("the controller or the world is unstable" if hasattr(exc, "law")
               else "a numeric failure")
        print(f"smcgen: error: {common.one_line(str(exc))} ({why}; nothing was written)",
              file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
