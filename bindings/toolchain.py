"""Compiler invocations shared by the benchmark and the Cortex-M builds."""

from __future__ import annotations

import subprocess
import sysconfig
from pathlib import Path

from smcgen.paths import default_generated

STRICT_C = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
CORTEX_M = {
    # Cortex-M7 with the double-precision FPU (e.g. STM32H7, the MPS2-AN500 board in QEMU).
    "cortex-m7": ["-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16", "-mfloat-abi=hard"],
    # Cortex-M4F: single-precision FPU only, so the float build.
    "cortex-m4f": ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard",
                   "-DSMC_USE_FLOAT"],
}


def robot_defines(robot: str) -> list[str]:
    return [f"-DSMC_ROBOT={robot}", f"-DSMC_ROBOT_UPPER={robot.upper()}",
            f'-DSMC_HEADER="{robot}.h"']


def compile_objects(robot: str, out: Path, cc: str = "gcc", flags: tuple[str, ...] = ("-O2",),
                    generated: Path | None = None) -> list[Path]:
    """Compile every generated source of `robot` into out/; returns the object files."""
    src_dir = generated or default_generated(robot)
    out.mkdir(parents=True, exist_ok=True)
    objs = []
    for src in sorted(src_dir.glob("*.c")):
        obj = out / f"{src.stem}.o"
        subprocess.run([cc, *STRICT_C, *flags, "-c", str(src), "-o", str(obj), f"-I{src_dir}"],
                       check=True, capture_output=True)
        objs.append(obj)
    return objs


def size_of(objs: list[Path], tool: str = "arm-none-eabi-size") -> dict[str, int]:
    """Sum of .text/.data/.bss over objects (Berkeley format)."""
    out = subprocess.run([tool, "-t", *map(str, objs)], check=True, capture_output=True,
                         text=True).stdout.splitlines()
    text, data, bss = (int(x) for x in out[-1].split()[:3])
    return {"text": text, "data": data, "bss": bss}


def cmeel_prefix() -> Path:
    """Where the `pin` wheel keeps Pinocchio's headers and libraries."""
    return Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"

