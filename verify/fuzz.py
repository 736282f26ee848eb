"""libFuzzer on the generated controller and kernels (runtime_c/fuzz/fuzz_step.c)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from smcgen.bindings.runtime import check_generated
from smcgen.bindings.toolchain import robot_defines
from smcgen.derive.robot import RobotModel

from smcgen.paths import default_generated, runtime_dir


def available() -> bool:
    return shutil.which("clang") is not None


def build_fuzzer(model: RobotModel, work: Path, fast_math: bool = False,
                 generated: Path | None = None) -> Path:
    """The fuzzer binary; `fast_math` builds harness and library with -Ofast (the finiteness
    checks must hold there too)."""
    gen = (generated or default_generated(model.name)).resolve()
    check_generated(model, gen)
    limits = [f"-DSMC_FUZZ_Q_MIN={{{', '.join(repr(float(x)) for x in model.q_min)}}}",
              f"-DSMC_FUZZ_Q_MAX={{{', '.join(repr(float(x)) for x in model.q_max)}}}"]
    exe = work / f"fuzz_{model.name}{'_fastmath' if fast_math else ''}"
    opt = ["-Ofast"] if fast_math else ["-O1"]
    subprocess.run(["clang", "-g", *opt, "-fsanitize=fuzzer,address,undefined",
                    "-fno-sanitize-recover=all", *robot_defines(model.name), *limits,
                    f"-I{gen}", f"-I{runtime_dir() / 'include'}",
                    str(runtime_dir() / "fuzz" / "fuzz_step.c"),
                    *map(str, sorted(gen.glob("*.c"))), "-lm", "-o", str(exe)],
                   check=True, capture_output=True)
    return exe


def run_fuzzer(exe: Path, seconds: int, corpus: Path) -> tuple[int, str]:
    """Exit code and libFuzzer's last lines; 0 means no crash, no UB, no property violated.
    Crash, leak and timeout inputs go to `artifacts/` beside the corpus (libFuzzer's default is
    the current folder), and the fuzzer runs there, so nothing lands where the user stands."""
    corpus.mkdir(parents=True, exist_ok=True)
    artifacts = corpus.parent / "artifacts"
    artifacts.mkdir(exist_ok=True)
    proc = subprocess.run([str(exe), str(corpus.resolve()), f"-max_total_time={seconds}",
                           "-max_len=2048", "-print_final_stats=1",
                           f"-artifact_prefix={artifacts.resolve()}/"], capture_output=True,
                          text=True, timeout=seconds + 120, cwd=corpus.parent)
    tail = "\n".join((proc.stdout + proc.stderr).splitlines()[-25:])
    return proc.returncode, tail
