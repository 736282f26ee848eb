"""runtime_c: the CMake project builds and its C tests pass for every robot; smc_replay agrees
with the library called from Python."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from smcgen.bindings.runtime import Controller, build, load

from .support import ROOT, model

pytestmark = pytest.mark.slow  # make test-quick leaves this module out


@pytest.fixture(scope="module", params=["ets_marse", "puma560"])
def built(request: pytest.FixtureRequest,
          tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path]:
    name = request.param
    out = tmp_path_factory.mktemp(f"rt_{name}")
    subprocess.run(["cmake", "-S", str(ROOT / "runtime_c"), "-B", str(out), f"-DROBOT={name}",
                    "-DCMAKE_BUILD_TYPE=Release"], check=True, capture_output=True)
    proc = subprocess.run(["cmake", "--build", str(out), "-j2"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    return name, out


def test_ctest_passes(built: tuple[str, Path]) -> None:
    _, build_dir = built
    proc = subprocess.run(["ctest", "--output-on-failure"], cwd=build_dir, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-6000:]
    for name in ("api", "api_float", "api_fastmath", "api_asan_ubsan", "law_helpers",
                 "law_helpers_float", "law_helpers_fastmath", "eigen_llt", "compiles_as_cxx",
                 "example_loop", "preempt", "preempt_float"):
        assert f" {name} " in proc.stdout, name


def test_replay_matches_the_library(built: tuple[str, Path]) -> None:
    robot, build_dir = built
    m = model(robot)
    n = m.n
    rng = np.random.default_rng(4)
    q0 = 0.5 * (m.q_min + m.q_max)
    rows = []
    for k in range(400):
        q = q0 + 0.01 * np.sin(0.02 * k + np.arange(n)) + 1e-5 * rng.standard_normal(n)
        ref = (q0 + 0.01 * np.sin(0.02 * k) * np.ones(n), 0.2 * np.cos(0.02 * k) * np.ones(n),
               np.zeros(n), np.zeros(n))
        rows.append((q, ref))
    csv = ",".join(f"c{i}" for i in range(5 * n)) + "\n" + "".join(
        ",".join(repr(float(x)) for x in np.concatenate([q, *ref])) + "\n" for q, ref in rows)
    proc = subprocess.run([str(build_dir / "smc_replay"), "--law", "sosmc"], input=csv,
                          capture_output=True, text=True, check=True)
    lines = proc.stdout.strip().splitlines()
    assert lines[0].startswith("status,tau_0") and len(lines) == len(rows) + 1
    replay = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    ctrl = Controller(load(m), law="sosmc")
    ctrl.init(rows[0][0])
    for (q, ref), got in zip(rows, replay, strict=True):
        status, tau = ctrl.step(q, ref)
        assert status == int(got[0])
        assert np.array_equal(tau, got[1:])  # %.17g round-trips a double exactly


def test_replay_rejects_a_malformed_line(built: tuple[str, Path]) -> None:
    _, build_dir = built
    proc = subprocess.run([str(build_dir / "smc_replay")], input="header\n1,2,3\n",
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "line 2" in proc.stderr


def test_build_refuses_a_robot_without_generated_code() -> None:
    import dataclasses

    from smcgen.derive.errors import ModelError

    with pytest.raises(ModelError, match="run smcgen generate first"):
        build(dataclasses.replace(model("puma560"), name="no_such_robot"))


@pytest.mark.parametrize("hz, zeta, td", [(20.0, 0.707, 5e-4), (20.0, 0.707, 1e-3),
                                          (20.0, 0.707, 2.5e-4), (5.0, 0.3, 5e-4),
                                          (150.0, 1.5, 1e-3), (999.0, 0.707, 5e-4)])
def test_c_lowpass_is_python_controls_tustin(built: tuple[str, Path], hz: float, zeta: float,
                                             td: float) -> None:
    """The closed-form Tustin in the C against python-control's c2d (and the reference's scipy)."""
    from smcgen.oracle.filter_design import design_lowpass
    from smcgen.oracle.reference import LowPass

    _, build_dir = built
    out = subprocess.run([str(build_dir / "test_law_helpers"), "coeffs", repr(hz), repr(zeta),
                          repr(td)], check=True, capture_output=True, text=True).stdout
    got = np.array([float(x) for x in out.split()])
    lp = design_lowpass(hz, zeta, td)
    want = np.concatenate([lp.A.ravel(order="F"), lp.B, lp.C, [lp.D]])
    assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))
    sp = LowPass(hz, zeta, td)
    assert np.allclose(np.concatenate([sp.A.ravel(order="F"), sp.B, sp.C, [sp.D]]), want,
                       rtol=0, atol=1e-12 * np.max(np.abs(want)))


# The one clang-tidy check left out, a deviation: bugprone-easily-swappable-parameters flags
# adjacent parameters of one type (q and qd of a kernel, M and b of the LDL^T solve, x and beta
# of sig_powers). Each is named for its role, and a swap cannot pass verify, which calls every
# kernel and the step with distinct random arguments against Pinocchio and the reference.
# Two readability checks stand for MISRA rules cppcheck's addon does not implement: 8.3 (a
# declaration and its definition name their parameters alike) and 8.13 (a pointer that could
# point to const does).
TIDY_CHECKS = ("-*,bugprone-*,cert-*,-bugprone-easily-swappable-parameters,"
               "readability-inconsistent-declaration-parameter-name,"
               "readability-non-const-parameter")


@pytest.mark.parametrize("robot", ["ets_marse", "puma560", "stanford"])
def test_clang_tidy_bugprone_and_cert_find_nothing(robot: str, tmp_path) -> None:
    """clang-tidy's bugprone-* and cert-* checks on every generated source, double and float,
    for the robot's law set and (ETS-MARSE) a torque-law-only firmware: no warning."""
    from smcgen.codegen.generate import generate
    from smcgen.fileio.folder import write

    from .support import FIGURES, with_laws

    folders = [ROOT / "generated" / robot]
    if robot == "ets_marse":
        folder = tmp_path / "torque_only"
        write(generate(with_laws(robot, ("computed_torque", "teach"), tmp_path / "m"),
                       kernels="controller").files, folder, robot)
        folders.append(folder)
    files = 0
    for gen in folders:
        for flags in ([], ["-DSMC_USE_FLOAT"]):
            for src in sorted(gen.glob("*.c")):
                proc = subprocess.run(["clang-tidy", f"-checks={TIDY_CHECKS}",
                                       "--warnings-as-errors=*", str(src), "--", "-std=c99",
                                       *flags, f"-I{gen}"], capture_output=True, text=True)
                assert proc.returncode == 0 and "warning:" not in proc.stdout, \
                    f"{src.name} {flags}:\n{proc.stdout[-3000:]}"
                files += 1
    FIGURES.append(f"clang-tidy {TIDY_CHECKS} on {robot}: {files} source builds, no warning")


@pytest.mark.parametrize("robot", ["ets_marse", "puma560", "stanford"])
def test_gcc_analyzer_finds_nothing_in_the_generated_code(robot: str) -> None:
    """gcc -fanalyzer (path-sensitive: NULL dereference, use of uninitialised values, leaks,
    double free, out-of-bounds where it can see them) on every generated source, double and
    float: no warning."""
    gen = ROOT / "generated" / robot
    for flags in ([], ["-DSMC_USE_FLOAT"]):
        for src in sorted(gen.glob("*.c")):
            proc = subprocess.run(["gcc", "-std=c99", "-O1", "-fanalyzer", "-Wall", "-Wextra",
                                   *flags, f"-I{gen}", "-c", str(src), "-o", os.devnull],
                                  capture_output=True, text=True)
            assert proc.returncode == 0 and "warning" not in proc.stderr, \
                f"{src.name} {flags}:\n{proc.stderr[-3000:]}"
