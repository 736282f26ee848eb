"""Discrete low-pass differentiator for the controller's velocity and acceleration estimates.

Continuous design: a second-order low-pass G(s) = wc^2 / (s^2 + 2 zeta wc s + wc^2) acting on the
raw velocity (measured, or the backward difference of positions). With states x = (v_f, dv_f/dt)
its outputs are the filtered velocity and acceleration. python-control discretises it with the
Tustin (bilinear) rule at the controller's sampling period: no extra sample of delay, and a
stable, DC-exact filter. The jerk the TDE needs is then the backward difference of the filtered
acceleration, so `td * qddd(k-1) = qdd(k-1) - qdd(k-2)` holds exactly (DESIGN.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np


@dataclass(frozen=True)
class DiscreteFilter:
    A: np.ndarray  # (2, 2)
    B: np.ndarray  # (2,)
    C: np.ndarray  # (2, 2): rows are velocity, acceleration
    D: np.ndarray  # (2,)


def design_lowpass(cutoff_hz: float, damping: float, sample_time: float) -> DiscreteFilter:
    wc = 2.0 * np.pi * cutoff_hz
    A = np.array([[0.0, 1.0], [-wc * wc, -2.0 * damping * wc]])
    B = np.array([[0.0], [wc * wc]])
    C = np.array([[1.0, 0.0], [-wc * wc, -2.0 * damping * wc]])
    D = np.array([[0.0], [wc * wc]])
    sysd = control.c2d(control.ss(A, B, C, D), sample_time, method="tustin")
    return DiscreteFilter(A=np.asarray(sysd.A), B=np.asarray(sysd.B).ravel(),
                          C=np.asarray(sysd.C), D=np.asarray(sysd.D).ravel())
