"""libm's cost on its own worst arguments (verify/libm_cost.py): the arguments stay in the
ranges the kernels can pass, the trace parser times each libm entry to its return, the bound
replaces each entry's cost by its function's worst, and on a target the search only climbs."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from smcgen.verify import libm_cost, targets
from smcgen.verify.libm_cost import Row

PRECISIONS = ("double", "float")


def _in_domain(row: Row, precision: str) -> bool:
    dt = np.float32 if precision == "float" else np.float64
    held = float(dt(row.x)) == row.x and float(dt(row.y)) == row.y
    domain = {"sin": math.isfinite(row.x), "cos": math.isfinite(row.x),
              "pow": 0 < row.x < math.inf and 0 <= row.y <= 1,
              "exp": -math.inf < row.x <= 0, "sqrt": 0 <= row.x < math.inf}[row.fn]
    return held and domain


@pytest.mark.parametrize("precision", PRECISIONS)
def test_the_systematic_arguments_are_the_kernels_and_cover_every_binade(precision: str) -> None:
    rows = libm_cost.systematic(precision)
    assert rows == libm_cost.systematic(precision)  # the same every run
    assert all(_in_domain(r, precision) for r in rows), [r for r in rows
                                                         if not _in_domain(r, precision)][:5]
    info = np.finfo(np.float32 if precision == "float" else np.float64)
    lowest = int(np.log2(float(info.smallest_subnormal)))
    for fn in ("sin", "cos", "pow"):  # every binade, subnormals and the largest included
        binades = {math.frexp(abs(r.x))[1] - 1 for r in rows if r.fn == fn and r.x != 0}
        assert set(range(lowest, int(info.maxexp))) <= binades, fn
    hardest = libm_cost.HARDEST_REDUCTION[precision]
    assert Row("sin", hardest) in rows and Row("cos", hardest) in rows
    within = [r for r in rows if r.fn == "sin" and r.within_limit]
    assert within and all(abs(r.x) <= libm_cost.ANGLE_LIMIT for r in within)
    # the neighbours of every multiple of pi/2 within the limit
    dt = np.float32 if precision == "float" else np.float64
    for k in range(int(libm_cost.ANGLE_LIMIT / (math.pi / 2)) + 1):
        assert Row("cos", float(dt(k * math.pi / 2))) in rows


@pytest.mark.parametrize("precision", PRECISIONS)
def test_the_search_mutates_within_the_domain_and_the_range_class(precision: str) -> None:
    rng = np.random.default_rng(3)
    dt = np.float32 if precision == "float" else np.float64
    for fn, x, y in (("sin", 99.0, 0), ("cos", 1e30, 0), ("pow", 1e-30, 0.99),
                     ("exp", -700.0 if precision == "double" else -90.0, 0), ("sqrt", 2.0, 0)):
        row = Row(fn, float(dt(x)), float(dt(y)))
        mutants = libm_cost._mutants(row, dt, rng, 200)
        assert len(mutants) > 50
        assert all(_in_domain(m, precision) for m in mutants)
        assert all(m.within_limit == row.within_limit for m in mutants)
        assert len(set(mutants)) > 20  # they differ


@pytest.mark.parametrize("precision", PRECISIONS)
def test_the_argument_header_holds_every_value_exactly(precision: str) -> None:
    rows = [Row("sin", 5e-324 if precision == "double" else 1.401298464324817e-45),
            Row("pow", 0.1 if precision == "double" else float(np.float32(0.1)), 0.7),
            Row("exp", -745.0), Row("cos", libm_cost.HARDEST_REDUCTION[precision])]
    text = libm_cost._header(rows, precision)
    xs = text.split("libm_x[4] = {")[1].split("}")[0].split(", ")
    assert [float.fromhex(x) for x in xs] == [r.x for r in rows]
    assert "libm_fn[4] = {0, 2, 3, 1}" in text
    assert f"typedef {precision} libm_real;" in text


def test_a_libm_entry_is_timed_to_its_return_into_the_caller() -> None:
    # caller at 0x100-0x200, sin at 0x1000 (calls a helper at 0x1100), pow at 0x2000
    functions = targets._Functions([(0x100, 0x100, "caller"), (0x1000, 0x80, "sin"),
                                    (0x1100, 0x80, "__kernel_sin"), (0x2000, 0x80, "pow")])
    entries = {0x1000: "sin", 0x2000: "pow"}
    pcs = [0x100, 0x104, 0x1000, 0x1004, 0x1100, 0x1104, 0x1008, 0x108, 0x10c, 0x2000, 0x2004,
           0x110]
    timed = list(targets._timed_entries(iter(pcs), entries, functions))
    assert [t for _, t in timed if t] == [("sin", 5), ("pow", 2)]
    assert [pc for pc, _ in timed] == [0x100, 0x104, 0x108, 0x10c, 0x110]  # the caller's
    with pytest.raises(RuntimeError, match="never returned"):  # a tail call into libm
        list(targets._timed_entries(iter([0x100, 0x1000, 0x1004]), entries, functions))


def test_the_bound_raises_each_entry_to_its_worst() -> None:
    call = targets.WorstCall(1000, 0, (("sin", 100), ("cos", 120), ("sin", 90)))
    assert libm_cost.bound(call, {"sin": 130, "cos": 125}) == 1000 + 30 + 5 + 40
    # an entry that cost more than the sweep's worst keeps its own cost
    assert libm_cost.bound(call, {"sin": 95, "cos": 100}) == 1000 + 0 + 0 + 5
    assert libm_cost.bound(targets.WorstCall(7, -4), {}) == 7


def test_the_kept_worst_arguments_are_the_kernels(tmp_path: Path) -> None:
    """libm_worst.json, as committed: rows in the kernels' domain for each target's precision;
    keep() writes what kept() reads."""
    data = json.loads(libm_cost.KEPT.read_text())
    assert set(data) == {f"{t} {s.precision}" for t, s in targets.TARGETS.items()}
    for key in data:
        target, precision = key.split()
        rows = libm_cost.kept(target, precision)
        assert rows and all(_in_domain(r, precision) for r in rows), key
    costs = libm_cost.Costs("rv64gc", "double", [Row("sin", 3.0), Row("sin", 1e300)], [90, 900])
    path = tmp_path / "kept.json"
    libm_cost.keep(costs, path)
    assert libm_cost.kept("rv64gc", "double", path) == [Row("sin", 3.0), Row("sin", 1e300)]


@pytest.mark.slow
@pytest.mark.skipif(not targets.available("cortex-m4f"), reason="run ./setup.sh (arm toolchain)")
def test_the_search_as_deployed_climbs_from_the_systematic_arguments(tmp_path: Path) -> None:
    """`python -m smcgen.verify.libm_cost` in another folder, a real process: a round of search
    on the M4F prints each function's worst; measured directly, the huge angles reduce longer
    than the small ones, and every row enters the library's function (sqrt too, which the
    compiler would otherwise make an instruction)."""
    run = subprocess.run([sys.executable, "-m", "smcgen.verify.libm_cost", "--target",
                          "cortex-m4f", "--rounds", "1", "--batch", "200"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert len(lines) == 2 and lines[0].startswith("cortex-m4f (float), |q| <= 100 rad: sin ")
    within = dict(part.rsplit(" ", 1) for part in lines[0].split(": ", 1)[1].split(" (")[0]
                  .split(", "))
    anywhere = dict(part.rsplit(" ", 1) for part in lines[1].split(": ", 1)[1].split(" (")[0]
                    .split(", "))
    assert int(anywhere["sin"]) > int(within["sin"]) > 0 and int(within["sqrt"]) > 0
    assert int(anywhere["pow"]) == int(within["pow"]) > 0
    costs = libm_cost.measure([Row("sin", 0.5), Row("sin", float(np.float32(3e38))),
                               Row("sqrt", 2.0)], "cortex-m4f", "float", tmp_path / "direct")
    assert costs.cost[1] > costs.cost[0] > costs.cost[2] > 0
    assert costs.maxima(within_limit=True)["sinf"] == costs.cost[0]
