"""Compiler invocations shared by the benchmark and the embedded builds, and the embedded
targets (Cortex-M and RISC-V under QEMU): how to compile, link and run for each."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sysconfig
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from smcgen.derive.errors import ModelError

from smcgen.paths import default_generated, runtime_dir

STRICT_C = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
# Another tool's generated C, compared with ours (verify/peers.py): the same language standard,
# so the same arithmetic (ISO C turns off gcc's FMA contraction), without our warnings policy.
PEER_C = ["-std=c99"]
CORTEX_M = {
    # Cortex-M7 with the double-precision FPU (e.g. STM32H7, the MPS2-AN500 board in QEMU).
    "cortex-m7": ["-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16", "-mfloat-abi=hard"],
    # Cortex-M4F: single-precision FPU only, so the float build.
    "cortex-m4f": ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard",
                   "-DSMC_USE_FLOAT"],
}


# picolibc's default linker script, placed in the virt board's RAM (it starts at 0x80000000).
_VIRT_MEMORY = ("-Wl,--defsym=__flash=0x80000000", "-Wl,--defsym=__flash_size=0x400000",
                "-Wl,--defsym=__ram=0x80400000", "-Wl,--defsym=__ram_size=0x400000",
                "-Wl,--defsym=__stack_size=0x10000")

# The virt board with semihosting on a stdio chardev: picolibc's console then reaches QEMU's
# stdout (with plain -semihosting it lands on stderr), and no firmware runs before the program.
_VIRT_CONSOLE = ("-display", "none", "-monitor", "none", "-serial", "none", "-chardev",
                 "stdio,id=console", "-semihosting-config", "enable=on,target=native,"
                 "chardev=console", "-bios", "none")


@dataclass(frozen=True)
class Target:
    """How to build for one target and run it under QEMU."""

    name: str
    tools: str  # binutils and gcc prefix
    flags: tuple[str, ...]  # compile flags; -DSMC_USE_FLOAT where there is no double FPU
    qemu: tuple[str, ...]  # the emulator and its board
    libc: str  # "newlib" (startup.c, mps2.ld, rdimon) or "picolibc" (its crt0 and script)

    @property
    def cc(self) -> str:
        return f"{self.tools}gcc"

    @property
    def double_fpu(self) -> bool:
        return "-DSMC_USE_FLOAT" not in self.flags

    @property
    def precision(self) -> str:
        """The build its FPU runs: double where it has a double FPU."""
        return "double" if self.double_fpu else "float"

    def link_flags(self) -> list[str]:
        here = runtime_dir() / "targets"
        if self.libc == "newlib":
            return ["--specs=rdimon.specs", "-T", str(here / "mps2.ld"), str(here / "startup.c")]
        return ["--oslib=semihost", "--crt0=semihost", *_VIRT_MEMORY]  # specs: in the flags

    def available(self) -> bool:
        return all(shutil.which(t) for t in (self.cc, self.qemu[0]))


TARGETS = {
    "cortex-m7": Target("cortex-m7", "arm-none-eabi-", tuple(CORTEX_M["cortex-m7"]),
                        ("qemu-system-arm", "-machine", "mps2-an500", "-nographic",
                         "-semihosting"), "newlib"),
    "cortex-m4f": Target("cortex-m4f", "arm-none-eabi-", tuple(CORTEX_M["cortex-m4f"]),
                         ("qemu-system-arm", "-machine", "mps2-an386", "-nographic",
                          "-semihosting"), "newlib"),
    "rv32imafc": Target("rv32imafc", "riscv64-unknown-elf-",
                        ("-march=rv32imafc", "-mabi=ilp32f", "-mcmodel=medany",
                         "--specs=picolibc.specs", "-DSMC_USE_FLOAT"),
                        ("qemu-system-riscv32", "-machine", "virt", *_VIRT_CONSOLE), "picolibc"),
    "rv64gc": Target("rv64gc", "riscv64-unknown-elf-",
                     ("-march=rv64imafdc", "-mabi=lp64d", "-mcmodel=medany",
                      "--specs=picolibc.specs"),
                     ("qemu-system-riscv64", "-machine", "virt", *_VIRT_CONSOLE), "picolibc"),
}


def target_flags(target: str, precision: str) -> list[str]:
    """Compile flags of `target` for `precision`; a double build where there is no double FPU
    is refused."""
    spec = TARGETS[target]
    flags = list(spec.flags)
    if precision == "float" and "-DSMC_USE_FLOAT" not in flags:
        flags.append("-DSMC_USE_FLOAT")
    if precision == "double" and not spec.double_fpu:
        raise ValueError(f"{target} has no double-precision FPU: use the float build")
    return flags


def robot_defines(robot: str) -> list[str]:
    return [f"-DSMC_ROBOT={robot}", f"-DSMC_ROBOT_UPPER={robot.upper()}",
            f'-DSMC_HEADER="{robot}.h"']


# gcc's and ld's diagnostics: FILE:LINE:COL: error: ..., FILE: fatal error: ..., and the
# linker's "FILE:(.text+0x..): undefined reference to ..."
_DIAGNOSTIC = re.compile(r"^(?P<where>[^\s:][^:]*(?::\d+){0,2}|[^\s:][^:]*:\([^)]*\)):"
                         r"\s*(?:fatal )?(?P<kind>error|undefined reference)[: ]\s*(?P<what>.*)$")
MAX_REPORTED = 5  # compiler errors named in the one-line message


def build_errors(output: str) -> list[tuple[str, str]]:
    """(where, what) of each compiler or linker error in `output`, in order, once each."""
    seen: list[tuple[str, str]] = []
    for line in output.splitlines():
        m = _DIAGNOSTIC.match(line.strip())
        if m:
            what = m["what"] if m["kind"] == "error" else f"undefined reference {m['what']}"
            if (m["where"], what) not in seen:
                seen.append((m["where"], what))
    return seen


def run_build(cmd: list[str], what: str, cwd: Path | None = None,
              remap: Callable[[str], str] | None = None) -> str:
    """Run one compiler, linker or CMake command; its output. A failure is a ModelError that
    names the first error's file and line and quotes up to MAX_REPORTED errors (a law's C that
    does not build, a full disk, a missing toolchain) instead of a traceback with the whole
    command line."""
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd,
                              env={**os.environ, "LC_ALL": "C"})  # plain ASCII quotes
    except OSError as exc:  # the compiler itself cannot be started
        raise ModelError(cmd[0], "(toolchain)", f"cannot run it for {what}: "
                         f"{exc.strerror or exc} (run ./setup.sh)") from None
    if proc.returncode == 0:
        return proc.stdout
    output = proc.stdout + "\n" + proc.stderr
    errors = build_errors(output)
    if remap is not None:
        errors = [(remap(w), t) for w, t in errors]
    if errors:
        where = errors[0][0]
        said = "; ".join(f"{w}: {t}" if k else t for k, (w, t) in enumerate(errors[:MAX_REPORTED]))
        more = f" (and {len(errors) - MAX_REPORTED} more)" if len(errors) > MAX_REPORTED else ""
        raise ModelError(where, "(build)", f"{what} does not build: {said}{more}")
    tail = [ln.strip() for ln in output.splitlines() if ln.strip()][-3:]
    raise ModelError(cmd[0], "(build)", f"{what} failed with exit code {proc.returncode}"
                     + (f": {' / '.join(tail)}" if tail else ""))


def check_law_build(files: dict[str, str], law_lines: dict[str, dict[int, tuple[str, int]]],
                    robot: str) -> None:
    """Compile the generated controller as firmware would (the project's warnings, double and
    float) before anything is written, so a law's C that does not build is refused by
    `generate` with its step.c's file and line (law_lines: codegen/generate.py), not found by
    verify. Only the controller source is compiled: the kernels are smcgen's own."""
    import tempfile

    name = f"{robot}_controller.c"
    lines = law_lines.get(name, {})

    def remap(where: str) -> str:
        file, _, rest = where.partition(":")
        number, _, col = rest.partition(":")
        if Path(file).name == name and number.isdigit() and int(number) in lines:
            source, line = lines[int(number)]
            return f"{source}:{line}" + (f":{col}" if col else "")
        return Path(file).name if Path(file).name in files else where

    with tempfile.TemporaryDirectory(prefix="smcgen-law-") as tmp:
        for f, text in files.items():
            if f.endswith((".c", ".h")):
                (Path(tmp) / f).write_text(text)
        for flags, label in (([], "double"), (["-DSMC_USE_FLOAT", "-Wdouble-promotion"], "float")):
            obj = Path(tmp) / f"controller_{label}.o"
            run_build([shutil.which("gcc") or "gcc", *STRICT_C, "-O2", *flags, "-c",
                       str(Path(tmp) / name), "-o", str(obj), f"-I{tmp}"],
                      f"the controller with its laws ({label})", remap=remap)
            check_promise(obj, robot, label)


