"""libm's cost on its own worst arguments, per target and precision, so that a worst case over
the step's control-flow paths becomes a bound over its inputs too.

The kernels are straight-line and the step's branches are enumerated (runtime_c/targets/
worst_test.c), but each libm call costs what its argument makes it cost: sin and cos reduce the
argument modulo pi/2 (longest near a multiple of pi/2 and for huge angles), pow and exp take
paths by range. So every libm entry inside an enumerated call is timed on its own
(targets.MarkedCall), and its cost replaced by the most that function was measured to cost on
any argument the kernels can pass it:

- sin, cos: any finite angle, and |q| <= 100 rad for the bound the docs quote beside it;
- pow(|x|, y): any positive finite |x| (sig(mu2)^beta), y in [0, 1] (beta - 1 and 2 - beta);
- exp(-x): any x >= 0 (the approach's p h);
- sqrt: any x >= 0 (the step calls it only where the FPU's instruction gives NaN, which no
  argument does; measured so that a build that calls it is bounded too).

The arguments are chosen systematically (every binade, subnormals included, and more
mantissas in every fourth; the nearest representable neighbours of every multiple of pi/2
within 100 rad; the known hardest argument reductions; each function's range thresholds; a
uniform sample), then a search mutates the costliest ones (mantissa bits, ulps, binade) and
keeps what costs more. The worst argument each search found is kept in libm_worst.json and
measured again every run, and a test checks it is still the worst: what one search found is
never lost. It is a measured maximum, not a proof: the docs say so."""

from __future__ import annotations

import json
import math
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smcgen.paths import runtime_dir

from . import targets

FUNCTIONS = targets.LIBM  # libm_cost.c's codes are their indices (LIBM_SIN = 0, ...)
ANGLE_LIMIT = 100.0  # rad: the bound the docs quote beside the one for any finite input
KEPT = Path(__file__).with_name("libm_worst.json")
# The closest doubles and floats to a multiple of pi/2 (Muller, Elementary Functions, table
# 11.1): the longest argument reductions there are.
HARDEST_REDUCTION = {"double": 6381956970095103.0 * 2.0 ** 797, "float": 16367173.0 * 2.0 ** 72}


@dataclass(frozen=True)
class Row:
    """One call: function, argument(s) as the precision holds them, and the range class."""

    fn: str
    x: float
    y: float = 0.0

    @property
    def within_limit(self) -> bool:
        """Whether the bound for |q| <= ANGLE_LIMIT covers it (angles within it; the other
        functions' arguments do not depend on the angle limit)."""
        return self.fn not in ("sin", "cos") or abs(self.x) <= ANGLE_LIMIT


@dataclass
class Costs:
    """Instructions each row's libm entry took, from its entry to its return."""

    target: str
    precision: str
    rows: list[Row] = field(default_factory=list)
    cost: list[int] = field(default_factory=list)

    def worst(self, fn: str, within_limit: bool) -> tuple[int, Row | None]:
        """The most `fn` cost over the rows of the range class, and the row (None if none)."""
        best, arg = 0, None
        for row, c in zip(self.rows, self.cost, strict=True):
            if row.fn == fn and (row.within_limit or not within_limit) and c > best:
                best, arg = c, row
        return best, arg

    def maxima(self, within_limit: bool) -> dict[str, int]:
        """function name as linked (sinf in the float build) -> its most instructions."""
        suffix = "f" if self.precision == "float" else ""
        return {f"{fn}{suffix}": self.worst(fn, within_limit)[0] for fn in FUNCTIONS}


def _dtype(precision: str) -> type:
    return np.float32 if precision == "float" else np.float64


