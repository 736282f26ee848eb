"""The main job and the cache: run, cache.

Each command's arguments are defined beside its handler."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from smcgen import paths

from . import common


def cmd_run(args: argparse.Namespace) -> int:
    """The main job: regenerate, build, verify, simulate, print the summary."""
    from . import checks, code, simulation

    steps: list[tuple[str, Callable[[], int]]] = [
        ("generate", lambda: code.generate_model(args.model)),
        ("verify", lambda: checks.verify_model(args.model, states=args.states)),
        ("simulate", lambda: simulation.simulate_model(args.model, plot=args.plot,
                                                       csv=args.plot, json_path=args.json)),
    ]
    for name, fn in steps:
        print(f"\n== smcgen {name} ==", flush=True)
        status = fn()
        if status != 0:
            print(f"smcgen run: {name} failed (exit {status})", file=sys.stderr)
            return status
    return 0


def cmd_cache(args: argparse.Namespace) -> int:
    """Where build folders and fuzzing corpora go; --clear removes them."""
    import shutil

    where = paths.cache_dir()
    if not args.clear:
        print(where)
        return 0
    removed = []
    for name in paths.CACHE_PARTS:  # smcgen's own folders only: never what else is there
        part = where / name
        if part.is_symlink():
            part.unlink()
        elif part.is_dir():
            shutil.rmtree(part)
        else:
            continue
        removed.append(name)
    others = sorted(p.name for p in where.iterdir()) if where.is_dir() else []
    print(f"removed {', '.join(removed) or 'nothing'} from {where}"
          + (f"; kept what smcgen did not put there ({', '.join(others[:5])}"
             f"{', ...' if len(others) > 5 else ''})" if others else ""))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    r = sub.add_parser("run", help="the main job: generate, verify, simulate, summarise")
    r.add_argument("model", nargs="?", default="ets_marse",
                   help="model file or shipped robot (default ets_marse)")
    r.add_argument("--states", type=common.positive_int, default=10000)
    r.add_argument("--plot", default="out")
    r.add_argument("--json", default="out/summary.json")
    r.set_defaults(func=cmd_run)

    c = sub.add_parser("cache", help="print (or --clear) the folder of build caches")
    c.add_argument("--clear", action="store_true")
    c.set_defaults(func=cmd_cache)
