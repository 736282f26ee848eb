"""N-SSOTSMC + TDE: Brahmi et al., equations (5)-(16).

With e = q - q_d (and its derivatives from the estimator):
  mu1 = de + Lambda e (5),  mu2 = dde + Lambda de (6),  rho = mu1 + phi sig(mu2)^beta (9)
  dU = -df/dt - dH + qddd_d - Lambda dde - (1/beta) phi^-1 sig(mu2)^(2-beta) - K sign(rho) (16)
"""

from __future__ import annotations

import numpy as np
from smcgen.laws import Gain, Law, LawInput, LawOutput

PHI = Gain("phi", "s^(beta-1)", "varphi of (9)")
LAMBDA = Gain("lambda", "1/s", "Lambda of (5)")
K = Gain("k", "rad/s^3", "switching gain K of (11)")
BETA = Gain("beta", "1", "exponent of (9)", low=1.0, high=2.0)


def sig(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """sig(x)^p = |x|^p sign(x): real for negative x (the paper's [x]^p)."""
    return np.abs(x) ** p * np.sign(x)


def reference(x: LawInput) -> LawOutput:
    g = x.gains
    q_d, qd_d, qdd_d, qddd_d = x.ref
    e, de, dde = x.q - q_d, x.v - qd_d, x.a - qdd_d
    mu1 = de + g["lambda"] * e  # (5)
    mu2 = dde + g["lambda"] * de  # (6)
    rho = mu1 + g["phi"] * sig(mu2, g["beta"])  # (9)
    du = (-x.dyn.dfdt(x.q, x.v, x.a) - x.dh + qddd_d - g["lambda"] * dde
          - sig(mu2, 2 - g["beta"]) / (g["beta"] * g["phi"]) - g["k"] * np.sign(rho))  # (16)
    return LawOutput(out=du, rho=rho, dh=x.dh)


LAW = Law(name="nsotsmc", code=0, title="N-SSOTSMC + TDE, equations (5)-(16)", kind="rate",
          gains=(PHI, LAMBDA, K, BETA), kernels=(), reference=reference, switching="k",
          spread=("phi", "lambda", "k"), role="proposed", label="N-SSOTSMC",
          color="tab:blue", helpers=("sign_of",))
