"""The repository stands alone: nothing committed points outside it."""

from __future__ import annotations

import argparse
import re
import subprocess
import tomllib
from pathlib import Path

import pytest

from . import import_guard
from .support import ROOT

# A user's clone has neither the design folder beside the repository nor this machine's paths.
OUTSIDE = re.compile(r"\.\./shared|shared/(reference|paper)|DESIGN\.md|/work/|/root/|/home/")


def test_no_committed_file_points_outside_the_repository() -> None:
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, check=True, capture_output=True,
                           text=True).stdout.split()
    hits = []
    for name in files:
        path = ROOT / name
        if name == "tests/test_repository.py" or not path.is_file():
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        hits += [f"{name}:{i + 1}: {line.strip()}" for i, line in enumerate(text.splitlines())
                 if OUTSIDE.search(line)]
    assert not hits, "\n".join(hits)


def test_docs_the_readme_points_to_exist() -> None:
    readme = (ROOT / "README.md").read_text()
    for target in re.findall(r"\]\((docs/[^)#]+)", readme):
        assert (ROOT / target).is_file(), target


# Which packages each package may import (data flows one way: model -> derive -> codegen ->
# generated -> runtime_c -> bindings -> simulate / verify / identify; fileio, the files smcgen
# writes and the generated folders it owns, serves all but derive; laws, the registry of
# control laws, is data below them all, and contract, the controller's codes and shared gains,
# below the laws). Function-level imports count too.
ALLOWED = {
    "contract": set(),
    "laws": {"contract"},
    "derive": {"contract", "laws"},
    "fileio": {"derive"},
    "importers": {"derive", "fileio"},
    "codegen": {"contract", "derive", "fileio", "laws"},
    "bindings": {"derive", "fileio"},
    "oracle": {"contract", "derive", "laws"},
    "simulate": {"contract", "derive", "codegen", "bindings", "oracle", "fileio", "laws"},
    "verify": {"contract", "derive", "codegen", "bindings", "oracle", "simulate", "fileio",
               "laws"},
    "identify": {"contract", "derive", "codegen", "bindings", "oracle", "simulate", "fileio",
                 "laws"},
    "fmu": {"contract", "derive", "codegen", "bindings", "simulate", "fileio", "laws"},
}


# smcgen/ itself is both ends: its leaves (the version in __init__, paths) serve every package
# and import nothing of the project; its top (api, the command line, testing) composes the
# packages and no package imports it.
LEAVES = {"__version__", "paths", "pinned"}
TOP = {"api", "cli", "commands", "testing", "__main__"}


def test_packages_import_only_upstream() -> None:
    """Relative, function-level and importlib imports included (tests/import_guard.py)."""
    bad = import_guard.layering_violations(ROOT, ALLOWED, TOP)
    assert not bad, "\n".join(bad)


def test_the_grants_themselves_flow_one_way() -> None:
    assert not import_guard.allowed_cycles(ALLOWED)


def test_the_leaves_import_nothing_of_the_project() -> None:
    bad = []
    for leaf in ("__init__.py", "paths.py", "pinned.py"):
        path = ROOT / "smcgen" / leaf
        bad += [f"smcgen/{leaf} imports {name}" for name in import_guard.imports(path, ROOT)
                if name.startswith("smcgen")]
    assert not bad, "\n".join(bad)


def test_every_module_belongs_to_a_guarded_package() -> None:
    """A new folder of modules must say what it may import (ALLOWED), or it escapes the guard."""
    files = subprocess.run(["git", "ls-files", "*.py"], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split()
    tops = {f.split("/")[0] for f in files if "/" in f}
    assert tops <= set(ALLOWED) | {"smcgen", "tests"}, sorted(tops - set(ALLOWED))
    top_level = {p.stem for p in (ROOT / "smcgen").glob("*.py")} - {"__init__"}
    assert top_level <= LEAVES | TOP, sorted(top_level - LEAVES - TOP)


def test_the_wheel_lists_every_package_folder() -> None:
    """pyproject.toml names each package by hand (setuptools' packages): a new law folder, or
    any other folder of modules under a mapped package, would be missing from the wheel
    without a word. Every tracked folder with an __init__.py is listed."""
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(tool["packages"])
    files = subprocess.run(["git", "ls-files", "*__init__.py"], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split()
    missing = []
    for package, folder in tool["package-dir"].items():
        for f in files:
            if f == f"{folder}/__init__.py" or f.startswith(f"{folder}/"):
                rel = Path(f).parent.relative_to(folder)
                name = ".".join((package, *rel.parts))
                if name not in listed:
                    missing.append(f"{Path(f).parent}/ ({name})")
    assert not missing, "not in pyproject.toml's packages: " + ", ".join(sorted(missing))


def test_no_import_cycle_anywhere_in_the_project() -> None:
    """Across sub-packages too (codegen.c, smcgen.commands), function-level imports counted."""
    found = import_guard.cycles(ROOT, [*ALLOWED, "smcgen"])
    assert not found, "\n".join(found)


# ---- the guard itself: each kind of violation, planted, fails it --------------------------

PLANTED = {
    # a relative import reaching downstream: derive may not import simulate
    "relative": ({"derive/x.py": "from ..simulate import loop\n"}, "derive/x.py imports"),
    # importlib of a literal name, inside a function
    "importlib": ({"derive/x.py": "import importlib\n\ndef f():\n"
                                  "    return importlib.import_module('smcgen.verify.bench')\n"},
                  "derive/x.py imports smcgen.verify.bench"),
    # a name computed at run time cannot be checked at all
    "dynamic": ({"derive/x.py": "import importlib\n\ndef f(n):\n"
                                "    return importlib.import_module(n)\n"},
                "a dynamic import"),
    # a sub-package's module importing the top that composes the packages
    "top": ({"codegen/c/x.py": "from smcgen import api\n"}, "the top"),
}


@pytest.mark.parametrize("kind", sorted(PLANTED))
def test_a_planted_violation_fails_the_guard(tmp_path: Path, kind: str) -> None:
    files, expected = PLANTED[kind]
    for name, text in {"derive/__init__.py": "", "codegen/__init__.py": "",
                       "codegen/c/__init__.py": "", **files}.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    bad = import_guard.layering_violations(tmp_path, ALLOWED, TOP)
    assert any(expected in line for line in bad), bad


def test_a_planted_cycle_through_a_sub_package_fails_the_guard(tmp_path: Path) -> None:
    for name, text in {"codegen/__init__.py": "", "codegen/c/__init__.py": "",
                       "codegen/b.py": "from .c import a\n",
                       "codegen/c/a.py": "def f():\n    from smcgen.codegen import b\n"}.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    assert import_guard.cycles(tmp_path, ["codegen"]) == [
        "smcgen.codegen.b -> smcgen.codegen.c.a -> smcgen.codegen.b"]
    assert import_guard.allowed_cycles({**ALLOWED, "derive": {"laws", "verify"}})


def test_every_command_is_in_the_help_and_the_readme() -> None:
    """`smcgen --help` and the README's command table name every registered command (both
    once left out datasheet, pil, actuators and cache)."""
    from smcgen.cli import parser

    p = parser()
    commands = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction)).choices
    readme = (ROOT / "README.md").read_text()
    missing = [c for c in commands if f"| `smcgen {c}" not in readme]
    assert not missing, f"README's command table lacks {missing}"
    assert all(c in p.format_help().split("Commands:", 1)[1] for c in commands)