def _binades(precision: str, mantissas: tuple[float, ...] = (1.5,), every: int = 1) -> list[float]:
    """Positive values at `mantissas` in every `every`-th binade, subnormals included (the
    largest mantissa is 2 less one ulp)."""
    info = np.finfo(_dtype(precision))
    lowest = int(np.log2(float(info.smallest_subnormal)))
    values = []
    for e in range(lowest, int(info.maxexp), every):
        for m in mantissas:
            v = float(_dtype(precision)(math.ldexp(m, e)))
            if 0 < v <= float(info.max) and v not in values[-len(mantissas):]:
                values.append(v)
    return values


def _neighbours(values, dtype, ulps: int = 2) -> list[float]:
    """Each value as `dtype` holds it and its `ulps` nearest neighbours on either side."""
    out = []
    for v in values:
        c = dtype(v)
        out.append(float(c))
        up, down = c, c
        for _ in range(ulps):
            up, down = np.nextafter(up, dtype(np.inf)), np.nextafter(down, dtype(-np.inf))
            out += [float(up), float(down)]
    return out


def systematic(precision: str, seed: int = 0) -> list[Row]:
    """The rows every run measures (module docstring), in a fixed order."""
    dt = _dtype(precision)
    info = np.finfo(dt)
    rng = np.random.default_rng(seed)
    top = float(np.nextafter(dt(2.0), dt(0.0)))
    rows: list[Row] = []
    half_pi = [k * math.pi / 2 for k in range(int(ANGLE_LIMIT / (math.pi / 2)) + 1)]
    every = _binades(precision)
    angles = every + [-v for v in every[::7]] + _neighbours(half_pi, dt) \
        + [-v for v in _neighbours(half_pi, dt)] + _neighbours([HARDEST_REDUCTION[precision]], dt) \
        + [float(dt(v)) for v in rng.uniform(-ANGLE_LIMIT, ANGLE_LIMIT, 600)] + [0.0]
    for fn in ("sin", "cos"):
        rows += [Row(fn, float(dt(a))) for a in angles]
    # exp(-x): every fourth binade at three mantissas, the range to underflow, its thresholds
    under = math.log(float(info.smallest_subnormal))  # below: 0
    normal = math.log(float(info.tiny))  # below: subnormal results
    exps = [-v for v in _binades(precision, (1.0, 1.5, top), 4)] \
        + _neighbours([under, normal, -math.log(2)], dt, 3) \
        + [float(dt(v)) for v in rng.uniform(under - 5, 0, 400)] + [0.0]
    rows += [Row("exp", float(dt(v))) for v in exps]
    # pow(|x|, y), y in [0, 1]: every binade against a rotating and a random exponent, a grid
    # of both, and |x| near 1
    ys = [float(dt(y)) for y in (0.0, 1.0, 0.5, 0.25, 0.01, 0.3, 0.7, 0.99,
                                 np.nextafter(dt(1), dt(0)), np.finfo(dt).eps, 2.0 ** -20)]
    xs = _binades(precision) + _binades(precision, (1.0, top), 4) + _neighbours([1.0], dt, 3)
    rows += [Row("pow", x, ys[k % len(ys)]) for k, x in enumerate(xs)]
    rows += [Row("pow", x, float(dt(y))) for x, y in zip(xs, rng.uniform(0, 1, len(xs)),
                                                          strict=True)]
    rows += [Row("pow", x, y) for x in xs[:: max(1, len(xs) // 40)] for y in ys]
    rows += [Row("sqrt", v) for v in [*_binades(precision, (1.5,), 8), 0.0]]
    return rows


def kept(target: str, precision: str, path: Path = KEPT) -> list[Row]:
    """The worst arguments earlier searches found for this target (libm_worst.json)."""
    data = json.loads(path.read_text()) if path.exists() else {}
    return [Row(r["fn"], float.fromhex(r["x"]), float.fromhex(r["y"]))
            for r in data.get(f"{target} {precision}", [])]


def _header(rows: list[Row], precision: str) -> str:
    real = "float" if precision == "float" else "double"
    codes = ", ".join(str(FUNCTIONS.index(r.fn)) for r in rows)
    lines = [f"typedef {real} libm_real;", f"#define LIBM_ROWS {len(rows)}L"]
    lines += [f"#define LIBM_{fn.upper()} {k}" for k, fn in enumerate(FUNCTIONS)]
    lines += [f"static const unsigned char libm_fn[{len(rows)}] = {{{codes}}};"]
    for name in ("x", "y"):
        values = ", ".join(float(getattr(r, name)).hex() for r in rows)
        lines.append(f"static const libm_real libm_{name}[{len(rows)}] = {{{values}}};")
    return "\n".join(lines) + "\n"


def measure(rows: list[Row], target: str, precision: str, work: Path,
            timeout: float = 900) -> Costs:
    """Each row's libm instructions on `target`, from one traced run of libm_cost.c."""
    spec = targets.TARGETS[target]
    work.mkdir(parents=True, exist_ok=True)
    (work / "libm_args.h").write_text(_header(rows, precision))
    elf = work / f"libm_cost_{target}_{precision}.elf"
    here = runtime_dir() / "targets"
    subprocess.run([spec.cc, "-O2", *targets.target_flags(target, precision), f"-I{work}",
                    f"-I{here}", *spec.link_flags(), str(here / "libm_cost.c"), "-lm", "-o",
                    str(elf)], check=True, capture_output=True)
    log = work / f"{elf.stem}.trace"
    subprocess.run([*spec.qemu, *targets.TRACE, "-D", str(log), "-kernel", str(elf)],
                   capture_output=True, timeout=timeout, check=True)
    calls = targets.marked_calls(elf, log, f"{spec.tools}nm")[1:]  # the calibration pair first
    if len(calls) != len(rows):
        raise RuntimeError(f"{len(rows)} rows, {len(calls)} calls measured")
    suffix = "f" if precision == "float" else ""
    cost = []
    for row, call in zip(rows, calls, strict=True):
        if any(name != f"{row.fn}{suffix}" for name, _ in call.libm):
            raise RuntimeError(f"{row}: entered {call.libm}")
        cost.append(sum(n for _, n in call.libm))
    return Costs(target, precision, list(rows), cost)


def _mutants(row: Row, dt, rng: np.random.Generator, count: int) -> list[Row]:
    """Rows near `row`: a few mantissa bits flipped, a few ulps away, or a binade over, kept
    within the function's domain and the row's range class."""
    bits = np.uint32 if dt is np.float32 else np.uint64
    width = 23 if dt is np.float32 else 52
    out = []
    for _ in range(count):
        x = dt(row.x)
        kind = rng.integers(3)
        if kind == 0:
            raw = np.array([x], dtype=dt).view(bits)
            for b in rng.integers(0, width, rng.integers(1, 4)):
                raw ^= bits(1) << bits(b)
            x = raw.view(dt)[0]
        elif kind == 1:
            for _ in range(int(rng.integers(1, 17))):
                x = np.nextafter(x, dt(np.inf) if rng.integers(2) else dt(-np.inf))
        else:
            x = dt(x * dt(2.0 if rng.integers(2) else 0.5))
        y = row.y
        if row.fn == "pow" and rng.integers(2):
            y = float(np.clip(dt(row.y + rng.normal(0, 0.05)), 0, 1))
        new = Row(row.fn, float(x), y)
        if not math.isfinite(new.x) or (row.fn in ("pow", "sqrt") and new.x < 0) \
                or (row.fn == "pow" and new.x == 0) or (row.fn == "exp" and new.x > 0) \
                or new.within_limit != row.within_limit:
            continue
        out.append(new)
    return out


def search(costs: Costs, work: Path, rounds: int, batch: int = 1500, seed: int = 1) -> Costs:
    """Hill-climbing: each round mutates the costliest rows of every function and range class
    and measures the mutants; the result holds every row measured."""
    dt = _dtype(costs.precision)
    rng = np.random.default_rng(seed)
    for _ in range(rounds):
        parents = []
        for fn in FUNCTIONS:
            for within in (True, False):
                ranked = sorted((c, i) for i, (r, c) in enumerate(zip(costs.rows, costs.cost,
                                                                      strict=True))
                                if r.fn == fn and r.within_limit == within and c > 0)
                parents += [costs.rows[i] for _, i in ranked[-4:]]
        if not parents:
            break
        mutants = [m for p in parents for m in _mutants(p, dt, rng, batch // len(parents))]
        new = measure(mutants, costs.target, costs.precision, work)
        costs.rows += new.rows
        costs.cost += new.cost
    return costs


def keep(costs: Costs, path: Path = KEPT) -> None:
    """Record the worst row of each function and range class in `path` (libm_worst.json),
    beside the other targets' (one argument per line, so a change is a readable diff)."""
    data = json.loads(path.read_text()) if path.exists() else {}
    worst = []
    for fn in FUNCTIONS:
        for within in (True, False):
            c, row = costs.worst(fn, within)
            if row is not None and c > 0 and row not in worst:
                worst.append(row)
    data[f"{costs.target} {costs.precision}"] = [
        {"fn": r.fn, "x": float(r.x).hex(), "y": float(r.y).hex()} for r in worst]
    path.write_text(_dumps(data))


def _dumps(data: dict) -> str:
    """Targets sorted, one argument per line."""
    blocks = [f"  {json.dumps(key)}: [\n" + ",\n".join(f"    {json.dumps(r)}" for r in rows)
              + "\n  ]" for key, rows in sorted(data.items())]
    return "{\n" + ",\n".join(blocks) + "\n}\n"


def measured(target: str, precision: str, work: Path, rounds: int = 0, batch: int = 1500,
             path: Path = KEPT) -> Costs:
    """The systematic and the kept rows measured on `target`, then `rounds` of search."""
    costs = measure(systematic(precision) + kept(target, precision, path), target, precision,
                    work)
    return search(costs, work / "search", rounds, batch) if rounds else costs


def bound(call: targets.WorstCall, maxima: dict[str, int]) -> int:
    """A call's instructions with each libm entry's cost raised to its function's maximum (an
    entry that cost more than every row measured keeps its own)."""
    return call.instructions + sum(max(maxima[name], n) - n for name, n in call.libm)


def main(argv: list[str] | None = None) -> int:
    """The long search: `python -m smcgen.verify.libm_cost --rounds 40 --update` measures every
    available target, prints each function's worst, and with --update keeps the worst
    arguments in libm_worst.json (commit it: the next runs measure them again)."""
    import argparse
    import tempfile

    parser = argparse.ArgumentParser(prog="python -m smcgen.verify.libm_cost",
                                     description=main.__doc__)
    parser.add_argument("--target", action="append", choices=sorted(targets.TARGETS),
                        help="a target (repeatable; default: every one available)")
    parser.add_argument("--rounds", type=int, default=20, help="rounds of search (default 20)")
    parser.add_argument("--batch", type=int, default=1500, help="rows measured per round")
    parser.add_argument("--update", action="store_true", help=f"rewrite {KEPT.name}")
    args = parser.parse_args(argv)
    chosen = args.target or [t for t, spec in targets.TARGETS.items() if spec.available()]
    with tempfile.TemporaryDirectory(prefix="smcgen-libm-") as tmp:
        for target in chosen:
            precision = targets.TARGETS[target].precision
            costs = measured(target, precision, Path(tmp) / target, args.rounds, args.batch)
            for within in (True, False):
                where = f"|q| <= {ANGLE_LIMIT:g} rad" if within else "any finite input"
                worst = ", ".join(f"{fn} {costs.worst(fn, within)[0]}" for fn in FUNCTIONS)
                print(f"{target} ({precision}), {where}: {worst} "
                      f"({len(costs.rows)} arguments measured)")
            if args.update:
                keep(costs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
