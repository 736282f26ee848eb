"""The generated controller on Cortex-M: cross-compiled with Debian's gcc-arm-none-eabi and run
under QEMU's MPS2 boards (semihosting prints the torques), compared with the host's."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
from smcgen.bindings.toolchain import CORTEX_M, compile_objects, robot_defines, size_of

from smcgen.paths import default_generated, runtime_dir

BOARDS = {"cortex-m7": "mps2-an500", "cortex-m4f": "mps2-an386"}


def available() -> bool:
    return all(shutil.which(t) for t in ("arm-none-eabi-gcc", "qemu-system-arm"))


def write_run(path: Path, rows: np.ndarray, law: int) -> None:
    """The recorded run as a C header: rows of q, q_d, qd_d, qdd_d, qddd_d."""
    lines = [f"#define RUN_STEPS {rows.shape[0]}", f"#define RUN_LAW {law}",
             f"static const double run_data[{rows.shape[0]}][{rows.shape[1]}] = {{"]
    lines += ["  {" + ", ".join(repr(float(x)) for x in row) + "}," for row in rows]
    lines.append("};")
    path.write_text("\n".join(lines) + "\n")


def build_replay(robot: str, target: str, run_header: Path, work: Path,
                 precision: str = "double",
                 generated: Path | None = None) -> tuple[Path, dict[str, int]]:
    generated = generated or default_generated(robot)
    cortexm = runtime_dir() / "cortexm"
    flags = list(CORTEX_M[target])
    if precision == "float" and "-DSMC_USE_FLOAT" not in flags:
        flags.append("-DSMC_USE_FLOAT")
    if precision == "double" and "-DSMC_USE_FLOAT" in flags:
        raise ValueError(f"{target} has no double-precision FPU: use the float build")
    objs = compile_objects(robot, work / f"{target}_{precision}", cc="arm-none-eabi-gcc",
                           flags=("-O2", *flags), generated=generated)
    sizes = size_of(objs)
    elf = work / f"replay_{target}_{precision}.elf"
    subprocess.run(["arm-none-eabi-gcc", "-O2", *flags, *robot_defines(robot),
                    f"-I{generated}", f"-I{runtime_dir() / 'include'}",
                    f"-I{run_header.parent}", "--specs=rdimon.specs", "-T",
                    str(cortexm / "mps2.ld"), str(cortexm / "startup.c"),
                    str(cortexm / "replay_test.c"), *map(str, objs), "-lm", "-o", str(elf)],
                   check=True, capture_output=True)
    return elf, sizes


def run_qemu(elf: Path, target: str, timeout: float = 300) -> np.ndarray:
    """Status and torques per step, as printed by the target."""
    proc = subprocess.run(["qemu-system-arm", "-machine", BOARDS[target], "-nographic",
                           "-semihosting", "-kernel", str(elf)], capture_output=True, text=True,
                          timeout=timeout, check=True)
    return np.array([[float(x) for x in line.split()] for line in proc.stdout.splitlines()
                     if line.strip()])
