"""Every law of a generated controller stepped under ASan + UBSan (runtime_c/sanitize/).

verify's other checks compare the C with the reference; a law that reads one past an array (a
local, or a struct member) can still match it, since what lies there is often the right
magnitude, and neither gcc nor clang warns. Built with -fsanitize=address,undefined and no
recovery, such a read ends the run with the sanitizer's report, which this check quotes."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from smcgen.bindings.toolchain import robot_defines
from smcgen.derive.robot import RobotModel

from smcgen.paths import cache_part, runtime_dir

RUNS, STEPS = 24, 400  # every law about equally often (runs cycle through them), 2 estimators
# -O0: the build is what costs (4 s against 10 at -O1 for ETS-MARSE), the run is 0.3 s
FLAGS = ["-g", "-O0", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
         "-fno-sanitize-recover=all"]


@dataclass(frozen=True)
class Outcome:
    passed: bool | None  # None: no sanitizer runtime here (said, not failed)
    text: str  # the harness's line, or the sanitizer's first report line


def compiler() -> str | None:
    return shutil.which("gcc") or shutil.which("clang")


def _limits(model: RobotModel) -> list[str]:
    def c_array(values) -> str:
        return "{" + ", ".join(repr(float(v)) for v in values) + "}"

    return [f"-DSMC_Q_MIN={c_array(model.q_min)}", f"-DSMC_Q_MAX={c_array(model.q_max)}"]


def _sources(model: RobotModel, generated: Path) -> list[Path]:
    """The controller and the kernels it calls (codegen's controller profile), not the
    analysis kernels: a third of the folder's C for ETS-MARSE."""
    from smcgen.codegen.generate import controller_kernels

    names = [f"{model.name}_controller.c", *(f"{model.name}_{k}.c"
                                              for k in controller_kernels(model))]
    return [generated / n for n in names if (generated / n).is_file()]


def _digest(cc: str, sources: list[Path], generated: Path, flags: list[str]) -> str:
    """What the executable is built from: compiler, flags and every source's bytes."""
    h = hashlib.sha256("\0".join([cc, *flags]).encode())
    harness = runtime_dir() / "sanitize" / "sanitized_steps.c"
    for path in [harness, runtime_dir() / "include" / "smc_robot.h", *sources,
                 *sorted(generated.glob("*.h"))]:
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:16]


def run_sanitized(model: RobotModel, generated: Path) -> Outcome:
    """Build the harness against `generated` with the sanitizers (once per content: the
    executable is cached by the digest of what it is built from) and run it."""
    cc = compiler()
    if cc is None:
        return Outcome(None, "no C compiler on PATH")
    flags = [*FLAGS, "-std=c99", *robot_defines(model.name), *_limits(model)]
    folder = cache_part("build") / "sanitize"
    folder.mkdir(parents=True, exist_ok=True)
    sources = _sources(model, generated)
    exe = folder / f"{model.name}-{_digest(cc, sources, generated, flags)}"
    if not exe.is_file():
        with tempfile.TemporaryDirectory(dir=folder, prefix="build-") as tmp:
            built = Path(tmp) / "sanitized_steps"
            build = subprocess.run(
                [cc, *flags, f"-I{generated}", f"-I{runtime_dir() / 'include'}",
                 str(runtime_dir() / "sanitize" / "sanitized_steps.c"),
                 *map(str, sources), "-lm", "-o", str(built)],
                capture_output=True, text=True, env={**os.environ, "LC_ALL": "C"})
            if build.returncode != 0:
                err = build.stderr.lower()
                if "asan" in err or "ubsan" in err or "sanitizer" in err:
                    return Outcome(None, f"{cc} has no sanitizer runtime here")
                return Outcome(False, "the sanitized build failed: "
                               + " / ".join(build.stderr.strip().splitlines()[-3:]))
            os.replace(built, exe)  # whole or not at all: a concurrent verify builds its own
    run = subprocess.run([str(exe), str(RUNS), str(STEPS)], capture_output=True, text=True,
                         timeout=600, env={**os.environ, "ASAN_OPTIONS": "detect_leaks=0",
                                           "UBSAN_OPTIONS": "print_stacktrace=1"})
    if run.returncode == 0:
        return Outcome(True, run.stdout.strip())
    report = [ln.strip() for ln in run.stderr.splitlines()
              if "ERROR: AddressSanitizer" in ln or "runtime error:" in ln or ln.startswith("run ")]
    return Outcome(False, report[0] if report else f"exit code {run.returncode}: "
                   + " / ".join(run.stderr.strip().splitlines()[-3:]))
