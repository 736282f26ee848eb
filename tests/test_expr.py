"""The whitelisted expression grammar: exact values in, everything else refused."""

import pytest
import sympy as sp
from smcgen.derive.expr import ExprError, parse_value
from smcgen.derive.kinematics import to_float

NAMES = {"pi": sp.pi, "d_e": sp.Rational(28, 100)}


@pytest.mark.parametrize("text, value", [
    ("-pi/2", -sp.pi / 2), ("0.5*d_e", sp.Rational(14, 100)), ("2**3", sp.Integer(8)),
    ("(1 + 2) * 3", sp.Integer(9)), ("+0.1", sp.Rational(1, 10)), ("140*pi/180", 7 * sp.pi / 9),
    (3, sp.Integer(3)), (0.1, sp.Rational(1, 10)), ("1e-3", sp.Rational(1, 1000)),
])
def test_values_are_exact(text: object, value: sp.Expr) -> None:
    assert sp.simplify(parse_value(text, NAMES) - value) == 0


@pytest.mark.parametrize("angle", ["pi/2", "-pi/2", "pi", "3*pi/2", "-pi"])
def test_multiples_of_half_pi_give_exact_rotations(angle: str) -> None:
    value = parse_value(angle, NAMES)
    c, s = to_float(sp.cos(value)), to_float(sp.sin(value))
    assert c in (0.0, 1.0, -1.0) and s in (0.0, 1.0, -1.0)


@pytest.mark.parametrize("text, reason", [
    ("__import__('os').system('true')", "Call"),
    ("d_e.real", "Attribute"),
    ("[1][0]", "Subscript"),
    ("x + 1", "unknown name 'x'"),
    ("1 if 1 else 2", "IfExp"),
    ("1 < 2", "Compare"),
    ("lambda: 1", "Lambda"),
    ("1/0", "division by zero"),
    ("2**0.5", "exponent"),
    ("10**100", "exponent"),
    ("1e300", "exceeds"),
    ("'abc'", "not a number"),
    ("True", "not a number"),
    ("ｐi", "non-ASCII"),
    ("-" * 40 + "1", "nested"),
    ("+".join(["(1"] * 40) + ")" * 40, "nested"),
    ("1" * 300, "longer than"),
    ("1 +", "not an expression"),
])
def test_forbidden_input_is_refused(text: str, reason: str) -> None:
    with pytest.raises(ExprError, match=reason):
        parse_value(text, NAMES)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), True, None, [1]])
def test_non_numbers_are_refused(value: object) -> None:
    with pytest.raises(ExprError):
        parse_value(value, NAMES)
