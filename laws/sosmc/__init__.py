"""The conventional second-order SMC the paper compares against: a linear surface, no TDE.

  rho = mu1 + phi mu2,  dU = -df/dt + qddd_d - Lambda dde - phi^-1 mu2 - K sign(rho)
(the beta = 1 limit of (9) and (16) without the estimate dH). It shares phi, Lambda and K with
N-SSOTSMC, so the comparison runs both on the same gains.
"""

from __future__ import annotations

import numpy as np
from smcgen.laws import Law, LawInput, LawOutput
from smcgen.laws.nsotsmc import LAMBDA, PHI, K


def reference(x: LawInput) -> LawOutput:
    g = x.gains
    q_d, qd_d, qdd_d, qddd_d = x.ref
    e, de, dde = x.q - q_d, x.v - qd_d, x.a - qdd_d
    mu1 = de + g["lambda"] * e
    mu2 = dde + g["lambda"] * de
    rho = mu1 + g["phi"] * mu2
    du = -x.dyn.dfdt(x.q, x.v, x.a) + qddd_d - g["lambda"] * dde - mu2 / g["phi"] \
        - g["k"] * np.sign(rho)
    return LawOutput(out=du, rho=rho, dh=np.zeros_like(x.dh))


LAW = Law(name="sosmc", code=1, title="conventional SOSMC baseline: beta = 1, no TDE",
          kind="rate", gains=(PHI, LAMBDA, K), kernels=(), reference=reference, switching="k",
          spread=("phi", "lambda", "k"), role="baseline", label="SOSMC", color="tab:orange",
          helpers=("sign_of",))
