"""Where smcgen finds what it ships and where it puts what it makes.

From the user's side: generated code goes to `./generated/<robot>` under the current
directory unless `--out`/`--generated` say otherwise; build folders go to a cache the user can
see and clear (`smcgen cache` prints it; `SMCGEN_CACHE_DIR` overrides the platform's user cache
folder). Nothing is ever written inside the installed package. What smcgen ships (the runtime's
CMake sources, the shipped model files) is found beside this file in an installed wheel and at
the repository root in a source checkout.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def _shipped(name: str) -> Path:
    for candidate in (_PACKAGE / name, _PACKAGE.parent / name):  # wheel, then checkout
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"smcgen is installed without its '{name}' folder")


def runtime_dir() -> Path:
    """The CMake runtime (libraries, tests, fuzz and bench harnesses, Cortex-M files)."""
    return _shipped("runtime_c")


def models_dir() -> Path:
    """The model files of the shipped robots."""
    return _shipped("models")


def shipped_model(name: str) -> Path | None:
    """`models/<name>.toml` of a shipped robot, for `smcgen generate ets_marse`."""
    if not name.replace("_", "").isalnum():
        return None
    path = models_dir() / f"{name}.toml"
    return path if path.is_file() else None


def default_generated(robot: str) -> Path:
    """`./generated/<robot>`: the folder generate writes and every other command reads."""
    return Path.cwd() / "generated" / robot


def cache_dir() -> Path:
    """Build folders and fuzzing corpora: $SMCGEN_CACHE_DIR, else the user cache folder."""
    override = os.environ.get("SMCGEN_CACHE_DIR")
    if override:
        return Path(override).expanduser().resolve()
    from platformdirs import user_cache_dir

    return Path(user_cache_dir("smcgen", appauthor=False))


# What smcgen keeps in the cache, each in a folder of its own: CMake builds, fuzzing corpora,
# the native closed loop's libraries, campaign bundles. `smcgen cache --clear` removes these and
# nothing else, so a cache folder pointed at a folder of the user's never costs a file.
CACHE_PARTS = ("build", "fuzz", "sim", "campaign")


def cache_part(name: str) -> Path:
    """One of CACHE_PARTS under the cache folder."""
    assert name in CACHE_PARTS, name
    return cache_dir() / name


def build_dir(robot: str, generated: Path) -> Path:
    """One build folder per folder of generated code, so two never share a CMake cache."""
    tag = hashlib.sha256(str(generated.resolve()).encode()).hexdigest()[:12]
    return cache_part("build") / f"{robot}-{tag}"
