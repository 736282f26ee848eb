"""`smcgen bench` in small: its counters count what they say, its peers compute what ctrl_dyn does.

The full bench (ETS-MARSE, -O2 and -O3, Pinocchio + CppADCodeGen) takes many minutes and prints
figures that are never asserted; what is asserted here is what would make those figures wrong.
"""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import numpy as np
import pytest
from smcgen.bindings.runtime import read_layout
from smcgen.codegen.generate import generate
from smcgen.derive.dynamics import Dynamics
from smcgen.derive.model import load_model
from smcgen.verify import host_counts, peers
from smcgen.verify.bench import _build_bench, _run_bench, _write_pinocchio_model

from .support import ROOT


def _object(tmp_path: Path, source: str, *flags: str) -> Path:
    c, obj = tmp_path / "k.c", tmp_path / f"k{len(flags)}.o"
    c.write_text(source)
    subprocess.run(["gcc", "-c", *flags, str(c), "-o", str(obj)], check=True)
    return obj


def test_an_fma_counts_as_two_flops_and_a_packed_op_by_its_lanes(tmp_path: Path) -> None:
    src = "double k(double a, double b, double c) { return a * b + c / a; }\n"
    plain = host_counts.object_ops(_object(tmp_path, src, "-O2"))
    fused = host_counts.object_ops(_object(tmp_path, src, "-O2", "-march=x86-64-v3"))
    assert plain["flops"] == fused["flops"] == 3  # mul, add, div; then one FMA and a div
    assert fused["fp_arithmetic"] == 2 < plain["fp_arithmetic"] == 3
    vec = ("void k(double *restrict y, const double *restrict x) {\n"
           "  for (int i = 0; i < 4; ++i) y[i] = x[i] * x[i]; }\n")
    packed = host_counts.object_ops(_object(tmp_path, vec, "-O3", "-march=x86-64-v3"))
    assert packed["flops"] == 4 and packed["memory_operand"] >= 1


# The count mode's contract, bench_main's in small: `PROG MODEL 0 0 count NAME CALLS` runs one
# candidate CALLS times inside count_calls; "empty" is the loop alone.
TINY_HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
volatile double sink;
static void empty(int s) { sink = sink + s; }
static void work(int s) { double x = s; for (int k = 0; k < 100; ++k) x = x * 0.5 + 1.0; sink = x; }
static void twice(int s) { work(s); work(s); }
__attribute__((noinline)) void count_calls(void (*f)(int), int calls) {
  for (int k = 0; k < calls; ++k) f(k % 64);
}
int main(int argc, char** argv) {
  if (argc != 7 || strcmp(argv[4], "count") != 0) return 2;
  void (*f)(int) = !strcmp(argv[5], "empty") ? empty : !strcmp(argv[5], "work") ? work : twice;
  count_calls(f, atoi(argv[6]));
  return 0;
}
"""


def test_callgrind_counts_a_call_exactly_and_nothing_around_it(tmp_path: Path) -> None:
    if not host_counts.callgrind_available():
        pytest.skip("valgrind is not installed (setup.sh installs it)")
    src, exe = tmp_path / "tiny.c", tmp_path / "tiny"
    src.write_text(TINY_HARNESS)
    subprocess.run(["gcc", "-O1", str(src), "-o", str(exe)], check=True)
    first = host_counts.per_call(exe, tmp_path / "none", ["work", "twice"], tmp_path / "a")
    again = host_counts.per_call(exe, tmp_path / "none", ["work", "twice"], tmp_path / "b")
    assert first == again  # exact: no machine's load moves them
    one, two = first["work"]["Ir"], first["twice"]["Ir"]
    assert 300 <= one <= 1000  # 100 iterations of a multiply-add loop, the loop itself removed
    assert 2 * one <= two <= 2 * one + 20  # twice the work, and twice's own frame and calls


def test_the_casadi_peer_is_the_graph_smcgen_prints(tmp_path: Path) -> None:
    """CasADi's generated C of ctrl_dyn, called as the harness calls it, equals the graph."""
    model = load_model(ROOT / "models" / "puma560.toml")
    (peer, cse_peer) = peers.casadi_peers(model, tmp_path)
    assert {peer.name, cse_peer.name} == {"casadi_ctrl_dyn", "casadi_cse_ctrl_dyn"}
    fn = Dynamics(model).function("ctrl_dyn")
    rng = np.random.default_rng(7)
    n = model.n
    for p in (peer, cse_peer):
        lib = tmp_path / f"{p.name}.so"
        subprocess.run(["gcc", "-O1", "-shared", "-fPIC", str(p.source), "-o", str(lib), "-lm"],
                       check=True)
        f = getattr(ctypes.CDLL(str(lib)), p.name)
        for _ in range(5):
            q, qd, qdd = (rng.uniform(-1, 1, n) for _ in range(3))
            want = np.asarray(fn(q, qd, qdd), dtype=float).ravel()
            out = np.zeros(want.size)
            dbl = ctypes.POINTER(ctypes.c_double)
            arg = (dbl * 3)(*(np.ascontiguousarray(v).ctypes.data_as(dbl) for v in (q, qd, qdd)))
            res = (dbl * 1)(out.ctypes.data_as(dbl))
            iw, w = (ctypes.c_longlong * 64)(), (ctypes.c_double * 64)()
            assert f(arg, res, iw, w, 0) == 0
            np.testing.assert_allclose(out, want, rtol=1e-13, atol=1e-13 * np.abs(want).max())


