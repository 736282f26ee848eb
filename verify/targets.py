"""The generated controller on embedded targets under QEMU: Cortex-M7 and Cortex-M4F (Debian's
gcc-arm-none-eabi with newlib, QEMU's MPS2 boards) and RISC-V rv32imafc and rv64gc (Debian's
gcc-riscv64-unknown-elf with picolibc, QEMU's virt board). Programs print through semihosting;
their torques are compared with the host's, and what a step costs is counted in executed
instructions.

QEMU models no cycles, but it counts instructions exactly: run one instruction per translation
block (`-singlestep`) with every block execution logged (`-d exec,nochain`) and each logged line
is one executed instruction. The same program built for two step counts gives the cost of the
extra steps, start-up and exit cancelling out (runtime_c/targets/count_test.c)."""

from __future__ import annotations

import bisect
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from smcgen.bindings.toolchain import (
    PEER_C,
    TARGETS,
    compile_objects,
    robot_defines,
    size_of,
    target_flags,
)

from smcgen.paths import default_generated, runtime_dir


def available(target: str = "cortex-m7") -> bool:
    return TARGETS[target].available()


def target_objects(robot: str, target: str, precision: str, out: Path,
                   generated: Path | None = None,
                   extra: tuple[str, ...] = ()) -> tuple[list[str], list[Path]]:
    """The folder's sources compiled at -O2 for `target` in `precision`: (flags, objects)."""
    flags = target_flags(target, precision)
    objs = compile_objects(robot, out, cc=TARGETS[target].cc, flags=("-O2", *flags, *extra),
                           generated=generated or default_generated(robot))
    return flags, objs


def relative_error(a: np.ndarray, b: np.ndarray) -> float:
    """Max over samples of |a - b| / |b|, |b| floored at 1e-3 of its largest value: how the
    target's torques are compared with the host build's (replay, PIL, float against double)."""
    err = np.linalg.norm(a - b, axis=1)
    scale = np.linalg.norm(b, axis=1)
    return float(np.max(err / np.maximum(scale, 1e-3 * scale.max())))


def host_torques(model, rows: np.ndarray, precision: str,
                 generated: Path | None = None) -> np.ndarray:
    """The host build's torques along `rows` (write_run's layout), init at the first row."""
    from smcgen.bindings.runtime import Controller, load

    ctrl = Controller(load(model, precision, generated=generated))
    n = model.n
    out = []
    for k, row in enumerate(rows):
        if k == 0:
            ctrl.init(row[:n])
        out.append(ctrl.step(row[:n], tuple(row[n * i: n * (i + 1)] for i in range(1, 5)))[1])
    return np.array(out)


def write_run(path: Path, rows: np.ndarray, law: int) -> None:
    """The recorded run as a C header: rows of q, q_d, qd_d, qdd_d, qddd_d, in the build's
    precision (the compiler rounds the literals, as a cast at run time would), so that no
    conversion is counted with the step: on the M4F each double-to-float cast is a soft-float
    call, 732 of the 9,804 instructions per step counted before for the run's 35 values."""
    lines = [f"#define RUN_STEPS {rows.shape[0]}", f"#define RUN_LAW {law}",
             "#ifdef SMC_USE_FLOAT", "typedef float run_real;", "#else",
             "typedef double run_real;", "#endif",
             f"static const run_real run_data[{rows.shape[0]}][{rows.shape[1]}] = {{"]
    lines += ["  {" + ", ".join(repr(float(x)) for x in row) + "}," for row in rows]
    lines.append("};")
    path.write_text("\n".join(lines) + "\n")


def build_replay(robot: str, target: str, run_header: Path, work: Path,
                 precision: str = "double",
                 generated: Path | None = None) -> tuple[Path, dict[str, int]]:
    generated = generated or default_generated(robot)
    flags, objs = target_objects(robot, target, precision, work / f"{target}_{precision}",
                                 generated)
    sizes = size_of(objs, f"{TARGETS[target].tools}size")
    elf = _link(robot, target, flags, objs, generated, run_header, "replay_test.c",
                work / f"replay_{target}_{precision}.elf")
    return elf, sizes


