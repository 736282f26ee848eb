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
from smcgen.derive.tables import FLOAT_MAX

FLOAT_TRUE_MIN = 1.401298464324817e-45  # the smallest float (subnormal)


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
    # Model-file numbers were held to float's normal range when loaded. A constant the
    # derivation made (a product of residues such as sin(3.14159265359) = -2e-13, as in
    # Kinova's URDF) may be smaller: as a float subnormal it changes no output visibly, and gcc
    # and clang take the literal without a warning. Below the subnormals, or above FLT_MAX, the
    # float build would change it to 0 or infinity.
    x = abs(float(text))
    if x > FLOAT_MAX or 0 < x < FLOAT_TRUE_MIN:
        raise UnprintableNumber(f"a constant of the kernels: {float(text):g} is outside the range "
                                f"of float ({FLOAT_TRUE_MIN:.3g} to {FLOAT_MAX:.3g} in "
                                "magnitude), which the float build of the C needs")
    if "e" not in text and "." not in text:
        text += ".0"
    body = f"{macro}({text.lstrip('-')})"
    return f"(-{body})" if text.startswith("-") else body


def prose(value: float | sp.Expr) -> str:
    """A number for Markdown and comments: 6 significant digits, like printf's %g."""
    x = to_float(value) if isinstance(value, sp.Basic) else float(value)
    return f"{x + 0.0:g}"
