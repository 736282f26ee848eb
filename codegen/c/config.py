"""Naming and layout choices of the C back end, in one place."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CConfig:
    robot: str  # lowercase C identifier, prefixes every symbol

    @property
    def prefix(self) -> str:
        return self.robot

    @property
    def upper(self) -> str:
        return self.robot.upper()

    @property
    def real(self) -> str:
        return f"{self.robot}_real"

    def macro(self, name: str) -> str:
        return f"{self.upper}_{name}"

    def symbol(self, name: str) -> str:
        return f"{self.robot}_{name}"
