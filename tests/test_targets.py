"""The controller proved on the target's instruction set and C library: Cortex-M7 (double FPU)
and Cortex-M4F (float) builds under QEMU reproduce the host's torques along a recorded run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from smcgen.bindings.runtime import Controller, load
from smcgen.simulate.loop import make_controller, simulate
from smcgen.simulate.world import scenario_world
from smcgen.verify import targets
from smcgen.verify.checks import FLOAT_TOL, STEP_TOL

from .support import FIGURES, ROOT, cross_gcc_is_the_docs, model, quoted_datasheet

pytestmark = [pytest.mark.skipif(not targets.available(), reason="run ./setup.sh (arm toolchain)"),
              pytest.mark.slow]
STEPS = 400
# Each target with the precision its FPU runs: Cortex-M and RISC-V (riscv64-unknown-elf-gcc,
# picolibc, QEMU's virt board).
PAIRS = [(name, spec.precision) for name, spec in targets.TARGETS.items()]


@pytest.fixture(autouse=True)
def _target_tools(request: pytest.FixtureRequest) -> None:
    callspec = getattr(request.node, "callspec", None)
    target = callspec.params.get("target") if callspec else None
    if target and not targets.available(target):
        pytest.skip(f"run ./setup.sh ({target} toolchain and QEMU)")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray, dict]:
    m = model("ets_marse")
    world, exercise = scenario_world(m, 1)
    rows: list[np.ndarray] = []
    simulate(m, world, exercise, make_controller(m, "nsotsmc", "c"), "nsotsmc",
             duration=STEPS * m.controller.sample_time,
             observer=lambda k, q, ref, status, tau: rows.append(np.concatenate([q, *ref])))
    data = np.array(rows)
    work = tmp_path_factory.mktemp("cortexm")
    header = work / "recorded_run.h"
    targets.write_run(header, data, law=0)
    host = {p: targets.host_torques(m, data, p) for p in ("double", "float")}
    return header, data, host


@pytest.mark.parametrize("target, precision, tol", [
    ("cortex-m7", "double", STEP_TOL), ("cortex-m7", "float", FLOAT_TOL),
    ("cortex-m4f", "float", FLOAT_TOL), ("rv32imafc", "float", FLOAT_TOL),
    ("rv64gc", "double", STEP_TOL)])
def test_target_matches_host(recorded: tuple, tmp_path: Path, target: str, precision: str,
                             tol: float) -> None:
    header, _, host = recorded
    elf, sizes = targets.build_replay("ets_marse", target, header, tmp_path, precision)
    out = targets.run_qemu(elf, target)
    assert out.shape == (STEPS, 8)
    assert np.all(out[:, 0] >= 0)
    err = targets.relative_error(out[:, 1:], host[precision])
    FIGURES.append(f"{target} ({precision}): .text/.data/.bss {sizes['text']}/{sizes['data']}/"
                   f"{sizes['bss']} B, max relative torque error vs host {err:.2e}")
    assert err <= tol
    assert sizes["data"] == 0 and sizes["bss"] == 0  # no writable globals on the target either


# Cortex-M only: the counting method is the targets' common one (the worst-case test counts
# on RISC-V too); four builds and eight QEMU runs per target are not worth repeating there.
@pytest.mark.parametrize("target, precision", PAIRS[:2])
def test_instructions_per_step_are_counted_consistently(recorded: tuple, tmp_path: Path,
                                                        target: str, precision: str) -> None:
    """QEMU's instruction count per step, from two pairs of step counts: start-up and exit
    cancel, so both give the same cost per step (the law takes the same branches)."""
    header, _, _ = recorded
    m = model("ets_marse")
    a = targets.step_instructions(m, target, precision, tmp_path / "a", steps=(2, 12),
                                  run_header=header)
    b = targets.step_instructions(m, target, precision, tmp_path / "b", steps=(4, 24),
                                  run_header=header)
    share = a / (targets.CLOCKS_MHZ[target] * 500.0)
    FIGURES.append(f"{target} ({precision}): {a:.0f} instructions per step ({share:.1%} of 500 us "
                   f"at {targets.CLOCKS_MHZ[target]:g} MHz, one per cycle)")
    assert 1000 < a < 100000
    assert abs(a - b) < 0.05 * a


# The status each refusal of runtime_c/targets/worst_test.c must return (layout's codes).
REFUSALS = {"NULL tau": -4, "NULL state": -4, "NULL q": -4, "garbage state": -2,
            "corrupted gains": -3, "NaN first input": -1, "NaN last input": -1,
            "law overflows": -5, "timeout latches": -6, "timeout latched": -6}


# Four minutes or more a pair under QEMU: rv32imafc's float build, whose precision the M4F's
# and whose compiler rv64gc's already take through every case, only with --all-targets.
SPARED = {("rv32imafc", "float")}


@pytest.mark.parametrize("target, precision", PAIRS)
def test_worst_case_over_adversarial_steps(tmp_path: Path, target: str, precision: str,
                                           request: pytest.FixtureRequest) -> None:
    """Every branch is reached (each case returns the status it was built for) and the maximum
    over the cases is the bound to quote, beside the typical step."""
    if (target, precision) in SPARED and not request.config.getoption("--all-targets"):
        pytest.skip("covered by the M4F (float) and rv64gc (RISC-V) pairs; run with "
                    "--all-targets")
    m = model("ets_marse")
    cases = targets.worst_case(m, target, precision, tmp_path)
    laws = list(m.controller.laws)
    variants = [f"{e},{v}" for e in ("backward", "lowpass") for v in ("estimated", "measured")]
    for law in laws:  # every class, under both estimators and both velocity sources
        for case in ("error+", "error-", "moving,error+", "moving,error-", "far start",
                     "saturate+", "saturate-", "first saturation", "angle 1e2", "angle 3e38"):
            got = {f"{law}:{x},{case}": cases.get(f"{law}:{x},{case}") for x in variants}
            assert None not in got.values(), got
            want = {1} if "saturat" in case else {0, 1}
            assert {c.status for c in got.values()} <= want, got
        for angle in ("1e6", "1e18"):
            assert cases[f"{law}:angle {angle}"].status >= 0
    for x in variants:  # beta across its range, off the sqrt shortcut
        for beta in ("1.01", "1.7", "1.99"):
            assert cases[f"nsotsmc:{x},moving,beta {beta}"].status in (0, 1)
    switches = {k for k in cases if k.startswith("switch:")}  # tracking and saturating
    assert len(switches) == len(laws) * (len(laws) - 1) * 2 * 2, switches
    assert {cases[k].status for k in switches if k.endswith(",saturating")} == {1}
    assert {k.split(":", 1)[1]: c.status for k, c in cases.items() if k.startswith("refuse:")} \
        == REFUSALS
    # libm is entered where the kernels and laws call it: sin and cos in every step; exp where
    # the approach decays (the moving reference is tracked, not re-anchored: every term runs);
    # pow off beta's sqrt shortcut, twice per joint where |mu2|^(beta-1) is subnormal
    suffix = "f" if precision == "float" else ""

    def entries(case: str, fn: str) -> int:
        return sum(1 for name, _ in cases[case].libm if name == f"{fn}{suffix}")

    n = m.n
    for law in laws:
        for x in variants:
            assert entries(f"{law}:{x},moving,error+", "sin") > 0
            if law != "teach":  # teach tracks nothing: it re-anchors every sample
                assert cases[f"{law}:{x},moving,error+"].status == 0
                assert entries(f"{law}:{x},moving,error+", "exp") == 1
                assert entries(f"{law}:{x},first saturation", "exp") == 1  # not anchored
    for x in variants:
        assert entries(f"nsotsmc:{x},moving,error+", "pow") == 0  # beta 1.5: one sqrt
        for beta in ("1.01", "1.7", "1.99"):
            assert entries(f"nsotsmc:{x},moving,beta {beta}", "pow") == n
        assert entries(f"nsotsmc:{x},subnormal mu2,beta 1.99", "pow") == 2 * n
        saturated = cases[f"nsotsmc:{x},subnormal mu2,beta 1.99,first saturation"]
        assert saturated.status == 1 and entries(f"nsotsmc:{x},subnormal mu2,beta 1.99,first "
                                                 "saturation", "pow") == 2 * n
    steps = {k: c.instructions for k, c in cases.items() if not k.startswith("refuse:")}
    typical = sorted(n for k, n in steps.items()
                     if k.startswith(f"{laws[0]}:{m.controller.estimator},estimated,moving,error"))
    worst = max(steps, key=steps.get)
    # A joint within 16 turns of zero: the angles beyond make libm's argument reduction long.
    plausible = max((k for k in steps if not any(f"angle {a}" in k for a in ("1e6", "1e18",
                                                                           "3e38"))),
                    key=steps.get)
    assert steps[worst] >= steps[plausible] >= typical[-1] > 0
    from smcgen.verify import libm_cost
    from smcgen.verify.datasheet import instruction_figures

    libm = libm_cost.measured(target, precision, tmp_path / "libm")
    figures = instruction_figures(cases, laws[0], m.controller.estimator, libm)
    # the bound holds every measured call, and the search's kept worst arguments are still
    # the worst of their function and range (libm_worst.json: a regression test)
    assert figures["bound_within_16_turns"] >= figures["worst_within_16_turns"]
    assert figures["bound_any_input"] >= figures["worst_any_input"]
    assert figures["bound_any_input"] >= figures["bound_within_16_turns"]
    for row in libm_cost.kept(target, precision):
        top, _ = libm.worst(row.fn, row.within_limit)
        assert libm.cost[libm.rows.index(row)] == top, (row, top)
    _docs_quote(target, figures)
    FIGURES.append(
        f"{target} ({precision}) worst case over {len(cases)} adversarial calls: step "
        f"{typical[0]}-{typical[-1]} instructions typical ({laws[0]}), {steps[plausible]} at "
        f"most for |q| <= 100 rad ({plausible}), {steps[worst]} for any finite input "
        f"({worst}); refusals {min(c.instructions for k, c in cases.items() if k.startswith('refuse:'))}"
        f"-{max(c.instructions for k, c in cases.items() if k.startswith('refuse:'))}; bounds "
        f"with libm at its worst {figures['bound_within_16_turns']} and "
        f"{figures['bound_any_input']}")


def test_datasheet_command_as_deployed(tmp_path: Path) -> None:
    """`smcgen datasheet` as a user runs it (another folder, a real process): sizes, RAM and
    the stack of step per target, Markdown on stdout and the same figures as JSON."""
    import json
    import subprocess
    import sys

    out = tmp_path / "sheet.json"
    run = subprocess.run([sys.executable, "-m", "smcgen", "datasheet", "ets_marse", "--generated",
                          str(ROOT / "generated" / "ets_marse"), "--no-instructions",
                          "--no-analysis", "--json", str(out)], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "| RAM: sizeof state / gains, bytes |" in run.stdout
    sheet = json.loads(out.read_text())
    by = {t["target"]: t for t in sheet["targets"]}
    assert set(by) == {"cortex-m7", "cortex-m4f", "rv32imafc", "rv64gc"}
    m7, m4 = by["cortex-m7"], by["cortex-m4f"]
    assert by["rv64gc"]["ram_state"] > by["rv32imafc"]["ram_state"]
    assert m7["ram_state"] > m4["ram_state"] > 0  # doubles against floats
    assert m7["step_stack_path"][0] == "ets_marse_step"
    assert m4["step_stack_path"][0] == "ets_marse_step_f"
    for t in by.values():
        assert t["step_stack"] > 0 and t["flash_text"] > 10_000
    fd = sheet["float_vs_double"]
    assert 0 < fd["max_rel"] <= FLOAT_TOL and fd["steps"] == 400
    for target, t in by.items():
        _docs_quote(target, {k: t[k] for k in ("flash_text", "flash_rodata", "ram_state",
                                                "ram_gains", "step_stack")})
    FIGURES.append(f"datasheet ets_marse: flash {m7['flash_text']:,} / {m4['flash_text']:,} B, "
                   f"state {m7['ram_state']:,} / {m4['ram_state']:,} B, stack of step "
                   f"{m7['step_stack']:,} / {m4['step_stack']:,} B (Cortex-M7 double / M4F float)")


@pytest.mark.parametrize("target, precision", PAIRS)
def test_the_painted_stack_holds_libm_above_the_compilers_frames(tmp_path: Path, target: str,
                                                                 precision: str) -> None:
    """Painting under QEMU measures what step's calls use, libm's frames included: more than
    the frames gcc reports for the controller alone (-fstack-usage over its call graph), and
    what README's datasheet quotes."""
    from smcgen.verify.datasheet import call_graph_stack

    m = model("ets_marse")
    painted, case = targets.painted_stack(m, target, precision, tmp_path)
    _, objs = targets.target_objects(m.name, target, precision, tmp_path / "su",
                                     extra=("-fstack-usage", "-fcallgraph-info=su"))
    suffix = "_f" if precision == "float" else ""
    static, _ = call_graph_stack(f"{m.name}_step{suffix}", objs)
    assert static < painted < 3 * static, (static, painted, case)
    _docs_quote(target, {"step_stack_painted": painted})
    FIGURES.append(f"{target} ({precision}) stack of step: {static:,} B from gcc's frames, "
                   f"{painted:,} B painted ({case}, libm included)")


