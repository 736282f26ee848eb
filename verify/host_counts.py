"""Counts that no machine's load changes: instructions per call and FP arithmetic per kernel.

Times move with the machine and its load; these do not. Two counters, both exact:

- valgrind's callgrind runs the bench harness in its count mode (`bench_main MODEL 0 0 count
  NAME CALLS`) with collection on inside `count_calls` only, so a candidate's figures are the
  instructions executed (Ir) and the data reads and writes (Dr, Dw) of CALLS calls, less those
  of the "empty" candidate (the loop and the std::function call alone), per call;
- objdump reads a straight-line kernel's object (ctrl_dyn and the generated peers have no loops,
  so what the object holds is what a call executes): its FP arithmetic instructions, an FMA
  counted as two flops, and its instructions with a memory operand, of which those that load a
  literal (rip-relative) and those on the stack (spills and their reloads); the rest read the
  inputs and write the outputs.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

CALLS = 256  # a multiple of the harness's 64 states: every state counted equally

# AT&T mnemonics of scalar and packed double/single FP arithmetic (SSE and VEX encodings)
_ARITH = re.compile(r"^v?(add|sub|mul|div|sqrt|min|max)(sd|pd|ss|ps)$")
_FMA = re.compile(r"^vf(n?)m(add|sub)(132|213|231)(sd|pd|ss|ps)$")
_PACKED = re.compile(r"(pd|ps)$")


def callgrind_available() -> bool:
    return shutil.which("valgrind") is not None


def _callgrind(exe: Path, model_file: Path, name: str, out: Path) -> dict[str, int]:
    subprocess.run(["valgrind", "--tool=callgrind", "--cache-sim=yes",
                    "--toggle-collect=count_calls*", f"--callgrind-out-file={out}",
                    str(exe), str(model_file), "0", "0", "count", name, str(CALLS)],
                   check=True, capture_output=True)
    events: list[str] = []
    for line in out.read_text().splitlines():
        if line.startswith("events:"):
            events = line.split()[1:]
        elif line.startswith(("summary:", "totals:")):
            return dict(zip(events, (int(v) for v in line.split()[1:]), strict=False))
    raise RuntimeError(f"callgrind wrote no totals to {out}")


def per_call(exe: Path, model_file: Path, names: list[str], work: Path) -> dict[str, dict]:
    """Instructions, data reads and data writes per call of each candidate, exactly."""
    work.mkdir(parents=True, exist_ok=True)
    empty = _callgrind(exe, model_file, "empty", work / "empty.out")
    counts = {}
    for name in names:
        c = _callgrind(exe, model_file, name, work / f"{name}.out")
        counts[name] = {k: (c.get(k, 0) - empty.get(k, 0)) / CALLS for k in ("Ir", "Dr", "Dw")}
    return counts


def object_ops(obj: Path) -> dict[str, int]:
    """FP arithmetic of a straight-line object: flops (FMA 2, packed by its lanes) and mix."""
    text = subprocess.run(["objdump", "-d", "--no-show-raw-insn", str(obj)], check=True,
                          capture_output=True, text=True).stdout
    flops = arith = memory = constants = stack = total = 0
    for line in text.splitlines():
        parts = line.split("\t")
        if len(parts) < 2 or not parts[0].strip().endswith(":"):
            continue
        fields = parts[1].split(None, 1)
        if not fields:
            continue
        mnemonic, operands = fields[0], fields[1] if len(fields) > 1 else ""
        total += 1
        memory += "(%" in operands
        constants += "(%rip)" in operands  # a literal loaded from .rodata
        stack += "(%rsp)" in operands or "(%rbp)" in operands  # a spill or its reload
        lanes = 1
        if _PACKED.search(mnemonic):  # 128 or 256 bits of doubles (pd) or floats (ps)
            lanes = (4 if "%ymm" in operands else 2) * (2 if mnemonic.endswith("ps") else 1)
        if _FMA.match(mnemonic):
            arith += 1
            flops += 2 * lanes
        elif _ARITH.match(mnemonic):
            arith += 1
            flops += lanes
    return {"instructions": total, "fp_arithmetic": arith, "flops": flops,
            "memory_operand": memory, "constant_operand": constants, "stack_operand": stack}