# What the generated controller may call: its own kernels, <math.h>, and the block copies a
# compiler emits for struct assignments. Anything else (malloc, printf) breaks the header's
# promise of "only <math.h>, no heap".
_MATH = ("acos", "asin", "atan", "atan2", "cos", "sin", "tan", "acosh", "asinh", "atanh", "cosh",
         "sinh", "tanh", "exp", "exp2", "expm1", "log", "log10", "log1p", "log2", "cbrt", "fabs",
         "hypot", "pow", "sqrt", "ceil", "floor", "fmod", "round", "trunc", "lround", "fmin",
         "fmax", "fma", "copysign", "nextafter")
MATH_H = frozenset(f + s for f in _MATH for s in ("", "f"))
COMPILER_CALLS = frozenset({"memcpy", "memset", "memmove"})
WRITABLE = frozenset("BbDdCGgSsVv")  # nm -P symbol types of writable storage


def check_promise(obj: Path, robot: str, label: str) -> None:
    """The header promises no writable globals and no heap, only <math.h>: checked on the
    object a law's C becomes (its symbols), not on the template, since a law's step.c can add
    a `static` counter or `#include <stdlib.h>` and call malloc."""
    listing = subprocess.run(["nm", "-P", str(obj)], capture_output=True, text=True,
                             env={**os.environ, "LC_ALL": "C"})
    if listing.returncode != 0:
        raise ModelError("nm", "(toolchain)", f"cannot list the controller's symbols: "
                         f"{listing.stderr.strip()} (run ./setup.sh)")
    writable, calls = [], []
    for line in listing.stdout.splitlines():
        parts = line.split()
        if len(parts) < 2:
            continue
        symbol, kind = parts[0], parts[1]
        if kind in WRITABLE:
            writable.append(symbol)
        elif kind == "U" and not (symbol.startswith(f"{robot}_") or symbol in MATH_H
                                  or symbol in COMPILER_CALLS):
            calls.append(symbol)
    where = f"{robot}_controller.c ({label})"
    if writable:
        raise ModelError(where, "(laws)", f"holds writable data ({', '.join(sorted(writable))}):"
                         " the generated controller promises no writable globals or statics "
                         "(keep a law's memory in the state: LawMemory)")
    if calls:
        raise ModelError(where, "(laws)", f"calls {', '.join(sorted(calls))}: the generated "
                         "controller promises only <math.h>, no heap and no I/O")


