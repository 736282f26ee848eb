"""The exercise of section 4.2 as a desired trajectory smooth up to jerk.

Two joints move together from a start posture away from the q = 0 singularity, each out and
back twice; every stroke follows the septic rest-to-rest profile
s(x) = 35 x^4 - 84 x^5 + 70 x^6 - 20 x^7, whose velocity, acceleration and jerk vanish at both
ends, so q_d, qd_d, qdd_d and qddd_d are all continuous (the law needs qddd_d).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEG = np.pi / 180


def septic(x: np.ndarray) -> tuple[np.ndarray, ...]:
    """s, s', s'', s''' on x in [0, 1] (clipped outside). Powers are written as products: numpy
    may take another path for `x**3` on an array than on a scalar, and the loop and the C plant
    read the same table."""
    x = np.clip(x, 0.0, 1.0)
    x2 = x * x
    x3 = x2 * x
    s = x2 * x2 * (35 - 84 * x + 70 * x2 - 20 * x3)
    ds = x3 * (140 - 420 * x + 420 * x2 - 140 * x3)
    dds = x2 * (420 - 1680 * x + 2100 * x2 - 840 * x3)
    ddds = x * (840 - 5040 * x + 8400 * x2 - 4200 * x3)
    return s, ds, dds, ddds


@dataclass(frozen=True)
class Exercise:
    start: np.ndarray  # rad
    joints: tuple[int, ...]  # exercised joint indices
    labels: tuple[str, ...]
    amplitude: np.ndarray  # rad, per exercised joint
    stroke: float  # s, one way
    repetitions: int
    rest: float  # s at the start

    def describe(self) -> str:
        moves = ", ".join(f"{lab} {np.degrees(a):+.0f} deg" for lab, a in
                          zip(self.labels, self.amplitude, strict=True))
        return (f"{moves}, {self.repetitions} x there and back in {self.stroke:g} s strokes")

    @property
    def duration(self) -> float:
        return self.rest + 2 * self.stroke * self.repetitions + 0.5

    @property
    def peak_velocity(self) -> np.ndarray:
        return self.amplitude * (35 / 16) / self.stroke  # s'(1/2) = 35/16

    def reference(self, t: float) -> tuple[np.ndarray, ...]:
        n = self.start.size
        q, qd, qdd, qddd = self.start.copy(), np.zeros(n), np.zeros(n), np.zeros(n)
        tau = t - self.rest
        if 0 <= tau < 2 * self.stroke * self.repetitions:
            phase, within = divmod(tau, self.stroke)
            x = within / self.stroke
            s, ds, dds, ddds = septic(np.array(x))
            sign = 1.0 if int(phase) % 2 == 0 else -1.0  # out, then back
            base = 0.0 if sign > 0 else 1.0
            for a, j in zip(self.amplitude, self.joints, strict=True):
                q[j] += a * (base + sign * s)
                qd[j] = a * sign * ds / self.stroke
                qdd[j] = a * sign * dds / self.stroke**2
                qddd[j] = a * sign * ddds / self.stroke**3
        return q, qd, qdd, qddd

    def table(self, td: float, steps: int) -> np.ndarray:
        """(steps, 4, n): q_d, qd_d, qdd_d, qddd_d at t = k td, the same numbers `reference` gives
        (the same operations, element-wise; a test holds them equal)."""
        n = self.start.size
        out = np.zeros((steps, 4, n))
        out[:, 0] = self.start
        tau = np.arange(steps) * td - self.rest
        moving = (tau >= 0) & (tau < 2 * self.stroke * self.repetitions)
        phase, within = np.divmod(tau[moving], self.stroke)
        s, ds, dds, ddds = septic(within / self.stroke)
        sign = np.where(phase.astype(int) % 2 == 0, 1.0, -1.0)
        base = np.where(sign > 0, 0.0, 1.0)
        for a, j in zip(self.amplitude, self.joints, strict=True):
            out[moving, 0, j] += a * (base + sign * s)
            out[moving, 1, j] = a * sign * ds / self.stroke
            out[moving, 2, j] = a * sign * dds / self.stroke**2
            out[moving, 3, j] = a * sign * ddds / self.stroke**3
        return out
