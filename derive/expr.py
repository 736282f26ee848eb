"""Whitelisted arithmetic over named constants, parsed into exact sympy values.

Model files are data: their strings are parsed by `ast.parse` (which only builds a tree and never
runs anything) and the tree is walked here, accepting numbers, known names, + - * / ** and
parentheses. Anything else (calls, attributes, subscripts, comparisons, unknown names) is refused.
Decimal literals become exact rationals, so `-pi/2` is exactly -pi/2 and cos() of it exactly 0.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping

import sympy as sp

MAX_CHARS = 256
MAX_DEPTH = 32
MAX_EXPONENT = 16
MAX_MAGNITUDE = sp.Integer(10) ** 12

_BINOPS = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}


class ExprError(ValueError):
    """Why an expression string was refused."""


def _number(text: str | int | float) -> sp.Rational:
    if isinstance(text, bool):
        raise ExprError("booleans are not numbers")
    if isinstance(text, float) and not math.isfinite(text):
        raise ExprError(f"non-finite number {text!r}")
    value = sp.Rational(repr(text)) if isinstance(text, float) else sp.Rational(text)
    if abs(value) > MAX_MAGNITUDE:
        raise ExprError(f"number {text!r} exceeds {float(MAX_MAGNITUDE):g} in magnitude")
    return value


def _walk(node: ast.AST, names: Mapping[str, sp.Expr], depth: int) -> sp.Expr:
    if depth > MAX_DEPTH:
        raise ExprError(f"expression nested deeper than {MAX_DEPTH}")
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, int | float):
            raise ExprError(f"literal {node.value!r} is not a number")
        return _number(node.value)
    if isinstance(node, ast.Name):
        if node.id not in names:
            known = ", ".join(sorted(names)) or "none"
            raise ExprError(f"unknown name '{node.id}' (known: {known})")
        return names[node.id]
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        value = _walk(node.operand, names, depth + 1)
        return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        left = _walk(node.left, names, depth + 1)
        right = _walk(node.right, names, depth + 1)
        if isinstance(node.op, ast.Div) and right == 0:
            raise ExprError("division by zero")
        if isinstance(node.op, ast.Pow):
            if not right.is_Integer or abs(int(right)) > MAX_EXPONENT:
                raise ExprError(f"exponent must be an integer within ±{MAX_EXPONENT}")
            if left == 0 and right < 0:
                raise ExprError("zero to a negative power")
        value = _BINOPS[type(node.op)](left, right)
        if abs(float(value)) > float(MAX_MAGNITUDE):
            raise ExprError(f"value exceeds {float(MAX_MAGNITUDE):g} in magnitude")
        return value
    raise ExprError(f"'{type(node).__name__}' is not allowed (numbers, names, + - * / ** only)")


def parse_value(value: object, names: Mapping[str, sp.Expr]) -> sp.Expr:
    """An exact sympy value from a TOML number or an expression string."""
    if isinstance(value, bool):
        raise ExprError("expected a number or an expression string, got a boolean")
    if isinstance(value, int | float):
        return _number(value)
    if not isinstance(value, str):
        raise ExprError(f"expected a number or an expression string, got {type(value).__name__}")
    if len(value) > MAX_CHARS:
        raise ExprError(f"expression longer than {MAX_CHARS} characters")
    if not value.isascii():
        raise ExprError("expression has non-ASCII characters")
    try:
        tree = ast.parse(value.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExprError(f"not an expression: {exc.msg}") from None
    except RecursionError:
        raise ExprError(f"expression nested deeper than {MAX_DEPTH}") from None
    return _walk(tree.body, names, 0)
