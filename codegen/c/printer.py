"""Print a CasADi SX Function's algorithm as one straight-line C function.

Why not CasADi's own code generator: its `casadi_real=float` output still calls double `sin`
and prints unsuffixed literals (so -Wdouble-promotion fails), and its SX code declares every
intermediate as a local of its own. Here literals go through the robot's `R()` macro and math
through its `SIN()/COS()/SQRT()` macros, so one source serves double and float, and a value used
once is written into the expression that uses it instead of a temporary (kept short enough to
read). Evaluation order is exactly CasADi's: every operand that is itself a sum (or product) is
parenthesised on the right, so no floating-point operation is re-associated.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import casadi as ca

from ..numbers import c_literal
from .config import CConfig

_BINARY = {ca.OP_ADD: ("+", 1), ca.OP_SUB: ("-", 1), ca.OP_MUL: ("*", 2), ca.OP_DIV: ("/", 2)}
_CALL1 = {ca.OP_SIN: "SIN", ca.OP_COS: "COS", ca.OP_SQRT: "SQRT", ca.OP_FABS: "FABS"}
_FLOPS = {ca.OP_ADD, ca.OP_SUB, ca.OP_MUL, ca.OP_DIV, ca.OP_NEG, ca.OP_SQ, ca.OP_TWICE, ca.OP_INV}
_ATOM, _UNARY = 4, 3
MAX_INLINE_CHARS = 72  # an expression longer than this gets a temporary of its own


@dataclass(frozen=True)
class PrintedFunction:
    body: str  # C statements, indented
    locals_count: int
    flops: int  # + - * / negation, squares and reciprocals
    transcendentals: int  # sin, cos, sqrt


def literal(value: float, cfg: CConfig) -> str:
    return c_literal(value, cfg.macro("R"))


def _paren(expr: tuple[str, int], needed: int) -> str:
    text, prec = expr
    return text if prec >= needed else f"({text})"


def print_function(fn: ca.Function, input_names: list[str], cfg: CConfig,
                   output_name: str = "out", reciprocals: bool = False) -> PrintedFunction:
    """Straight-line C for a single-output SX Function with dense output. With `reciprocals`,
    a value that divides more than once is inverted once and multiplied by (CasADi folds
    x * (1/d) back into x / d; a division costs several multiplications). x * (1/d) may differ
    from x / d in the last bit, so only the simulator's plant uses it (codegen/generate.py says
    why the controller's kernels do not). An input the function does not read (C0 of a
    1-joint robot, G0 of a robot whose axes are all parallel to gravity, the plant's q and qd
    of one vertical joint) is marked used by a `(void)` statement, so every printed function
    builds under -Wunused-parameter."""
    if fn.n_out() != 1 or not fn.sparsity_out(0).is_dense():
        raise ValueError(f"{fn.name()}: expected one dense output")
    count = fn.n_instructions()
    # SSA: value k is what instruction k writes; slot -> current value while scanning.
    ops = [fn.instruction_id(k) for k in range(count)]
    slot_value: dict[int, int] = {}
    operands: list[list[int]] = []
    for k in range(count):
        args = fn.instruction_input(k) if ops[k] not in (ca.OP_INPUT, ca.OP_CONST) else []
        operands.append([slot_value[a] for a in args])
        if ops[k] != ca.OP_OUTPUT:
            slot_value[fn.instruction_output(k)[0]] = k
    uses = Counter(v for vs in operands for v in vs)
    divides = Counter(operands[k][1] for k in range(count) if ops[k] == ca.OP_DIV)
    inverse: dict[int, str] = {}  # divisor value -> the name of its reciprocal
    for k in range(count):  # SQ and TWICE print their operand twice: it needs a name
        if ops[k] in (ca.OP_SQ, ca.OP_TWICE):
            uses[operands[k][0]] += 1

    expr: dict[int, tuple[str, int]] = {}
    # value -> how its negation prints, where that is exact and shorter: a negative constant, and
    # a product or quotient with such a factor ((-c) y = -(c y) in IEEE arithmetic). x + (-v)
    # then prints as x - v, and x - (-v) as x + v: the same operations, bit for bit.
    negated: dict[int, tuple[str, int]] = {}
    lines: list[str] = []
    names: list[str] = []
    flops = transcendentals = 0
    read: set[int] = set()
    for k in range(count):
        op = ops[k]
        if op == ca.OP_INPUT:
            i, nz = fn.instruction_input(k)
            read.add(i)
            expr[k] = (f"{input_names[i]}[{nz}]", _ATOM)
            continue
        if op == ca.OP_CONST:
            value_k = fn.instruction_constant(k)
            expr[k] = (literal(value_k, cfg), _ATOM)  # "(-R(x))" if negative
            if value_k < 0:
                negated[k] = (literal(-value_k, cfg), _ATOM)
            continue
        a = [expr[v] for v in operands[k]]
        neg_value: tuple[str, int] | None = None
        if op == ca.OP_OUTPUT:
            lines.append(f"{output_name}[{fn.instruction_output(k)[1]}] = {a[0][0]};")
            continue
        if op == ca.OP_DIV and reciprocals and divides[operands[k][1]] > 1:
            d = operands[k][1]
            if d not in inverse:
                inverse[d] = f"r{len(inverse)}"
                lines.append(f"const {cfg.real} {inverse[d]} = {literal(1.0, cfg)} / "
                             f"{_paren(expr[d], 3)};")
                flops += 1
            value = (f"{_paren(a[0], 2)} * {inverse[d]}", 2)
        elif op in _BINARY:
            sym, prec = _BINARY[op]
            left, right = operands[k]
            if op in (ca.OP_ADD, ca.OP_SUB) and right in negated:
                sym, a[1] = ("-" if op == ca.OP_ADD else "+"), negated[right]
            # Left operand of equal precedence needs no parentheses ((a + b) + c); the right
            # one always does, so a - (b - c) and a + (b + c) keep CasADi's order.
            value = (f"{_paren(a[0], prec)} {sym} {_paren(a[1], prec + 1)}", prec)
            if op in (ca.OP_MUL, ca.OP_DIV) and left in negated:
                neg_value = (f"{_paren(negated[left], prec)} {sym} {_paren(a[1], prec + 1)}",
                             prec)
            elif op == ca.OP_MUL and right in negated:
                neg_value = (f"{_paren(a[0], prec)} {sym} {_paren(negated[right], prec + 1)}",
                             prec)
        elif op == ca.OP_NEG:
            value = (f"-{_paren(a[0], _ATOM)}", _UNARY)
        elif op == ca.OP_SQ:
            value = (f"{_paren(a[0], 3)} * {_paren(a[0], 3)}", 2)
        elif op == ca.OP_TWICE:
            value = (f"{_paren(a[0], 2)} + {_paren(a[0], 2)}", 1)
        elif op == ca.OP_INV:
            value = (f"{literal(1.0, cfg)} / {_paren(a[0], 3)}", 2)
        elif op in _CALL1:
            value = (f"{cfg.macro(_CALL1[op])}({a[0][0]})", _ATOM)
            transcendentals += 1
        else:
            raise ValueError(f"{fn.name()}: CasADi operation {op} has no C printing yet")
        flops += op in _FLOPS
        if uses[k] == 1 and len(value[0]) <= MAX_INLINE_CHARS:
            expr[k] = value
            if neg_value is not None:
                negated[k] = neg_value
        else:
            name = f"t{len(names)}"
            names.append(name)
            lines.append(f"const {cfg.real} {name} = {value[0]};")
            expr[k] = (name, _ATOM)
    lines[:0] = [f"(void){name};" for i, name in enumerate(input_names) if i not in read]
    body = "\n".join("  " + line for line in lines)
    return PrintedFunction(body=body, locals_count=len(names), flops=flops,
                           transcendentals=transcendentals)
