"""Naming and layout choices of the C back end, in one place."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CConfig:
    robot: str  # lowercase C identifier, prefixes every symbol
    # Inside a kernel source, which #defines short names for the header's macros and type
    # (N, R, SIN, ..., real; as the controller does): a third of the bytes of long kernels.
    local: bool = False

    @property
    def prefix(self) -> str:
        return self.robot

    @property
    def upper(self) -> str:
        return self.robot.upper()

    @property
    def real(self) -> str:
        return "real" if self.local else f"{self.robot}_real"

    def macro(self, name: str) -> str:
        return name if self.local else f"{self.upper}_{name}"

    def symbol(self, name: str) -> str:
        return f"{self.robot}_{name}"
