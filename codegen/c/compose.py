"""C bodies of the kernels built from other kernels instead of from an expression of their own.

The expanded closed forms of C0, dC0/dt, dM0/dt and f are O(n^2) to O(n^3) operations of
straight-line code each; at 12 joints they were 1.2 MB of C and most of a 26 s compile. Built
here from O(n) column kernels and the kernels that exist anyway, the folder grows like the
recursions. The controller's own path (ctrl_dyn, G0) is never composed: it stays one
straight-line kernel each.
"""

from __future__ import annotations

from dataclasses import dataclass

from .config import CConfig
from .printer import PrintedFunction, literal


@dataclass(frozen=True)
class Source:
    """What a composed body needs to know of a kernel it calls."""

    symbol: str
    inputs: tuple[str, ...]
    out_size: int
    flops: int
    transcendentals: int


def view(cfg: CConfig, source: Source, offset: int, size: int) -> PrintedFunction:
    """A slice of another kernel's output (same inputs)."""
    body = "\n".join([
        f"  {cfg.real} all[{source.out_size}];",
        "  int i;",
        f"  {source.symbol}({', '.join(source.inputs)}, all);",
        f"  for (i = 0; i < {size}; ++i) {{ out[i] = all[{offset} + i]; }}",
    ])
    return PrintedFunction(body, 0, source.flops, source.transcendentals)


def symmetric_sum(cfg: CConfig, source: Source, n: int) -> PrintedFunction:
    """out = A + A^T for the n x n (column-major) output A of `source`: dM0/dt = C0 + C0^T."""
    body = "\n".join([
        f"  {cfg.real} a[{n * n}];",
        "  int i, j;",
        f"  {source.symbol}({', '.join(source.inputs)}, a);",
        f"  for (j = 0; j < {n}; ++j) {{",
        f"    for (i = 0; i < {n}; ++i) {{ out[i + {n} * j] = a[i + {n} * j] + a[j + {n} * i]; }}",
        "  }",
    ])
    return PrintedFunction(body, 0, source.flops + n * n, source.transcendentals)


def free_acceleration(cfg: CConfig, m0: Source, c0qd: Source, g0: Source,
                      n: int) -> PrintedFunction:
    """f = M0^-1 (-(C0 qd + G0)) by M0 = L D L^T in place, the operations of derive's LDLT in its
    order (one division per pivot), then the two triangular solves."""
    R1 = literal(1.0, cfg)
    body = "\n".join([
        f"  {cfg.real} m[{n * n}];",
        f"  {cfg.real} g[{n}];",
        f"  {cfg.real} dinv[{n}];",
        "  int i, j, k;",
        f"  {m0.symbol}(q, m);",
        f"  {c0qd.symbol}(q, qd, out);",
        f"  {g0.symbol}(q, g);",
        f"  for (i = 0; i < {n}; ++i) {{ out[i] = -(out[i] + g[i]); }}",
        "  /* L below the diagonal of m (row i, column j at m[i + n j]), D on it. */",
        f"  for (j = 0; j < {n}; ++j) {{",
        f"    {cfg.real} d = m[j + {n} * j];",
        "    for (k = 0; k < j; ++k) {",
        f"      d = d - m[j + {n} * k] * m[j + {n} * k] * m[k + {n} * k];",
        "    }",
        f"    m[j + {n} * j] = d;",
        f"    dinv[j] = {R1} / d;",
        f"    for (i = j + 1; i < {n}; ++i) {{",
        f"      {cfg.real} t = m[i + {n} * j];",
        "      for (k = 0; k < j; ++k) {",
        f"        t = t - m[i + {n} * k] * m[j + {n} * k] * m[k + {n} * k];",
        "      }",
        f"      m[i + {n} * j] = t * dinv[j];",
        "    }",
        "  }",
        f"  for (i = 0; i < {n}; ++i) {{",
        f"    for (k = 0; k < i; ++k) {{ out[i] = out[i] - m[i + {n} * k] * out[k]; }}",
        "  }",
        f"  for (i = 0; i < {n}; ++i) {{ out[i] = out[i] * dinv[i]; }}",
        f"  for (i = {n} - 1; i >= 0; --i) {{",
        f"    for (k = i + 1; k < {n}; ++k) {{ out[i] = out[i] - m[k + {n} * i] * out[k]; }}",
        "  }",
    ])
    factor = sum(3 * j + 1 + (n - 1 - j) * (3 * j + 1) for j in range(n))
    flops = m0.flops + c0qd.flops + g0.flops + 2 * n + factor + 2 * (n * (n - 1)) + n
    return PrintedFunction(body, 0, flops,
                           m0.transcendentals + c0qd.transcendentals + g0.transcendentals)


def columns(cfg: CConfig, helper: str, helper_inputs: tuple[str, ...], column: PrintedFunction,
            n: int) -> PrintedFunction:
    """An n x n matrix as n calls of its one-column kernel `helper` with e the unit vectors;
    cos(q) and sin(q) computed once for all of them."""
    args = ", ".join(helper_inputs)
    body = "\n".join([
        f"  {cfg.real} c[{n}];",
        f"  {cfg.real} s[{n}];",
        f"  {cfg.real} e[{n}];",
        f"  {cfg.real} *col = out; /* column i of the matrix (no int product as an offset) */",
        "  int i;",
        f"  for (i = 0; i < {n}; ++i) {{",
        f"    c[i] = {cfg.macro('COS')}(q[i]);",
        f"    s[i] = {cfg.macro('SIN')}(q[i]);",
        f"    e[i] = {literal(0.0, cfg)};",
        "  }",
        f"  for (i = 0; i < {n}; ++i) {{",
        f"    e[i] = {literal(1.0, cfg)};",
        f"    {helper}({args}, col);",
        f"    e[i] = {literal(0.0, cfg)};",
        f"    col = &col[{n}];",
        "  }",
    ])
    return PrintedFunction(body, column.locals_count, n * column.flops,
                           2 * n + n * column.transcendentals)
