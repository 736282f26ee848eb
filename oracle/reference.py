"""The independent Python reference of the controller: equations (5)-(16) in plain numpy.

Written from the paper and docs/design.md, not from the C. Every model quantity comes from
Pinocchio (M0 from crba, G0 from computeGeneralizedGravity, df/dt from computeABADerivatives),
never from the CasADi expressions, and the low-pass filter is discretised by scipy rather than
python-control, so a mistake in either tool chain shows up as a disagreement.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.signal import cont2discrete
from smcgen.derive.model import RobotModel

from .pinocchio_model import PinocchioDynamics

OK, SATURATED, ERR_NONFINITE, ERR_NUMERIC, ERR_TIMEOUT = 0, 1, -1, -5, -6


@dataclass(frozen=True)
class Gains:
    phi: np.ndarray
    lam: np.ndarray
    k: np.ndarray
    beta: np.ndarray
    tau_max: np.ndarray
    td: float
    lowpass_hz: float
    lowpass_zeta: float
    estimator: str  # "backward" | "lowpass"
    law: str  # "nsotsmc" | "sosmc"
    max_missed: int  # refused samples in a row before the controller faults out

    @staticmethod
    def from_model(model: RobotModel, law: str = "nsotsmc", estimator: str | None = None) -> Gains:
        c = model.controller
        return Gains(phi=c.phi, lam=c.lam, k=c.k, beta=c.beta, tau_max=model.tau_max,
                     td=c.sample_time, lowpass_hz=c.lowpass_cutoff_hz,
                     lowpass_zeta=c.lowpass_damping, estimator=estimator or c.estimator, law=law,
                     max_missed=c.max_missed)


class LowPass:
    """F(s) = wc^2/(s^2 + 2 zeta wc s + wc^2), bilinear, vectorised over joints."""

    def __init__(self, cutoff_hz: float, damping: float, td: float) -> None:
        wc = 2 * np.pi * cutoff_hz
        A = np.array([[0.0, 1.0], [-wc**2, -2 * damping * wc]])
        B = np.array([[0.0], [wc**2]])
        Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, np.array([[1.0, 0.0]]), np.zeros((1, 1))), td,
                                          method="bilinear")
        self.A, self.B, self.C, self.D = Ad, Bd.ravel(), Cd.ravel(), float(Dd[0, 0])

    def __call__(self, s: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """s: (n, 2) states, u: (n,) inputs -> (outputs, next states)."""
        y = s @ self.C + self.D * u
        return y, s @ self.A.T + np.outer(u, self.B)


@dataclass
class Memory:
    """Everything the controller remembers between samples."""

    q_prev: np.ndarray
    vraw_prev: np.ndarray
    filt_v: np.ndarray  # (n, 2)
    filt_a: np.ndarray
    filt_known: np.ndarray
    a_prev: np.ndarray
    dp_prev: np.ndarray  # df/dt + dU at k-1 (as applied)
    dp_prev2: np.ndarray
    u: np.ndarray  # integrated U = M0^-1 tau (as applied)
    tau: np.ndarray
    dh_hat: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rho: np.ndarray = field(default_factory=lambda: np.zeros(0))
    missed: int = 0  # samples refused since the last valid one


def sig(x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """sig(x)^a = |x|^a sign(x): real for negative x (the paper's [x]^a)."""
    return np.abs(x) ** a * np.sign(x)


class ReferenceController:
    def __init__(self, model: RobotModel, dyn: PinocchioDynamics, gains: Gains) -> None:
        self.model, self.dyn, self.g = model, dyn, gains
        self.lowpass = LowPass(gains.lowpass_hz, gains.lowpass_zeta, gains.td)
        self.mem: Memory | None = None
        self.faulted = False

    def set_gains(self, gains: Gains) -> None:
        """New gains between samples, U and the memory kept (the filter follows td)."""
        self.g = gains
        self.lowpass = LowPass(gains.lowpass_hz, gains.lowpass_zeta, gains.td)

    def init(self, q0: np.ndarray) -> int:
        """At rest at q0, U0 = M0^-1 G0: the first torque holds the arm (docs/design.md)."""
        n = self.model.n
        self.faulted = False
        tau = np.clip(self.dyn.G(q0), -self.g.tau_max, self.g.tau_max)
        z = np.zeros(n)
        self.mem = Memory(q_prev=q0.copy(), vraw_prev=z.copy(), filt_v=np.zeros((n, 2)),
                          filt_a=np.zeros((n, 2)), filt_known=np.zeros((n, 2)), a_prev=z.copy(),
                          dp_prev=z.copy(), dp_prev2=z.copy(),
                          u=np.linalg.solve(self.dyn.M(q0), tau), tau=tau, dh_hat=z.copy(),
                          rho=z.copy())
        return SATURATED if np.any(tau != self.dyn.G(q0)) else OK

    def step(self, q: np.ndarray, ref: tuple[np.ndarray, ...],
             qd: np.ndarray | None = None) -> tuple[int, np.ndarray]:
        m, g = self.mem, self.g
        assert m is not None, "init first"
        q_d, qd_d, qdd_d, qddd_d = ref
        if self.faulted:
            return ERR_TIMEOUT, np.zeros(self.model.n)
        inputs = [q, *ref] + ([qd] if qd is not None else [])
        if not all(np.all(np.isfinite(x)) for x in inputs):
            return self._refuse(ERR_NONFINITE)
        gap = g.td * (m.missed + 1)

        # Estimates: velocity and acceleration by backward differences, optionally low-passed.
        vraw = qd if qd is not None else (q - m.q_prev) / gap
        araw = (vraw - m.vraw_prev) / gap
        # What the estimator makes of the known acceleration change df/dt + dU (see (14)).
        known = m.dp_prev if qd is not None else 0.5 * (m.dp_prev + m.dp_prev2)
        filt = (m.filt_v, m.filt_a, m.filt_known)
        if g.estimator == "lowpass":
            (v, fv), (a, fa), (known, fk) = (self.lowpass(s, x) for s, x in
                                             zip(filt, (vraw, araw, known), strict=True))
            filt = (fv, fa, fk)
        else:
            v, a = vraw, araw

        # (14): dH_hat = qddd(t - td) - df/dt(t - td) - dU(t - td), td qddd(t - td) = a(k) - a(k-1).
        dh = (a - m.a_prev) / gap - known

        e, de, dde = q - q_d, v - qd_d, a - qdd_d
        mu1 = de + g.lam * e  # (5)
        mu2 = dde + g.lam * de  # (6)
        dfdt = self.dyn.dfdt(q, v, a)
        if g.law == "nsotsmc":
            rho = mu1 + g.phi * sig(mu2, g.beta)  # (9)
            du = (-dfdt - dh + qddd_d - g.lam * dde
                  - sig(mu2, 2 - g.beta) / (g.beta * g.phi) - g.k * np.sign(rho))  # (16)
        else:  # conventional SOSMC: linear surface, no TDE
            rho = mu1 + g.phi * mu2
            dh = np.zeros_like(dh)
            du = -dfdt + qddd_d - g.lam * dde - mu2 / g.phi - g.k * np.sign(rho)

        u = m.u + g.td * du  # the integral of dU that makes tau continuous
        M = self.dyn.M(q)
        tau = M @ u
        tau_sat = np.clip(tau, -g.tau_max, g.tau_max)
        saturated = bool(np.any(tau_sat != tau))
        if saturated:  # anti-windup: U and the TDE memory follow the applied torque
            u = np.linalg.solve(M, tau_sat)
        if not (np.all(np.isfinite(tau_sat)) and np.all(np.isfinite(u))):
            return self._refuse(ERR_NUMERIC)

        self.mem = replace(m, q_prev=q.copy(), vraw_prev=vraw.copy(), filt_v=filt[0],
                           filt_a=filt[1], filt_known=filt[2], a_prev=a.copy(),
                           dp_prev=dfdt + (u - m.u) / g.td, dp_prev2=m.dp_prev.copy(), u=u,
                           tau=tau_sat, dh_hat=dh, rho=rho, missed=0)
        return (SATURATED if saturated else OK), tau_sat.copy()

    def _refuse(self, status: int) -> tuple[int, np.ndarray]:
        """A refused sample is counted (the next differences span the gap) and holds the last
        torque; more than max_missed in a row fault out with zero torque until init."""
        m = self.mem
        assert m is not None
        m.missed += 1
        if m.missed > self.g.max_missed:
            self.faulted = True
            return ERR_TIMEOUT, np.zeros(self.model.n)
        return status, m.tau.copy()
