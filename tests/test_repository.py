"""The repository stands alone: nothing committed points outside it."""

from __future__ import annotations

import argparse
import re
import subprocess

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
# control laws, is data below them all). Function-level imports count too.
ALLOWED = {
    "laws": set(),
    "derive": {"laws"},
    "fileio": {"derive"},
    "importers": {"derive", "fileio"},
    "codegen": {"derive", "fileio", "laws"},
    "bindings": {"derive", "fileio"},
    "oracle": {"derive", "laws"},
    "simulate": {"derive", "codegen", "bindings", "oracle", "fileio", "laws"},
    "verify": {"derive", "codegen", "bindings", "oracle", "simulate", "fileio", "laws"},
    "identify": {"derive", "codegen", "bindings", "oracle", "simulate", "fileio", "laws"},
    "fmu": {"derive", "codegen", "bindings", "simulate", "fileio", "laws"},
}


# smcgen/ itself is both ends: its leaves (the version in __init__, paths) serve every package
# and import nothing of the project; its top (api, the command line, testing) composes the
# packages and no package imports it.
LEAVES = {"__version__", "paths", "pinned"}
TOP = {"api", "cli", "commands", "testing", "__main__"}


def _imports(path) -> set[str]:
    import ast

    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:  # relative: within the package
                out.add(f".{node.module or ''}")
            elif node.module == "smcgen":  # from smcgen import api: the name is the module
                out.update(f"smcgen.{a.name}" for a in node.names)
            elif node.module:
                out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_packages_import_only_upstream() -> None:
    bad = []
    for package, allowed in ALLOWED.items():
        for path in sorted((ROOT / package).rglob("*.py")):
            for name in _imports(path):
                parts = name.split(".")
                upstream = parts[0] == "smcgen" and len(parts) > 1 and parts[1] in ALLOWED
                if upstream and parts[1] != package and parts[1] not in allowed:
                    bad.append(f"{package}/{path.name} imports {name}")
    assert not bad, "\n".join(bad)


def test_no_package_imports_the_top_and_the_leaves_import_nothing() -> None:
    bad = []
    for package in ALLOWED:
        for path in sorted((ROOT / package).rglob("*.py")):
            bad += [f"{package}/{path.name} imports {name}" for name in _imports(path)
                    if name.split(".")[:2] in (["smcgen", t] for t in TOP)]
    for leaf in ("__init__.py", "paths.py", "pinned.py"):
        bad += [f"smcgen/{leaf} imports {name}" for name in _imports(ROOT / "smcgen" / leaf)
                if name.startswith(("smcgen", "."))]
    assert not bad, "\n".join(bad)


def test_every_module_belongs_to_a_guarded_package() -> None:
    """A new folder of modules must say what it may import (ALLOWED), or it escapes the guard."""
    files = subprocess.run(["git", "ls-files", "*.py"], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split()
    tops = {f.split("/")[0] for f in files if "/" in f}
    assert tops <= set(ALLOWED) | {"smcgen", "tests"}, sorted(tops - set(ALLOWED))
    top_level = {p.stem for p in (ROOT / "smcgen").glob("*.py")} - {"__init__"}
    assert top_level <= LEAVES | TOP, sorted(top_level - LEAVES - TOP)


def _package_dirs():
    for package in ALLOWED:
        yield package, ROOT / package
        for sub in sorted((ROOT / package).rglob("__init__.py")):
            if sub.parent != ROOT / package:
                yield ".".join(sub.parent.relative_to(ROOT).parts), sub.parent


def test_no_import_cycle_within_a_package() -> None:
    for package, folder in _package_dirs():
        graph = {p.stem: {n[1:].split(".")[0] for n in _imports(p) if n.startswith(".")}
                 for p in folder.glob("*.py")}
        prefix = f"smcgen.{package}."
        for p in folder.glob("*.py"):
            graph[p.stem] |= {n[len(prefix):].split(".")[0] for n in _imports(p)
                              if n.startswith(prefix)}
        seen: dict[str, int] = {}

        def visit(node: str, trail: tuple[str, ...], graph=graph, seen=seen,
                  package=package) -> None:
            if seen.get(node) == 1:
                raise AssertionError(f"{package}: import cycle {' -> '.join((*trail, node))}")
            if seen.get(node) == 2 or node not in graph:
                return
            seen[node] = 1
            for nxt in sorted(graph[node]):
                visit(nxt, (*trail, node))
            seen[node] = 2

        for node in sorted(graph):
            visit(node, ())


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
