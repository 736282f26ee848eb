"""The exercise of section 4.2 as a desired trajectory smooth up to jerk.

Two joints move together from a start posture away from the q = 0 singularity, each out and
back twice; every stroke follows the septic rest-to-rest profile
s(x) = 35 x^4 - 84 x^5 + 70 x^6 - 20 x^7, whose velocity, acceleration and jerk vanish at both
ends, so q_d, qd_d, qdd_d and qddd_d are all continuous (the law needs qddd_d).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from smcgen.derive.model import RobotModel

DEG = np.pi / 180


def septic(x: np.ndarray) -> tuple[np.ndarray, ...]:
    """s, s', s'', s''' on x in [0, 1] (clipped outside)."""
    x = np.clip(x, 0.0, 1.0)
    s = x**4 * (35 - 84 * x + 70 * x**2 - 20 * x**3)
    ds = x**3 * (140 - 420 * x + 420 * x**2 - 140 * x**3)
    dds = x**2 * (420 - 1680 * x + 2100 * x**2 - 840 * x**3)
    ddds = x * (840 - 5040 * x + 8400 * x**2 - 4200 * x**3)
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


def exercise_for(model: RobotModel) -> Exercise:
    if model.name == "ets_marse":
        # Shoulder internal/external rotation (joint 3) -30..+30 deg and elbow flexion (joint 4)
        # 30..90 deg, arm raised 40 deg (joint 2) and abducted 20 deg (joint 1).
        start = np.array([20, 40, -30, 30, 0, 0, 0]) * DEG
        return Exercise(start=start, joints=(3, 2), labels=("elbow flexion/extension",
                        "shoulder internal/external rotation"), amplitude=np.array([60, 60]) * DEG,
                        stroke=3.0, repetitions=2, rest=0.5)
    mid = 0.5 * (model.q_min + model.q_max)
    span = model.q_max - model.q_min
    # Two revolute joints after the first (errors are reported in degrees): a prismatic joint
    # is held, so the Stanford arm exercises its shoulder and its wrist roll.
    revolute = [i for i, j in enumerate(model.joints) if not j.prismatic] or [0]
    joints = tuple(revolute[1:3]) if len(revolute) > 2 else (revolute[0],)
    amp = np.array([min(30 * DEG, 0.4 * span[j]) for j in joints])
    start = mid.copy()
    for j, a in zip(joints, amp, strict=True):
        start[j] = mid[j] - a / 2
    return Exercise(start=start, joints=joints, labels=tuple(f"joint {j + 1}" for j in joints),
                    amplitude=amp, stroke=3.0, repetitions=2, rest=0.5)
