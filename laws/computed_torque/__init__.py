"""Computed torque (inverse dynamics with PD), the textbook reference of every control paper:

  tau = M0(q) (qdd_d - Kd de - Kp e) + C0(q, v) v + G0(q),   Kp = wn^2,  Kd = 2 zeta wn

per joint, with e = q - q_d and v the estimator's velocity. On the nominal model the error
obeys e'' + 2 zeta wn e' + wn^2 e = 0: the gains are a natural frequency and a damping ratio.
"""

from __future__ import annotations

from smcgen.laws import Gain, Law, LawInput, LawOutput

WN = Gain("wn", "rad/s", "natural frequency of the error dynamics", default=20.0, high=1e4)
ZETA = Gain("zeta", "1", "damping ratio of the error dynamics", default=1.0, high=100.0)


def reference(x: LawInput) -> LawOutput:
    q_d, qd_d, qdd_d, _ = x.ref
    wn, zeta = x.gains["wn"], x.gains["zeta"]
    e, de = x.q - q_d, x.v - qd_d
    command = qdd_d - 2 * zeta * wn * de - wn * wn * e
    tau = x.dyn.M(x.q) @ command + x.dyn.nle(x.q, x.v)
    return LawOutput(out=tau, rho=0 * tau, dh=0 * tau)


LAW = Law(name="computed_torque", code=2, title="computed torque: M0 (qdd_d - Kd de - Kp e) "
          "+ C0 v + G0", kind="torque", gains=(WN, ZETA), kernels=("M0", "C0qd", "G0"),
          reference=reference, table="computed_torque", label="computed torque",
          color="tab:green")
