"""Classical RK4: the one stepper of the Python plants (the rigid arm in simulate/loop.py, the
arm with its drives in simulate/actuators.py), as the C plant's (runtime_c/sim/closed_loop.c)
steps them, operation for operation, so the two loops agree bit for bit."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

State = tuple[np.ndarray, ...]


def rk4(derivative: Callable[[float, State, np.ndarray], State],
        disturbance: Callable[[float], np.ndarray], x: State, t: float, h: float,
        substeps: int) -> State:
    """`substeps` steps of length h from time t of x' = derivative(t, x, d), x a tuple of
    arrays (positions first), d the disturbance at t: evaluated once per time point of a step
    (its start, middle and end), as the C plant does."""
    for s in range(substeps):
        ts = t + s * h
        d0, dm, d1 = (disturbance(y) for y in (ts, ts + 0.5 * h, ts + h))
        k1 = derivative(ts, x, d0)
        x2 = tuple(a + 0.5 * h * b for a, b in zip(x, k1, strict=True))
        k2 = derivative(ts + 0.5 * h, x2, dm)
        x3 = tuple(a + 0.5 * h * b for a, b in zip(x, k2, strict=True))
        k3 = derivative(ts + 0.5 * h, x3, dm)
        x4 = tuple(a + h * b for a, b in zip(x, k3, strict=True))
        k4 = derivative(ts + h, x4, d1)
        x = tuple(a + (h / 6) * (b + 2 * c + 2 * e + f)
                  for a, b, c, e, f in zip(x, k1, k2, k3, k4, strict=True))
    return x
