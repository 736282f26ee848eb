"""Teach mode: the arm made transparent so a therapist can move it through an exercise.

  tau = G0(q) + b v + c v / sqrt(v^2 + vc^2) - d (|v| - v_lim) sign(v)  [last term for |v| > v_lim]

gravity compensated, viscous (b) and Coulomb (c) friction compensated with a smooth sign of
width vc (no chatter at rest), and a limiter that adds damping d above the speed v_lim, so a
slip of the therapist's hand cannot fling the arm. The drive limits clamp the sum as for every
law.
"""

from __future__ import annotations

import numpy as np
from smcgen.laws import Gain, Law, LawInput, LawOutput

VISCOUS = Gain("viscous", "N m s/rad", "viscous friction compensated (N s/m prismatic)",
               default=0.0, low_closed=True, high=1e4)
COULOMB = Gain("coulomb", "N m", "Coulomb friction compensated (N prismatic)", default=0.0,
               low_closed=True, high=1e4)
# At least 1e-6: v / sqrt(v^2 + vc^2) is 0/0 at rest once vc^2 underflows (float: vc < 1e-19).
COULOMB_SPEED = Gain("coulomb_speed", "rad/s", "width vc of the smooth sign", default=0.05,
                     low=1e-6, low_closed=True, high=1e3)
SPEED_LIMIT = Gain("speed_limit", "rad/s", "speed above which damping is added", default=1.0,
                   high=1e3)
LIMIT_DAMPING = Gain("limit_damping", "N m s/rad", "damping added above speed_limit",
                     default=5.0, low_closed=True, high=1e4)


def reference(x: LawInput) -> LawOutput:
    g, v = x.gains, x.v
    smooth = v / np.sqrt(v * v + g["coulomb_speed"] ** 2)
    over = np.maximum(np.abs(v) - g["speed_limit"], 0.0)
    tau = x.dyn.G(x.q) + g["viscous"] * v + g["coulomb"] * smooth \
        - g["limit_damping"] * over * np.sign(v)
    return LawOutput(out=tau, rho=0 * tau, dh=0 * tau)


LAW = Law(name="teach", code=3, title="teach mode: gravity and friction compensated, speed "
          "limited", kind="torque", gains=(VISCOUS, COULOMB, COULOMB_SPEED, SPEED_LIMIT,
                                            LIMIT_DAMPING),
          kernels=("G0",), reference=reference, table="teach", tracks=False, label="teach",
          color="tab:gray", helpers=("sign_of",))
