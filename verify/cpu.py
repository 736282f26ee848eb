"""What the host CPU is, for benchmarks that state their machine: model, vendor, x86-64 ISA
level, the clock it runs at (measured), and the scalar floating-point operations its ports can
start per cycle, from which a kernel's distance to its FP-port limit follows."""

from __future__ import annotations

import platform
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from smcgen.paths import runtime_dir

# x86-64 micro-architecture levels (the psABI's), by the /proc/cpuinfo flags each adds.
_LEVELS = (
    ("x86-64-v2", {"cx16", "lahf_lm", "popcnt", "sse4_1", "sse4_2", "ssse3"}),
    ("x86-64-v3", {"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave"}),
    ("x86-64-v4", {"avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"}),
)


@dataclass(frozen=True)
class Cpu:
    model: str
    vendor: str
    family: int
    isa: str
    ghz: float | None  # measured under load; None where it cannot be
    scalar_fp_per_cycle: float | None  # scalar double + - * the FP ports start per cycle
    ports: str  # what the figure above assumes

    def fp_limit_ns(self, flops: int) -> float | None:
        """The time `flops` scalar operations take at the FP ports' rate: the kernel's limit."""
        if not (self.ghz and self.scalar_fp_per_cycle):
            return None
        return flops / self.scalar_fp_per_cycle / self.ghz


def _cpuinfo() -> dict[str, str]:
    info: dict[str, str] = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            info.setdefault(key.strip(), value.strip())
    except OSError:
        pass
    return info


def isa_level(flags: set[str]) -> str:
    level = "x86-64-v1"
    for name, needed in _LEVELS:
        if not needed <= flags:
            break
        level = name
    return level


def measured_ghz() -> float | None:
    """Dependent adds per second (runtime_c/bench/clock.c), on x86-64 with gcc."""
    if platform.machine() not in ("x86_64", "AMD64"):
        return None
    with tempfile.TemporaryDirectory(prefix="smcgen-clock-") as tmp:
        exe = Path(tmp) / "clock"
        build = subprocess.run(["gcc", "-O2", str(runtime_dir() / "bench" / "clock.c"), "-o",
                                str(exe)], capture_output=True, check=False)
        if build.returncode != 0:
            return None
        out = subprocess.run([str(exe)], capture_output=True, text=True, check=False).stdout
    try:
        return float(out.split()[0])
    except (IndexError, ValueError):
        return None


def ports(vendor: str, family: int) -> tuple[float | None, str]:
    """Scalar FP operations per cycle at the generated code's -O2 x86-64 baseline (SSE2: no
    FMA), from the vendors' optimisation manuals."""
    if vendor == "GenuineIntel" and family == 6:
        return 2.0, "Intel Core/Xeon since Skylake: add and multiply on ports 0 and 1"
    if vendor == "AuthenticAMD" and family >= 0x17:
        return 4.0, ("AMD Zen: two multiply and two add pipes (the bound assumes a balanced "
                     "mix)")
    return None, "unknown micro-architecture"


def host_cpu(measure: bool = True) -> Cpu:
    info = _cpuinfo()
    vendor = info.get("vendor_id", platform.machine())
    family = int(info.get("cpu family", "0") or 0)
    flags = set(info.get("flags", "").split())
    per_cycle, assumed = ports(vendor, family)
    isa = isa_level(flags) if flags else platform.machine()
    return Cpu(info.get("model name", platform.processor() or "unknown CPU"), vendor, family,
               isa, measured_ghz() if measure else None, per_cycle, assumed)