def _docs_quote(target: str, measured: dict[str, int]) -> None:
    """The datasheet's JSON that README's and docs/firmware.md's tables are rendered from says
    what was measured here, where the cross compiler is the gcc README names (another gcc
    makes other code)."""
    if not cross_gcc_is_the_docs(targets.TARGETS[target].cc):
        FIGURES.append(f"{target}: not the gcc README's datasheet names; its figures not compared")
        return
    quoted = quoted_datasheet(target)
    stale = [f"{key} {quoted[key]:,} (measured {value:,})" for key, value in measured.items()
             if key in quoted and quoted[key] != value]
    assert not stale, (f"{target}: rewrite docs/data/datasheet-ets_marse.json with smcgen "
                       f"datasheet ets_marse --json, then pytest tests/test_doc_tables.py "
                       f"--update-golden: {stale}")


@pytest.mark.parametrize("target, precision, law", [
    ("cortex-m7", "double", "nsotsmc"), ("cortex-m4f", "float", "nsotsmc"),
    ("cortex-m7", "double", "computed_torque"), ("rv32imafc", "float", "nsotsmc"),
    ("rv64gc", "double", "nsotsmc")])
def test_processor_in_the_loop_matches_the_host_build(tmp_path: Path, target: str,
                                                      precision: str, law: str) -> None:
    """The controller as firmware under QEMU closes the loop around the host's plant; the host
    build of the same precision, stepping on the same samples, gives the same torques (the
    replay's metric and tolerance)."""
    from smcgen.verify import pil

    r = pil.run(model("ets_marse"), target, precision, tmp_path, law, duration=0.1)
    assert r.steps == 200 and set(r.statuses) <= {0, 1}
    assert r.passed, f"{r.max_rel_error:.3e} > {r.tolerance}"
    FIGURES.append(f"PIL {target} ({precision}) {law}: {r.steps} samples in the loop, max "
                   f"relative torque difference to the host build {r.max_rel_error:.2e} "
                   f"(tolerance {r.tolerance:g}), RMS error {r.rms_error_deg:.4f} deg")


