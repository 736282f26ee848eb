"""The one place a number becomes text in a generated file.

Determinism rule: every printed number is either exact (a sympy value of the model, rounded
once by `to_float`) or the result of IEEE + - * / in a fixed order (CasADi's constant folding,
Python float arithmetic); never of BLAS, LAPACK or libm, whose last digits depend on the CPU.
The text is Python's shortest round-trip repr, which is specified exactly.
"""

from __future__ import annotations

import math

import sympy as sp
from smcgen.derive.kinematics import to_float
from smcgen.derive.model import float_range_problem


class UnprintableNumber(ValueError):
    """A constant that the float build of the generated C could not represent."""


def shortest(value: float | sp.Expr) -> str:
    """Shortest text that reads back as the same double; -0 prints as 0."""
    x = to_float(value) if isinstance(value, sp.Basic) else float(value)
    if not math.isfinite(x):
        raise UnprintableNumber(f"non-finite constant {x!r}")
    return repr(x + 0.0)


def c_literal(value: float | sp.Expr, macro: str) -> str:
    """A C literal through the robot's R() macro (which appends f in the float build)."""
    text = shortest(value)
    problem = float_range_problem(float(text))
    if problem:
        raise UnprintableNumber(f"a constant of the kernels: {problem}")
    if "e" not in text and "." not in text:
        text += ".0"
    body = f"{macro}({text.lstrip('-')})"
    return f"(-{body})" if text.startswith("-") else body


def prose(value: float | sp.Expr) -> str:
    """A number for Markdown and comments: 6 significant digits, like printf's %g."""
    x = to_float(value) if isinstance(value, sp.Basic) else float(value)
    return f"{x + 0.0:g}"
