"""The controller's low-pass filter as python-control designs it: the cross-check of the C.

F(s) = wc^2 / (s^2 + 2 zeta wc s + wc^2) filters the raw velocity and the raw acceleration
(backward differences) alike, so both estimates carry the same delay, and the TDE passes its
model terms through the same F (see the controller's comment on (14)). Tustin (bilinear): no
extra sample of delay, stable for every cutoff below Nyquist, exact unit gain at DC.

The generated C discretises F itself, in closed form, from the gains (so td has one owner and
no LAPACK digits reach a generated file); tests compare its coefficients with these.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np


@dataclass(frozen=True)
class DiscreteFilter:
    """s(k+1) = A s(k) + B u(k),  y(k) = C s(k) + D u(k)."""

    A: np.ndarray  # (2, 2)
    B: np.ndarray  # (2,)
    C: np.ndarray  # (2,)
    D: float


def design_lowpass(cutoff_hz: float, damping: float, sample_time: float) -> DiscreteFilter:
    wc = 2.0 * np.pi * cutoff_hz
    A = np.array([[0.0, 1.0], [-wc * wc, -2.0 * damping * wc]])
    B = np.array([[0.0], [wc * wc]])
    C = np.array([[1.0, 0.0]])
    sysd = control.c2d(control.ss(A, B, C, [[0.0]]), sample_time, method="tustin")
    return DiscreteFilter(A=np.asarray(sysd.A), B=np.asarray(sysd.B).ravel(),
                          C=np.asarray(sysd.C).ravel(), D=float(np.asarray(sysd.D)[0, 0]))