def _link(robot: str, target: str, flags: list[str], objs: list[Path], generated: Path,
          run_header: Path, main: str, elf: Path, defines: tuple[str, ...] = ()) -> Path:
    spec = TARGETS[target]
    subprocess.run([spec.cc, "-O2", *flags, *robot_defines(robot), *defines,
                    f"-I{generated}", f"-I{runtime_dir() / 'include'}",
                    f"-I{run_header.parent}", *spec.link_flags(),
                    str(runtime_dir() / "targets" / main), *map(str, objs), "-lm", "-o",
                    str(elf)], check=True, capture_output=True)
    return elf


def reference_run(model, steps: int = 40) -> np.ndarray:
    """Rows for `write_run` without a simulation: the scenario's exercise as the reference and
    the measured position a millidegree-scale offset from it (every branch of the law runs)."""
    from smcgen.simulate.world import scenario_world

    _, exercise = scenario_world(model)
    ref = exercise.table(model.controller.sample_time, steps)
    return np.concatenate([ref[:, 0] + 1e-3, ref[:, 0], ref[:, 1], ref[:, 2], ref[:, 3]], axis=1)


def executed_instructions(elf: Path, target: str, work: Path, timeout: float = 300) -> int:
    """Instructions QEMU executes from reset to exit (module docstring)."""
    log = work / f"{elf.stem}.trace"
    subprocess.run([*TARGETS[target].qemu, *TRACE, "-D", str(log), "-kernel", str(elf)],
                   capture_output=True, timeout=timeout, check=True)
    with log.open("rb") as fh:
        count = sum(1 for line in fh if line.startswith(b"Trace"))
    log.unlink()
    return count


def step_instructions(model, target: str, precision: str, work: Path,
                      generated: Path | None = None, steps: tuple[int, int] = (2, 12),
                      run_header: Path | None = None) -> float:
    """Instructions per controller step on `target` (mean over steps[1] - steps[0] steps)."""
    generated = generated or default_generated(model.name)
    work.mkdir(parents=True, exist_ok=True)
    if run_header is None:
        run_header = work / "recorded_run.h"
        write_run(run_header, reference_run(model, max(steps)), law=0)
    flags, objs = target_objects(model.name, target, precision,
                                 work / f"count_{target}_{precision}", generated)
    counts = []
    for k in steps:
        elf = _link(model.name, target, flags, objs, generated, run_header, "count_test.c",
                    work / f"count_{target}_{precision}_{k}.elf", (f"-DCOUNT_STEPS={k}",))
        counts.append(executed_instructions(elf, target, work))
    return (counts[1] - counts[0]) / (steps[1] - steps[0])


def kernel_instructions(model, target: str, work: Path, generated: Path | None = None,
                        peers: tuple[tuple[Path, str], ...] = (),
                        calls: tuple[int, int] = (2, 6)) -> dict[str, float]:
    """Instructions per call of ctrl_dyn in double on `target` ("smcgen_ctrl_dyn"), and of each
    peer's generated C (keyed by its source's stem): a peer is its source and the macro
    kernel_count.c calls it through (PEER_CASADI or PEER_CPPADCG), compiled by the same
    compiler at the same flags. The folder is compiled once for all of them."""
    generated = generated or default_generated(model.name)
    work.mkdir(parents=True, exist_ok=True)
    flags, objs = target_objects(model.name, target, "double", work / f"kernel_{target}",
                                 generated)

    def per_call(tag: str, extra: list[Path], defines: tuple[str, ...]) -> float:
        counts = [executed_instructions(
            _link(model.name, target, flags, [*objs, *extra], generated, work,
                  "kernel_count.c", work / f"kernel_{tag}_{target}_{k}.elf",
                  (*defines, f"-DCOUNT_CALLS={k}")), target, work) for k in calls]
        return (counts[1] - counts[0]) / (calls[1] - calls[0])

    out = {"smcgen_ctrl_dyn": per_call("ctrl_dyn", [], ())}
    for source, macro in peers:
        obj = work / f"{source.stem}_{target}.o"
        subprocess.run([TARGETS[target].cc, *PEER_C, "-O2", *flags, "-c", str(source), "-o",
                        str(obj)], check=True, capture_output=True)
        out[source.stem] = per_call(source.stem, [obj], (f"-D{macro}={source.stem}",))
    return out


