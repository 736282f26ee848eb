"""Where a module spells the controller's contract itself instead of reading smcgen.contract.

Read from the syntax tree of each source (comments and docstrings are free to name codes):

- a status code bound to an integer (`ERR_TIMEOUT = -6`, `OK, SATURATED = 0, 1`);
- a status compared with an integer other than 0 (`status == 1`, `run.status < -1`): "refused"
  is `contract.refused`, and a code is a name;
- the estimators listed by their names (`("backward", "lowpass")`);
- the magic number.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

from smcgen import contract

_CODE_NAME = re.compile(r"(OK|SATURATED|ERR_[A-Z_]+)")


def _is_status(node: ast.expr) -> bool:
    name = node.id if isinstance(node, ast.Name) else (
        node.attr if isinstance(node, ast.Attribute) else "")
    return "status" in name.lower()


def _int(node: ast.expr) -> int | None:
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        inner = _int(node.operand)
        return None if inner is None else -inner
    if isinstance(node, ast.Constant) and type(node.value) is int:
        return node.value
    return None


def _targets(node: ast.Assign) -> list[tuple[ast.expr, ast.expr | None]]:
    pairs: list[tuple[ast.expr, ast.expr | None]] = []
    for t in node.targets:
        if isinstance(t, ast.Tuple) and isinstance(node.value, ast.Tuple):
            pairs += list(zip(t.elts, node.value.elts, strict=False))
        else:
            pairs.append((t, node.value))
    return pairs


def violations(path: Path) -> list[str]:
    """Each place `path` spells the contract, as 'file:line: what'."""
    tree = ast.parse(path.read_text(), str(path))
    estimators = set(contract.ESTIMATORS)
    out = []
    for node in ast.walk(tree):
        where = f"{path}:{getattr(node, 'lineno', 0)}"
        if isinstance(node, ast.Assign):
            for target, value in _targets(node):
                if (isinstance(target, ast.Name) and _CODE_NAME.fullmatch(target.id)
                        and value is not None and _int(value) is not None):
                    out.append(f"{where}: status {target.id} bound to {_int(value)}")
        elif isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            if any(_is_status(s) for s in sides):
                for s in sides:
                    value = _int(s)
                    if value is not None and value != 0:
                        out.append(f"{where}: a status compared with the literal {value}")
        elif isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            names = {e.value for e in node.elts
                     if isinstance(e, ast.Constant) and isinstance(e.value, str)}
            if len(names & estimators) > 1:
                out.append(f"{where}: the estimators listed by name")
        elif isinstance(node, ast.Dict):
            names = {k.value for k in node.keys
                     if isinstance(k, ast.Constant) and isinstance(k.value, str)}
            if len(names & estimators) > 1:
                out.append(f"{where}: the estimators listed by name")
        elif (isinstance(node, ast.Constant) and type(node.value) is int
              and node.value in (contract.MAGIC, contract.MAGIC_BUSY)):
            out.append(f"{where}: the magic number")
    return out
