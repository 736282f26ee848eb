"""The import guard's reading of the source: every import a module makes, as an absolute name.

The repository's top-level folders are the packages of `smcgen` (derive/ is smcgen.derive, the
package's own files are smcgen/), so a module's name comes from its path. What counts as an
import: `import` and `from ... import` at any depth of the module (function-level too), relative
ones resolved against the module's package, and `importlib.import_module` or `__import__` of a
literal name. A dynamic import of anything else cannot be checked, so it is reported as
DYNAMIC; a package's import of its own children by `f"{__name__}...."` stays inside it.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

DYNAMIC = "<dynamic import>"


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts if parts[:1] == ["smcgen"] else ["smcgen", *parts])


def _package_of(path: Path, root: Path) -> list[str]:
    name = module_name(path, root).split(".")
    return name if path.name == "__init__.py" else name[:-1]


def _dynamic(node: ast.Call) -> bool:
    f = node.func
    return (isinstance(f, ast.Attribute) and f.attr == "import_module") or (
        isinstance(f, ast.Name) and f.id in ("import_module", "__import__"))


def imports(path: Path, root: Path) -> set[str]:
    """The absolute names `path` imports (module docstring)."""
    package = _package_of(path, root)
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            head = ".".join([*base, *([node.module] if node.module else [])])
            out.add(head)
            out.update(f"{head}.{a.name}" for a in node.names if a.name != "*")
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.Call) and _dynamic(node) and node.args:
            arg = node.args[0]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                out.add(arg.value)
            elif (isinstance(arg, ast.JoinedStr) and arg.values
                  and isinstance(arg.values[0], ast.FormattedValue)
                  and isinstance(arg.values[0].value, ast.Name)
                  and arg.values[0].value.id == "__name__"):
                out.add(module_name(path, root))  # its own children: inside the package
            else:
                out.add(DYNAMIC)
    return out


def layering_violations(root: Path, allowed: Mapping[str, set[str]],
                        top: Iterable[str] = ()) -> list[str]:
    """Each import of a package that `allowed` does not grant it, or of the composing top."""
    top = set(top)
    bad = []
    for package, grants in allowed.items():
        for path in sorted((root / package).rglob("*.py")):
            where = path.relative_to(root)
            for name in sorted(imports(path, root)):
                parts = name.split(".")
                if name == DYNAMIC:
                    bad.append(f"{where}: a dynamic import the guard cannot check")
                elif parts[0] != "smcgen" or len(parts) < 2 or parts[1] == package:
                    continue
                elif parts[1] in top:
                    bad.append(f"{where} imports {name}, the top that composes the packages")
                elif parts[1] in allowed and parts[1] not in grants:
                    bad.append(f"{where} imports {name}")
    return bad


def cycles(root: Path, folders: Iterable[str]) -> list[str]:
    """Import cycles among the modules under `folders`, sub-packages included."""
    files = [p for f in folders for p in sorted((root / f).rglob("*.py"))]
    names = {module_name(p, root): p for p in files}

    def target(name: str) -> str | None:  # the module a name lives in, if it is one of ours
        parts = name.split(".")
        while parts and ".".join(parts) not in names:
            parts.pop()
        return ".".join(parts) or None

    graph = {m: {t for n in imports(p, root) if (t := target(n)) and t != m}
             for m, p in names.items()}
    return _cycles_of(graph)


def allowed_cycles(allowed: Mapping[str, set[str]]) -> list[str]:
    """A cycle in the grants themselves: two packages each allowed to import the other."""
    return _cycles_of(allowed)


def _cycles_of(graph: Mapping[str, Iterable[str]]) -> list[str]:
    found: list[str] = []
    state: dict[str, int] = {}  # 1 on the current path, 2 done

    def visit(node: str, trail: tuple[str, ...]) -> None:
        if state.get(node) == 1:
            found.append(" -> ".join((*trail[trail.index(node):], node)))
            return
        if state.get(node) == 2:
            return
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            visit(nxt, (*trail, node))
        state[node] = 2

    for node in sorted(graph):
        visit(node, ())
    return found