def compile_objects(robot: str, out: Path, cc: str = "gcc", flags: tuple[str, ...] = ("-O2",),
                    generated: Path | None = None) -> list[Path]:
    """Compile every generated source of `robot` into out/; returns the object files."""
    src_dir = generated or default_generated(robot)
    out.mkdir(parents=True, exist_ok=True)
    objs = []
    for src in sorted(src_dir.glob("*.c")):
        obj = out / f"{src.stem}.o"
        run_build([cc, *STRICT_C, *flags, "-c", str(src), "-o", str(obj), f"-I{src_dir}"],
                  f"{src.name} ({cc} {' '.join(flags)})")
        objs.append(obj)
    return objs


def size_of(objs: list[Path], tool: str = "arm-none-eabi-size") -> dict[str, int]:
    """Sum of .text/.data/.bss over objects (Berkeley format)."""
    out = subprocess.run([tool, "-t", *map(str, objs)], check=True, capture_output=True,
                         text=True).stdout.splitlines()
    text, data, bss = (int(x) for x in out[-1].split()[:3])
    return {"text": text, "data": data, "bss": bss}


# The definitions Pinocchio's CMake config exports, for a translation unit of ours that includes
# its headers (its joint variant needs the larger MPL limits).
PINOCCHIO_DEFINES = ("-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
                     "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
                     "-DBOOST_FUSION_INVOKE_MAX_ARITY=12")


def cmeel_prefix() -> Path:
    """Where the `pin` wheel keeps Pinocchio's headers and libraries."""
    return Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"

