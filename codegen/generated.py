"""The files of generated/<robot>/ in memory, as a back end renders them (codegen/c/backend.py)
for the kernels the generator chose (codegen/generate.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Kernel:
    """One kernel as the back end printed it: its source text and what it costs."""

    name: str
    symbol: str
    file: str
    doc: str
    inputs: tuple[str, ...]
    out_size: int
    eigen_out: str  # the C++ wrapper's output type
    body: str
    flops: int
    transcendentals: int
    locals: int
    helper: str = ""  # a static function the kernel calls (the one-column kernel)
    note: str = ""  # how the kernel is built when not from an expression of its own


@dataclass(frozen=True)
class Generated:
    files: dict[str, str]  # file name -> content
    kernels: tuple[Kernel, ...]
    # file name -> {line number (from 1) -> (law's step.c, its line)}: where a law's C landed
    law_lines: dict[str, dict[int, tuple[str, int]]] = field(default_factory=dict)

    @property
    def total_bytes(self) -> int:
        return sum(len(c.encode()) for c in self.files.values())

    def flops(self, name: str) -> int:
        return next(k.flops for k in self.kernels if k.name == name)
