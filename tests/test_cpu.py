"""The machine a benchmark states: the x86-64 level from the CPU's flags, the clock measured
under load, and the FP-port limit a kernel's time is judged against."""

from __future__ import annotations

import platform

import pytest
from smcgen.verify.cpu import Cpu, host_cpu, isa_level, ports

V2 = {"cx16", "lahf_lm", "popcnt", "sse4_1", "sse4_2", "ssse3"}
V3 = V2 | {"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave"}
V4 = V3 | {"avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"}


@pytest.mark.parametrize("flags, level", [
    (set(), "x86-64-v1"), (V2, "x86-64-v2"), (V3, "x86-64-v3"), (V4, "x86-64-v4"),
    (V2 | {"avx512f"}, "x86-64-v2"),  # a level needs every flag of the levels below
    (V4 - {"fma"}, "x86-64-v2")])
def test_isa_level_from_flags(flags: set[str], level: str) -> None:
    assert isa_level(flags) == level


def test_ports_by_vendor() -> None:
    assert ports("GenuineIntel", 6)[0] == 2.0
    assert ports("AuthenticAMD", 0x19)[0] == 4.0  # Zen 3/4
    assert ports("SomeOther", 1)[0] is None


def test_fp_limit_is_flops_over_ports_and_clock() -> None:
    cpu = Cpu("x", "GenuineIntel", 6, "x86-64-v3", 2.0, 2.0, "")
    assert cpu.fp_limit_ns(4000) == pytest.approx(1000.0)
    assert Cpu("x", "?", 0, "?", None, 2.0, "").fp_limit_ns(4000) is None


@pytest.mark.skipif(platform.machine() != "x86_64", reason="the clock probe is x86-64 asm")
def test_the_host_clock_is_measured() -> None:
    cpu = host_cpu()
    assert cpu.ghz is not None and 0.3 < cpu.ghz < 8.0
    assert cpu.isa.startswith("x86-64-v")
