"""What every command shares: loading models, progress, the options of output files."""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from smcgen.derive.errors import ModelError
from smcgen.fileio.atomic import replace_file

MODEL_HELP = "a model file, or the name of a shipped robot (ets_marse, puma560, stanford)"


def console():
    from rich.console import Console

    return Console(stderr=True)


@contextmanager
def progress(label: str, enabled: bool = True):
    """A spinner with the current stage; yields a callback taking a message."""
    if not enabled or not sys.stderr.isatty():
        yield lambda _msg: None
        return
    with console().status(label) as status:
        yield lambda msg: status.update(f"{label}: {msg}")


def load(path: str):
    """A model file, or the name of a shipped robot (`smcgen generate ets_marse`)."""
    from smcgen.api import load

    return load(path)


def load_controlled(path: str, args: argparse.Namespace | None = None):
    """A model with a [controller] section, for the commands that run the controller; the
    sizes `args` set are checked against it before any work."""
    model = load(path)
    if model.controller is None:
        raise ModelError(model.path, "controller", "the model has no [controller] section: it is "
                         "dynamics-only (generate and verify work; add one to simulate, inject "
                         "faults, fuzz or bench the controller)")
    if args is not None:
        check_sizes(args, model)
    return model


def check_sizes(args: argparse.Namespace, model) -> None:
    """Every size an option sets, bounded before any work (derive/bounds.py)."""
    from smcgen.derive import bounds

    td = model.controller.sample_time
    if getattr(args, "duration", None):
        bounds.check_samples("--duration", "(option)", args.duration, td)
    if getattr(args, "runs", None):
        bounds.check_count("--runs", "(option)", args.runs, bounds.MAX_RUNS, "runs")
    if getattr(args, "substeps", None):
        bounds.check_count("--substeps", "(option)", args.substeps, bounds.MAX_SUBSTEPS,
                           "integration steps per sample")
    if getattr(args, "harmonics", None):
        bounds.check_count("--harmonics", "(option)", args.harmonics, bounds.MAX_HARMONICS,
                           "harmonics")
    if getattr(args, "period", None) and getattr(args, "periods", None):
        bounds.check_samples("--period", "(option)", args.period * args.periods, td)


def generated(args: argparse.Namespace) -> Path | None:
    """The folder of generated code a command builds and checks (default generated/<robot>)."""
    return Path(args.generated) if getattr(args, "generated", None) else None


def add_scenario(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", metavar="FILE",
                   help="scenario file (default: scenarios/<model file's name> beside the model, "
                        "else a generic scenario)")


def add_generated(p: argparse.ArgumentParser) -> None:
    p.add_argument("--generated", metavar="DIR",
                   help="folder of generated code to use (default generated/<robot>, as "
                        "written by 'smcgen generate'; pass what 'generate --out' wrote)")


def check_output(path: str | None, option: str, folder: bool) -> None:
    """Refuse, before any work, an output option naming a folder where a file goes (or the
    other way round), or a path under an existing file."""
    if not path:
        return
    p = Path(path)
    if p.exists() and p.is_dir() != folder:
        raise ModelError(path, option, "is a file; give a folder" if folder
                         else "is a folder; give a file name")
    parent = next((a for a in p.absolute().parents if a.exists()), None)
    if parent is not None and not parent.is_dir():
        raise ModelError(path, option, f"{parent} is a file, not a folder")
    if parent is not None and not os.access(parent, os.W_OK | os.X_OK):
        raise ModelError(path, option, f"{parent} is not a folder this user can write in")


def write_json(path: str | None, data: dict[str, Any]) -> None:
    if path:
        replace_file(Path(path), json.dumps(data, indent=2, sort_keys=True) + "\n")


def refuse_existing(path: str, force: bool) -> None:
    if Path(path).exists() and not force:  # before the work, and nothing written
        raise ModelError(path, "-o", "exists: pass --force to replace it")


def duration(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive, finite duration, got {text}")
    return value


def spread(text: str) -> float:
    value = duration(text) if text not in ("0", "0.0") else 0.0
    if value >= 1:
        raise argparse.ArgumentTypeError(f"must be below 1, got {text}")
    return value


def positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError("must be a positive integer")
    return value


def count(text: str) -> int:
    """A non-negative integer (0 allowed: none of it)."""
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError("must be 0 or a positive integer")
    return value


def plant(args: argparse.Namespace) -> str:
    """--plant, by default the native C loop for the C controller and Pinocchio's for the
    Python reference."""
    plant = getattr(args, "plant", None)
    return plant or ("c" if args.backend == "c" else "pinocchio")


def one_line(text: str) -> str:
    """An error message as one line: control characters a user's name or path may carry (a
    newline) shown escaped, as Python would write them."""
    return re.sub(r"[\x00-\x1f\x7f]", lambda m: repr(m.group())[1:-1], text)

