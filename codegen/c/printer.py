"""Print a CasADi SX Function's algorithm as one straight-line C function.

Why not CasADi's own code generator: its `casadi_real=float` output still calls double `sin`
and prints unsuffixed literals (so -Wdouble-promotion fails), and its SX code declares every
intermediate as a fresh local. Here every value lives in one of the Function's `sz_w()` work
slots — CasADi's own live-range reuse — printed as scalar locals, literals go through the robot's
`R()` macro and math through its `SIN()/COS()/SQRT()` macros, so one source serves double and
float. Inputs and constants are never copied: their uses print the input element or literal.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .config import CConfig

_BINARY = {ca.OP_ADD: "+", ca.OP_SUB: "-", ca.OP_MUL: "*", ca.OP_DIV: "/"}
_CALL1 = {ca.OP_SIN: "SIN", ca.OP_COS: "COS", ca.OP_SQRT: "SQRT", ca.OP_FABS: "FABS"}
_FLOPS = {ca.OP_ADD, ca.OP_SUB, ca.OP_MUL, ca.OP_DIV, ca.OP_NEG, ca.OP_SQ, ca.OP_TWICE, ca.OP_INV}


@dataclass(frozen=True)
class PrintedFunction:
    body: str  # C statements, indented
    locals_count: int
    flops: int  # + - * / negation, squares and reciprocals
    transcendentals: int  # sin, cos, sqrt


def literal(value: float, cfg: CConfig) -> str:
    text = repr(float(value))
    if text in ("inf", "-inf", "nan"):
        raise ValueError(f"non-finite constant {text} in an expression")
    if "e" not in text and "." not in text:
        text += ".0"
    body = f"{cfg.macro('R')}({text.lstrip('-')})"
    return f"(-{body})" if text.startswith("-") else body


def print_function(fn: ca.Function, input_names: list[str], cfg: CConfig,
                   output_name: str = "out") -> PrintedFunction:
    """Straight-line C for a single-output SX Function with dense output."""
    if fn.n_out() != 1 or not fn.sparsity_out(0).is_dense():
        raise ValueError(f"{fn.name()}: expected one dense output")
    ref: dict[int, str] = {}
    lines: list[str] = []
    written: set[int] = set()
    flops = transcendentals = 0
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        args = fn.instruction_input(k)
        res = fn.instruction_output(k)
        if op == ca.OP_INPUT:
            ref[res[0]] = f"{input_names[args[0]]}[{args[1]}]"
            continue
        if op == ca.OP_CONST:
            ref[res[0]] = literal(fn.instruction_constant(k), cfg)
            continue
        if op == ca.OP_OUTPUT:
            lines.append(f"{output_name}[{res[1]}] = {ref[args[0]]};")
            continue
        a = [ref[i] for i in args]
        if op in _BINARY:
            rhs = f"{a[0]} {_BINARY[op]} {a[1]}"
        elif op == ca.OP_NEG:
            rhs = f"-{a[0]}"
        elif op == ca.OP_SQ:
            rhs = f"{a[0]} * {a[0]}"
        elif op == ca.OP_TWICE:
            rhs = f"{a[0]} + {a[0]}"
        elif op == ca.OP_INV:
            rhs = f"{literal(1.0, cfg)} / {a[0]}"
        elif op in _CALL1:
            rhs = f"{cfg.macro(_CALL1[op])}({a[0]})"
            transcendentals += 1
        else:
            raise ValueError(f"{fn.name()}: CasADi operation {op} has no C printing yet")
        flops += op in _FLOPS
        out = res[0]
        lines.append(f"w{out} = {rhs};")
        written.add(out)
        ref[out] = f"w{out}"
    decl = []
    names = [f"w{i}" for i in sorted(written)]
    for i in range(0, len(names), 12):
        decl.append(f"{cfg.real} {', '.join(names[i:i + 12])};")
    body = "\n".join("  " + line for line in decl + lines)
    return PrintedFunction(body=body, locals_count=len(names), flops=flops,
                           transcendentals=transcendentals)