@pytest.mark.slow
def test_the_peers_are_counted_on_a_target_as_ctrl_dyn_is(tmp_path: Path) -> None:
    """kernel_count.c calls ctrl_dyn or a peer; its count is exact and covers the call."""
    from smcgen.verify import targets

    if not targets.available("cortex-m7"):
        pytest.skip("no Cortex-M toolchain (setup.sh installs it)")
    model = load_model(ROOT / "models" / "puma560.toml")
    peer = peers.casadi_peers(model, tmp_path)[0]
    first = targets.kernel_instructions(model, "cortex-m7", tmp_path / "a",
                                        peers=((peer.source, peer.macro),))
    assert first == targets.kernel_instructions(model, "cortex-m7", tmp_path / "b",
                                                peers=((peer.source, peer.macro),))
    mine, theirs = first["smcgen_ctrl_dyn"], first[peer.name]
    # the same graph, one straight-line function each: within a fifth of each other; and the
    # count covers the call (at least one instruction per two of the printer's flops)
    assert 0.8 < theirs / mine < 1.25
    assert mine > 0.5 * generate(model).flops("ctrl_dyn")


@pytest.mark.slow
def test_the_harness_times_and_counts_each_peer_exactly(tmp_path: Path,
                                                        request: pytest.FixtureRequest) -> None:
    """Built as bench builds it: the peers agree with ctrl_dyn, and callgrind's counts repeat."""
    from smcgen.paths import default_generated

    if not request.config.getoption("--bench"):
        pytest.skip("builds bench's harness (minutes of Pinocchio's templates); run with --bench")

    model = load_model(ROOT / "models" / "puma560.toml")
    model_file = tmp_path / "model.txt"
    _write_pinocchio_model(model, model_file)
    built = peers.build(model, model_file, tmp_path, cppadcg=False)
    assert [p.name for p in built.built] == ["casadi_ctrl_dyn", "casadi_cse_ctrl_dyn"]
    assert built.skipped and "CppADCodeGen" in built.skipped[0]
    exes = _build_bench(model, tmp_path, default_generated(model.name), ("-O2",), built)
    o2 = _run_bench(exes, model_file, 3, 10, 1)["O2"]
    # every kernel of the folder timed alone, from the header's list (no list of the harness's)
    held = read_layout(default_generated(model.name), model.name)["kernels"]
    assert {f"smcgen_{k}" for k in held} <= set(o2), set(o2)
    assert all(o2[f"smcgen_{k}"] > 0 for k in held)
    for p in built.built:
        assert o2[p.name] > 0
        assert o2[f"agreement_{p.name}_M0"] <= 1e-12
        assert o2[f"agreement_{p.name}_dfdt"] <= 1e-12
    names = ["smcgen_ctrl_dyn", "casadi_ctrl_dyn", "pinocchio_strong_dyn"]
    first = host_counts.per_call(exes["O2"], model_file, names, tmp_path / "cg1")
    again = host_counts.per_call(exes["O2"], model_file, names, tmp_path / "cg2")
    assert first == again  # exact: no machine's load moves them
    assert all(first[n]["Ir"] > 100 for n in names)
