"""The independent Python reference of the controller: the shared step in plain numpy around
each law's reference step (smcgen.laws; for N-SSOTSMC equations (5)-(16)).

Written from the paper and docs/design.md, not from the C. Every model quantity comes from
Pinocchio (M0 from crba, G0 from computeGeneralizedGravity, df/dt from computeABADerivatives),
never from the CasADi expressions, and the low-pass filter is discretised by scipy rather than
python-control, so a mistake in either tool chain shows up as a disagreement.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.linalg import expm
from scipy.signal import cont2discrete
from smcgen.contract import (
    ANCHOR_FIRST,
    ANCHOR_NONE,
    ANCHOR_NOW,
    ANCHOR_SECOND,
    ERR_NONFINITE,
    ERR_NUMERIC,
    ERR_TIMEOUT,
    OK,
    SATURATED,
)
from smcgen.derive.robot import RobotModel
from smcgen.laws import LawInput, law_set

from .pinocchio_model import PinocchioDynamics


@dataclass(frozen=True)
class Gains:
    values: dict[str, Any]  # the laws' gains by name (smcgen.laws): arrays per joint, floats
    tau_max: np.ndarray
    td: float
    lowpass_hz: float
    lowpass_zeta: float
    estimator: str  # a name of contract.ESTIMATORS
    law: str  # a law of the model's set
    max_missed: int  # refused samples in a row before the controller faults out

    @staticmethod
    def from_model(model: RobotModel, law: str | None = None,
                   estimator: str | None = None) -> Gains:
        c = model.controller
        assert c is not None, "a dynamics-only model has no controller"
        return Gains(values=dict(c.gains), tau_max=model.tau_max, td=c.sample_time,
                     lowpass_hz=c.lowpass_cutoff_hz, lowpass_zeta=c.lowpass_damping,
                     estimator=estimator or c.estimator, law=law or c.laws[0],
                     max_missed=c.max_missed)

    def with_values(self, **values: Any) -> Gains:
        """The same gains with some law gains replaced."""
        return replace(self, values={**self.values, **values})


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


class Approach:
    """The offset the laws' reference carries (docs/design.md, "Start and recovery"): a triple
    pole at p on (offset, its rate, its acceleration), stepped by the matrix exponential of its
    companion matrix (scipy), not by the C's closed form."""

    PEAK = 2 * np.exp(-2.0)  # the largest speed of a decaying position offset, per p |offset|
    TINY = 2.0**-60  # an offset below it is 0

    @staticmethod
    def companion(p: float) -> np.ndarray:
        return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-p**3, -3 * p**2, -3 * p]])

    @classmethod
    def anchor(cls, error: np.ndarray, rate: float, speed: np.ndarray) -> float:
        """The rate from an anchor: approach_rate, lowered where a position offset alone would
        move a joint faster than approach_speed."""
        size = np.abs(error[0])
        moving = cls.PEAK * rate * size > speed
        return float(min(rate, *(speed[moving] / (cls.PEAK * size[moving])))) \
            if np.any(moving) else rate

    @classmethod
    def advance(cls, offset: np.ndarray, rate: float, h: float) -> np.ndarray:
        out = expm(cls.companion(rate) * h) @ offset
        out[np.abs(out) < cls.TINY] = 0.0
        return out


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
    blend: np.ndarray = field(default_factory=lambda: np.zeros(0))  # torque laws' offset
    law_prev: str = ""  # the law that produced tau
    law_mem: dict[str, np.ndarray] = field(default_factory=dict)  # "<law>_<name>": a law's own
    approach: np.ndarray = field(default_factory=lambda: np.zeros((3, 0)))  # offset, rate, acc.
    approach_rate: float = 0.0  # its rate since the last anchor
    anchor: int = ANCHOR_FIRST  # whether the next sample anchors it, and why (ANCHORS)