def test_processor_in_the_loop_comparison_can_fail(tmp_path: Path) -> None:
    """A target running another law than the host's is caught by the same comparison."""
    from smcgen.verify import pil

    m = model("ets_marse")
    target = pil.TargetController(m, "cortex-m7", "double", tmp_path, "sosmc")
    host = Controller(load(m, "double"), law="nsotsmc")
    rows = targets.reference_run(m, 40)
    n = m.n
    a, b = [], []
    try:
        for k, row in enumerate(rows):
            q, ref = row[:n], tuple(row[n * i: n * (i + 1)] for i in range(1, 5))
            if k == 0:
                assert target.init(q) == host.init(q) == 0
            a.append(target.step(q, ref)[1])
            b.append(host.step(q, ref)[1])
    finally:
        target.close()
    assert targets.relative_error(np.array(a), np.array(b)) > 1e3 * STEP_TOL


def test_pil_command_as_deployed(tmp_path: Path) -> None:
    """`smcgen pil` from another folder, a real process: JSON written, instructions counted."""
    import json
    import subprocess
    import sys

    out = tmp_path / "pil.json"
    run = subprocess.run([sys.executable, "-m", "smcgen", "pil", "ets_marse", "--target",
                          "cortex-m4f", "--duration", "0.01", "--count", "--generated",
                          str(ROOT / "generated" / "ets_marse"), "--json", str(out)],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr + run.stdout
    assert "PASS" in run.stdout
    got = json.loads(out.read_text())
    assert got["steps"] == 20 and len(got["instructions"]) == 20
    assert all(5000 < c < 20000 for c in got["instructions"])


_SILENT = """import sys, time
{opens}
time.sleep(600)
"""


@pytest.mark.parametrize("behaviour, opens, said", [
    ("never opens its input", "", "did not open its input within 2 s"),
    ("opens both, never answers",
     "a = open({fin!r}); b = open({fout!r}, 'w')", "did not answer within 2 s"),
    ("exits at once", "sys.exit(3)", "QEMU exited with code 3")])
def test_a_target_that_hangs_or_dies_is_one_error_not_a_wait(tmp_path: Path, monkeypatch,
                                                             behaviour: str, opens: str,
                                                             said: str) -> None:
    """pil waited forever on a QEMU that stopped answering (240 s and more), and said
    "(file): Broken pipe" when it was killed: each is now a ModelError naming the target."""
    import dataclasses
    import sys
    import time

    from smcgen.derive.errors import ModelError
    from smcgen.verify import pil

    fake = tmp_path / "fake_qemu.py"
    fake.write_text(_SILENT.format(opens=opens.format(fin=str(tmp_path / "pil_in.fifo"),
                                                      fout=str(tmp_path / "pil_out.fifo"))))
    spec = targets.TARGETS["cortex-m7"]
    monkeypatch.setitem(targets.TARGETS, "cortex-m7",
                        dataclasses.replace(spec, qemu=(sys.executable, str(fake))))
    t0 = time.monotonic()
    with pytest.raises(ModelError) as info:
        target = pil.TargetController(model("ets_marse"), "cortex-m7", "double", tmp_path,
                                      "nsotsmc", timeout=2.0)
        try:
            target.init(np.zeros(7))
        finally:
            target.close()
    assert said in str(info.value) and info.value.file == "cortex-m7", (behaviour, info.value)
    assert time.monotonic() - t0 < 60  # the build, then 2 s of waiting at most


def test_a_killed_target_mid_run_is_named(tmp_path: Path) -> None:
    from smcgen.derive.errors import ModelError
    from smcgen.verify import pil

    m = model("ets_marse")
    target = pil.TargetController(m, "cortex-m7", "double", tmp_path, "nsotsmc", timeout=10.0)
    row = targets.reference_run(m, 2)[0]
    try:
        assert target.init(row[:m.n]) == 0
        target._qemu.kill()
        target._qemu.wait()
        with pytest.raises(ModelError, match="the target stopped"):
            for _ in range(3):  # the first write may still fit the pipe
                target.step(row[:m.n], tuple(row[m.n * i: m.n * (i + 1)] for i in range(1, 5)))
    finally:
        target.close()


def _doc_blocks() -> dict[str, str]:
    """docs/firmware.md's code blocks that start with a file name comment, by that name."""
    import re

    text = (ROOT / "docs" / "firmware.md").read_text()
    out = {}
    for body in re.findall(r"```(?:cmake|c)\n(.*?)```", text, re.S):
        first = body.split("\n", 1)[0].split()
        if len(first) > 1 and first[0] in ("#", "/*"):
            out[first[1].rstrip(":")] = body  # whole, as a reader copies it
    return out


@pytest.mark.parametrize("target", list(targets.TARGETS))
def test_the_docs_firmware_project_builds_and_runs_on_every_target(tmp_path: Path,
                                                                   target: str) -> None:
    """docs/firmware.md's toolchain file, project and loop, copied as written into a folder
    outside the repository with the generated folder: configured, built and run under QEMU.
    (The generated CMake found libm with find_library: none under a plain toolchain file, the
    default multilib with a find root, so a hard-float M4F did not link.)"""
    import shutil
    import subprocess

    spec = targets.TARGETS[target]
    if not spec.available():
        pytest.skip(f"no {spec.cc} or {spec.qemu[0]}")
    docs = _doc_blocks()
    project = tmp_path / "firmware"
    shutil.copytree(ROOT / "generated" / "ets_marse", project / "generated" / "ets_marse")
    (project / "CMakeLists.txt").write_text(docs["CMakeLists.txt"])
    (project / "main.c").write_text(docs["main.c"])
    toolchain = project / f"{target}.cmake"
    toolchain.write_text(docs[f"{target}.cmake"])
    board = " ".join(spec.link_flags())  # the board's startup code and linker script
    build = tmp_path / "build"
    for cmd in (["cmake", "-S", str(project), "-B", str(build),
                 f"-DCMAKE_TOOLCHAIN_FILE={toolchain}", f"-DCMAKE_EXE_LINKER_FLAGS={board}",
                 f"-DUSE_FLOAT={'OFF' if spec.double_fpu else 'ON'}"],
                ["cmake", "--build", str(build)]):
        p = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
        assert p.returncode == 0, (cmd[1], p.stdout[-3000:], p.stderr[-3000:])
    run = subprocess.run([*spec.qemu, "-kernel", str(build / "firmware")], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0 and "200 steps, 0 refused" in run.stdout, (run.stdout,
                                                                         run.stderr[-2000:])
    FIGURES.append(f"docs firmware project on {target}: {run.stdout.strip()}")