# Clocks the share of the 500 us budget is stated at (typical parts: STM32F7/H7 at 216 MHz and
# up, STM32F4 at 168 MHz, WCH CH32V307 (rv32imafc) at 144 MHz, Allwinner D1 (XuanTie C906,
# rv64gc) at 1 GHz), at one instruction per cycle: a scale, not a cycle count.
CLOCKS_MHZ = {"cortex-m7": 216.0, "cortex-m4f": 168.0, "rv32imafc": 144.0, "rv64gc": 1000.0}


def run_qemu(elf: Path, target: str, timeout: float = 300) -> np.ndarray:
    """Status and torques per step, as printed by the target."""
    proc = subprocess.run([*TARGETS[target].qemu, "-kernel", str(elf)], capture_output=True,
                          text=True, timeout=timeout, check=True)
    return np.array([[float(x) for x in line.split()] for line in proc.stdout.splitlines()
                     if line.strip()])


def _symbols(elf: Path, nm: str) -> list[tuple[int, int, str]]:
    """(address, size, name) of every defined symbol of `elf`, by address (the Thumb bit is
    not part of the address)."""
    out = subprocess.run([nm, "-S", "--defined-only", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    found = []
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4:
            found.append((int(parts[0], 16) & ~1, int(parts[1], 16), parts[3]))
        elif len(parts) == 3:
            found.append((int(parts[0], 16) & ~1, 0, parts[2]))
    return sorted(found)


def _symbol(elf: Path, name: str, nm: str = "arm-none-eabi-nm") -> int:
    for address, _, symbol in _symbols(elf, nm):
        if symbol == name:
            return address
    raise KeyError(f"{name} not in {elf}")


# QEMU options that log every executed instruction (one per translation block, unchained).
TRACE = ("-singlestep", "-d", "exec,nochain")

# The libm functions the generated code calls (the float build's carry an f), whose cost
# depends on their arguments: each entry into one is timed on its own (MarkedCall.libm).
LIBM = ("sin", "cos", "pow", "exp", "sqrt")


@dataclass(frozen=True)
class MarkedCall:
    """One call between the markers: its instructions, and each libm entry within it as
    (function, instructions from its entry to the return into its caller) in order."""

    instructions: int
    libm: tuple[tuple[str, int], ...] = ()


class _Functions:
    """Which function an address lies in, from the ELF's sized symbols."""

    def __init__(self, symbols: list[tuple[int, int, str]]) -> None:
        self._sized = [(a, a + n) for a, n, _ in symbols if n > 0]
        self._starts = [a for a, _ in self._sized]

    def range_of(self, pc: int) -> tuple[int, int]:
        k = bisect.bisect_right(self._starts, pc) - 1
        if k < 0 or not self._sized[k][0] <= pc < self._sized[k][1]:
            raise RuntimeError(f"0x{pc:x} lies in no sized function of the ELF")
        return self._sized[k]


def _trace_pcs(log: Path):
    with log.open("rb") as fh:
        for line in fh:
            if line.startswith(b"Trace"):
                yield int(line.split(b"[", 1)[1].split(b"/", 2)[1], 16)


def libm_entries(elf: Path, nm: str) -> dict[int, str]:
    """Address -> name of the LIBM functions (or their float versions) `elf` holds."""
    names = set(LIBM) | {f"{f}f" for f in LIBM}
    return {a: n for a, _, n in _symbols(elf, nm) if n in names}


def _timed_entries(pcs, entries: dict[int, str], functions: _Functions):
    """Each pc with, where a libm entry returned into its caller there, (name, instructions).
    A libm function runs from its entry until the pc is back in the function that called it
    (libm never calls the caller back); a tail call into libm would never come back and is
    an error at the end of the trace."""
    inside, caller, spent, prev = None, (0, 0), 0, 0
    for pc in pcs:
        if inside is None:
            if pc in entries:
                inside, caller, spent = entries[pc], functions.range_of(prev), 1
                prev = pc
                continue
            yield pc, None
        elif caller[0] <= pc < caller[1]:
            yield pc, (inside, spent)
            inside = None
        else:
            spent += 1
        prev = pc
    if inside is not None:
        raise RuntimeError(f"{inside} never returned to its caller")


def marked_calls(elf: Path, log: Path, nm: str = "arm-none-eabi-nm") -> list[MarkedCall]:
    """Each call between an entry of smc_mark_begin and the next of smc_mark_end, from a TRACE
    log (removed after): its instructions (the markers' own included, a constant the caller
    calibrates away) and its libm entries."""
    symbols = _symbols(elf, nm)
    named = {n: a for a, _, n in symbols}
    begin, end = named["smc_mark_begin"], named["smc_mark_end"]
    calls: list[MarkedCall] = []
    counting, n, libm = False, 0, []
    try:
        for pc, returned in _timed_entries(_trace_pcs(log), libm_entries(elf, nm),
                                           _Functions(symbols)):
            if returned is not None and counting:
                n += returned[1]
                libm.append(returned)
            if pc == begin:
                counting, n, libm = True, 0, []
            elif pc == end and counting:
                calls.append(MarkedCall(n, tuple(libm)))
                counting = False
            elif counting:
                n += 1
    finally:
        log.unlink()
    return calls


def marked_counts(elf: Path, log: Path, nm: str = "arm-none-eabi-nm") -> list[int]:
    """The instructions of each marked call (marked_calls)."""
    return [c.instructions for c in marked_calls(elf, log, nm)]


def _worst_program(model, target: str, precision: str, work: Path, generated: Path | None,
                   stem: str, defines: tuple[str, ...] = ()) -> Path:
    """runtime_c/targets/worst_test.c linked for `target` against the folder's objects, with
    the first rows of the exercise as its recorded run."""
    generated = generated or default_generated(model.name)
    work.mkdir(parents=True, exist_ok=True)
    run_header = work / "recorded_run.h"
    write_run(run_header, reference_run(model, 8), law=0)
    flags, objs = target_objects(model.name, target, precision,
                                 work / f"worst_{target}_{precision}", generated)
    return _link(model.name, target, flags, objs, generated, run_header, "worst_test.c",
                 work / f"{stem}_{target}_{precision}.elf", defines)


class WorstCall(NamedTuple):
    """One adversarial call of worst_test.c: instructions (the markers' own removed), the
    status it returned, and its libm entries (MarkedCall.libm)."""

    instructions: int
    status: int
    libm: tuple[tuple[str, int], ...] = ()


def worst_case(model, target: str, precision: str, work: Path,
               generated: Path | None = None, timeout: float = 600) -> dict[str, WorstCall]:
    """Each adversarial call of runtime_c/targets/worst_test.c by name: QEMU logs every
    executed instruction's address; the count between the markers' entries, less the markers'
    own (the calibration case), is the call's."""
    elf = _worst_program(model, target, precision, work, generated, "worst")
    log = work / f"{elf.stem}.trace"
    proc = subprocess.run([*TARGETS[target].qemu, *TRACE, "-D", str(log), "-kernel", str(elf)],
                          capture_output=True, text=True, timeout=timeout, check=True)
    calls = marked_calls(elf, log, f"{TARGETS[target].tools}nm")
    names = [line.rsplit(" ", 1) for line in proc.stdout.splitlines() if line.strip()]
    if len(names) != len(calls):
        raise RuntimeError(f"{len(names)} cases printed, {len(calls)} measured")
    overhead = calls[0].instructions
    return {name: WorstCall(call.instructions - overhead, int(status), call.libm)
            for (name, status), call in zip(names[1:], calls[1:], strict=True)}


def painted_stack(model, target: str, precision: str, work: Path,
                  generated: Path | None = None, timeout: float = 300) -> tuple[int, str]:
    """The deepest stack any of worst_test.c's measured calls uses, libm's frames included:
    (bytes, the case), from the program built with -DSMC_PAINT_STACK and run untraced (each
    call paints the stack below its caller first; the smc_mark_* calls between paint and step
    count too, a few words)."""
    elf = _worst_program(model, target, precision, work, generated, "paint",
                         ("-DSMC_PAINT_STACK",))
    proc = subprocess.run([*TARGETS[target].qemu, "-kernel", str(elf)], capture_output=True,
                          text=True, timeout=timeout, check=True)
    depths = {}
    for line in proc.stdout.splitlines():
        if line.strip():
            name, _, used = line.rsplit(" ", 2)
            depths[name] = int(used)
    name = max(depths, key=depths.get)
    if depths[name] <= 0:
        raise RuntimeError(f"{target}: no measured call changed the painted stack")
    return depths[name], name