class ReferenceController:
    """The shared step (estimator, TDE memory, limits, switching) around the laws' own
    reference steps (smcgen.laws), for the model's law set."""

    def __init__(self, model: RobotModel, dyn: PinocchioDynamics, gains: Gains) -> None:
        assert model.controller is not None, "a dynamics-only model has no controller"
        self.model, self.dyn, self.g = model, dyn, gains
        self.laws = {law.name: law for law in law_set(model.controller.laws)}
        # With a rate law in the set, U and the TDE memory follow every applied torque.
        self.tracks_u = any(law.kind == "rate" for law in self.laws.values())
        self.lowpass = LowPass(gains.lowpass_hz, gains.lowpass_zeta, gains.td)
        self.mem: Memory | None = None
        self.faulted = False

    def set_gains(self, gains: Gains) -> None:
        """New gains between samples (the law too), U and the memory kept (the filter
        follows td)."""
        self.g = gains
        self.lowpass = LowPass(gains.lowpass_hz, gains.lowpass_zeta, gains.td)

    def init(self, q0: np.ndarray) -> int:
        """At q0, U0 = M0^-1 G0: the first torque holds the arm; the first two samples difference
        only what they can (the arm may be moving: docs/design.md)."""
        n = self.model.n
        self.faulted = False
        tau = np.clip(self.dyn.G(q0), -self.g.tau_max, self.g.tau_max)
        z = np.zeros(n)
        u = np.linalg.solve(self.dyn.M(q0), tau) if self.tracks_u else z.copy()
        self.mem = Memory(q_prev=q0.copy(), vraw_prev=z.copy(), filt_v=np.zeros((n, 2)),
                          filt_a=np.zeros((n, 2)), filt_known=np.zeros((n, 2)), a_prev=z.copy(),
                          dp_prev=z.copy(), dp_prev2=z.copy(), u=u, tau=tau, dh_hat=z.copy(),
                          rho=z.copy(), blend=z.copy(), law_prev=self.g.law,
                          law_mem={f"{law.name}_{x.name}": z.copy()
                                   for law in self.laws.values() for x in law.memory},
                          approach=np.zeros((3, n)),
                          approach_rate=float(self.g.values["approach_rate"]),
                          anchor=ANCHOR_FIRST)
        return SATURATED if np.any(tau != self.dyn.G(q0)) else OK

    def step(self, q: np.ndarray, ref: tuple[np.ndarray, ...],
             qd: np.ndarray | None = None) -> tuple[int, np.ndarray]:
        m, g = self.mem, self.g
        assert m is not None, "init first"
        if self.faulted:
            return ERR_TIMEOUT, np.zeros(self.model.n)
        inputs = [q, *ref] + ([qd] if qd is not None else [])
        if not all(np.all(np.isfinite(x)) for x in inputs):
            return self._refuse(ERR_NONFINITE)
        gap = g.td * (m.missed + 1)

        # After init or reset no position one period before is known: the first sample
        # differences no velocity, the first two no acceleration (docs/design.md).
        vel_known = qd is not None or m.anchor != ANCHOR_FIRST
        acc_known = m.anchor not in (ANCHOR_FIRST, ANCHOR_SECOND)
        # Estimates: velocity and acceleration by backward differences, optionally low-passed.
        z = np.zeros(self.model.n)
        vraw = qd if qd is not None else ((q - m.q_prev) / gap if vel_known else z)
        araw = (vraw - m.vraw_prev) / gap if acc_known else z
        # What the estimator makes of the known acceleration change df/dt + dU (see (14)).
        known = m.dp_prev if qd is not None else 0.5 * (m.dp_prev + m.dp_prev2)
        filt = (m.filt_v, m.filt_a, m.filt_known)
        if g.estimator == "lowpass":
            if vel_known and not acc_known:  # from its steady state on the first velocity
                filt = (np.column_stack([vraw, z]), m.filt_a, m.filt_known)
            (v, fv), (a, fa), (known, fk) = (self.lowpass(s, x) for s, x in
                                             zip(filt, (vraw, araw, known), strict=True))
            filt = (fv, fa, fk)
        else:
            v, a = vraw, araw

        # (14): dH_hat = qddd(t - td) - df/dt(t - td) - dU(t - td), td qddd(t - td) = a(k) - a(k-1).
        dh = (a - m.a_prev) / gap - known if acc_known else z

        # The approach: the laws track the reference plus an offset that starts at the measured
        # error and decays with a triple pole.
        q_d, qd_d, qdd_d, qddd_d = ref
        if m.anchor != ANCHOR_NONE:
            offset = np.stack([q - q_d, v - qd_d, a - qdd_d])
            rate = Approach.anchor(offset, float(g.values["approach_rate"]),
                                   np.asarray(g.values["approach_speed"]))
            start = (q, v, a)  # the reference plus the offset, without its rounding
        else:
            rate = m.approach_rate
            offset = Approach.advance(m.approach, rate, gap)
            start = (q_d + offset[0], qd_d + offset[1], qdd_d + offset[2])
        tracked = (*start, qddd_d + Approach.companion(rate)[2] @ offset)

        law = self.laws[g.law]
        own = {x.name: m.law_mem[f"{law.name}_{x.name}"] for x in law.memory}
        res = law.reference(LawInput(q=q, v=v, a=a, ref=tracked, dh=dh, gains=g.values,
                                     td=g.td, dyn=self.dyn, mem=own))
        law_mem = {**m.law_mem, **{f"{law.name}_{k}": np.asarray(x, dtype=float)
                                   for k, x in res.mem.items()}}
        M = self.dyn.M(q) if law.kind == "rate" or self.tracks_u else None
        if law.kind == "rate":
            u = m.u + g.td * res.out  # the integral of dU that makes tau continuous
            blend = m.blend  # a torque law's offset: left as it was
            tau = M @ u
        else:  # from the applied torque: the offset decays with blend_time
            keep = g.values["blend_time"] / (g.values["blend_time"] + g.td)
            blend = (m.tau - res.out if g.law != m.law_prev else m.blend) * keep
            tau = res.out + blend
            u = m.u
        tau_sat = np.clip(tau, -g.tau_max, g.tau_max)
        saturated = bool(np.any(tau_sat != tau))
        if self.tracks_u and (saturated or law.kind == "torque"):
            u = np.linalg.solve(M, tau_sat)  # U and the TDE memory follow the applied torque
        if not (np.all(np.isfinite(tau_sat)) and np.all(np.isfinite(u))
                and np.all(np.isfinite(blend))
                and all(np.all(np.isfinite(x)) for x in law_mem.values())
                and np.all(np.isfinite(offset)) and np.isfinite(rate)):
            return self._refuse(ERR_NUMERIC)
        dp_prev = (self.dyn.dfdt(q, v, a) + (u - m.u) / g.td) if self.tracks_u else m.dp_prev

        self.mem = replace(m, q_prev=q.copy(), vraw_prev=vraw.copy(), filt_v=filt[0],
                           filt_a=filt[1], filt_known=filt[2], a_prev=a.copy(),
                           dp_prev=dp_prev, dp_prev2=m.dp_prev.copy(), u=u,
                           tau=tau_sat, dh_hat=res.dh, rho=res.rho, missed=0, blend=blend,
                           law_prev=g.law, law_mem=law_mem, approach=offset,
                           approach_rate=rate,
                           anchor=ANCHOR_SECOND if not vel_known else ANCHOR_NOW
                           if (saturated and law.kind == "rate") or not law.tracks
                           else ANCHOR_NONE)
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
