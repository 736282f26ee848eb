"""`smcgen verify`: the generated C against Pinocchio and against the Python reference.

1. every dynamics kernel against Pinocchio at random states within the limits, near-singular
   postures and limit velocities;
2. one controller step, C against the reference, from the same random state and memory;
3. the closed loop: the C controller drives the simulated plant along the exercise while the
   reference is fed the same samples; torques and internal states compared at every step;
4. the float build against double along the same run;
5. the SOSMC baseline the same way as 2 and 3.
"""

from __future__ import annotations

import ctypes
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from smcgen.bindings.runtime import Controller, Library, load, py_name
from smcgen.contract import (
    ANCHOR_FIRST,
    ANCHOR_NONE,
    ANCHOR_NOW,
    ANCHOR_SECOND,
    ESTIMATORS,
    SATURATED,
)
from smcgen.contract import refused as contract_refused
from smcgen.derive.kernels import KERNELS
from smcgen.derive.robot import RobotModel
from smcgen.laws import law_set, registry
from smcgen.oracle.pinocchio_model import PinocchioDynamics, from_model
from smcgen.oracle.reference import Gains, Memory, ReferenceController

KERNEL_TOL = 1e-12  # normwise relative, exact quantities in double
FD_TOL = 1e-6  # dC0/dt against a central difference with step h: error O(h^2) + O(eps/h)
STEP_TOL = 1e-9  # controller torques and states, C against the reference
# Float build, one step from the double controller's state, judged against what the sensor
# already does to the torque: the same step with every position moved by one encoder count.
# A float position carries ~6e-8 of relative rounding (2.4e-7 rad at 4 rad), one count is
# 2 pi / (2000 gear) = 2.6e-5..3.1e-5 rad, and both pass through the same 1/td^2 of the
# second difference, the same TDE and M0, so the float error of the law's continuous part is
# a small, stable fraction of one count's effect (measured 0.001-0.004). The switching term is
# discontinuous: where |rho| is within rounding of 0 the two builds may take opposite signs, a
# jump of td M0 K (sign_f - sign_d) that one count causes just as well; whether a run meets such
# a sample depends on the last bits of the machine's libm. Those jumps are taken out (and
# counted) before the comparison. Judged relative to the torque, with the jumps in, the same
# check read 2.8e-3 on one machine and 2.8e-2 on another for PUMA 560.
FLOAT_TOL = 0.05  # max float error over the run / RMS effect of one encoder count


@dataclass
class Check:
    name: str
    max_abs_err: float
    max_rel_err: float  # the figure judged against tol, in `unit`
    tol: float
    detail: str = ""
    unit: str = "rel"  # what max_rel_err measures: relative error, or the unit it is in

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.max_rel_err) and self.max_rel_err <= self.tol)


@dataclass
class Report:
    model: str
    checks: list[Check] = field(default_factory=list)
    seconds: float = 0.0
    skipped: list[str] = field(default_factory=list)  # a line per check the folder cannot have

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def to_json(self) -> dict[str, Any]:
        return {"model": self.model, "passed": self.passed, "seconds": self.seconds,
                "skipped": self.skipped,
                "checks": [{"name": c.name, "max_abs_err": c.max_abs_err,
                            "max_rel_err": c.max_rel_err, "unit": c.unit, "tol": c.tol,
                            "passed": c.passed,
                            "detail": c.detail} for c in self.checks]}


class _Errors:
    """Max absolute error and max normwise relative error ||got - want|| / ||want||.

    A quantity that vanishes at some state (G0 with the arm hanging straight) has no relative
    error there: the denominator is floored at 1e-3 of the largest ||want|| seen, so such a
    state is judged against the quantity's own scale (its absolute error stays at rounding
    level, ~1e-16 of the scale, where 1e-12 relative to a vanishing value would ask for
    more digits than double has). With KERNEL_TOL that allows 1e-15 of the largest norm,
    4.5 eps: a two-joint arm of 0.55 kg links (example-robot-data's TwoDofs) reads 1.4e-13
    for C0 and 5e-13 for dM0/dt, its errors 4-8 eps of that scale where the values are large."""

    def __init__(self) -> None:
        self.abs = 0.0
        self.pairs: list[tuple[float, float]] = []

    def add(self, got: np.ndarray, want: np.ndarray) -> None:
        diff = np.ravel(got) - np.ravel(want)
        self.abs = max(self.abs, float(np.abs(diff).max()) if diff.size else 0.0)
        err = float(np.linalg.norm(diff))
        self.pairs.append((err if np.isfinite(err) else np.inf, float(np.linalg.norm(want))))

    @property
    def rel(self) -> float:
        return _floored(self.pairs)

    def fail(self) -> None:
        self.pairs.append((np.inf, 1.0))


FLOOR = 1e-3  # of a quantity's largest norm over the states: below it, errors are absolute


# How often a drawn state's next sample anchors, and why (every code, the first samples after
# init among them).
ANCHORS_DRAWN = {ANCHOR_NONE: 0.6, ANCHOR_NOW: 0.2, ANCHOR_FIRST: 0.1, ANCHOR_SECOND: 0.1}


def _floored(pairs: list[tuple[float, float]]) -> float:
    """max err / max(scale, FLOOR * largest scale) over (err, scale) pairs."""
    if not pairs:
        return 0.0
    err, scale = np.array(pairs).T
    floor = FLOOR * scale.max()
    return float(np.max(err / np.maximum(scale, floor if floor > 0 else 1.0)))


class _Residuals:
    """Backward error of a solve M x = -b: max ||M x + b|| / (||M|| ||x|| + ||b||).

    f and df/dt are solutions of systems with M0, so their forward error is bounded by
    cond(M0) times the rounding of any double computation, Pinocchio's included: Kinova's arm
    (cond 1.6e4) reads 1.7e-12 forward against Pinocchio, which is 0.5 cond * eps, the floor of
    both. The residual in Pinocchio's M0 and right-hand side is what a correct solve makes
    small whatever the conditioning (~1e-16), and a wrong one cannot.

    The scale is floored as _Errors floors it, at FLOOR of its largest value over the states:
    where x and b nearly vanish (a light two-joint arm with its elbow almost straight, whose
    Coriolis terms all carry sin q2), the rounding of the terms they are sums of does not, and
    against the state's own scale a correct solve read 2e-13."""

    def __init__(self) -> None:
        self.pairs: list[tuple[float, float]] = []

    def add(self, M: np.ndarray, x: np.ndarray, b: np.ndarray) -> None:
        r = float(np.linalg.norm(M @ x + b))
        scale = float(np.linalg.norm(M, 2) * np.linalg.norm(x) + np.linalg.norm(b))
        self.pairs.append((r if np.isfinite(r) else np.inf, scale))

    @property
    def rel(self) -> float:
        return _floored(self.pairs)


def sample_states(model: RobotModel, count: int, seed: int = 0) -> list[tuple[np.ndarray, ...]]:
    """Random (q, qd, qdd) within the limits, plus near-singular postures and limit velocities."""
    rng = np.random.default_rng(seed)
    n = model.n
    lo, hi, vmax = model.q_min, model.q_max, model.qd_max
    states = [(rng.uniform(lo, hi), rng.uniform(-vmax, vmax), rng.uniform(-20, 20, n))
              for _ in range(count)]
    # Near-singular: joints at (or just off) zero, where axes of a DH chain line up, clipped
    # into the limits; and every joint at a limit.
    for eps in (0.0, 1e-9, 1e-6, 1e-3):
        for j in range(n):
            q = rng.uniform(lo, hi)
            q[j] = np.clip(eps, lo[j], hi[j])
            states.append((q, rng.uniform(-vmax, vmax), rng.uniform(-20, 20, n)))
        states.append((np.clip(np.full(n, eps), lo, hi), rng.uniform(-vmax, vmax),
                       rng.uniform(-20, 20, n)))
    for sign in (-1.0, 1.0):
        for q in (lo, hi):
            states.append((q.copy(), sign * vmax, sign * np.full(n, 20.0)))
        states.append((rng.uniform(lo, hi), sign * vmax, rng.uniform(-20, 20, n)))
    return states


def references(model: RobotModel, pd: PinocchioDynamics, q: np.ndarray, qd: np.ndarray,
               qdd: np.ndarray) -> dict[str, np.ndarray]:
    """Pinocchio's value of every kernel of the registry (derive/kernels.py) at one state, in
    the kernel's output layout; dC0/dt by a central difference of C along (qd, qdd)."""
    M = pd.M(q)
    C = pd.C(q, qd)
    want = {
        "M0": M.ravel(order="F"), "C0": C.ravel(order="F"), "G0": pd.G(q),
        "C0qd": C @ qd, "dM0dt": (C + C.T).ravel(order="F"), "dG0dt": pd.dGdt(q, qd),
        "f": pd.f(q, qd), "dfdt": pd.dfdt(q, qd, qdd),
        "fk": np.concatenate([pd.fk(q, fr).ravel(order="F") for fr in model.frame_names]),
        "J_tool": pd.jacobian(q, model.tool_frame).ravel(order="F"),
    }
    want["ctrl_dyn"] = np.concatenate([want["M0"], want["dfdt"]])
    h = 1e-4 / max(1.0, float(np.linalg.norm(np.concatenate([qd, qdd]))))
    want["dC0dt"] = ((pd.C(q + h * qd, qd + h * qdd) - pd.C(q - h * qd, qd - h * qdd))
                     / (2 * h)).ravel(order="F")
    return want


def check_kernels(model: RobotModel, lib: Library, pd: PinocchioDynamics,
                  states: list[tuple[np.ndarray, ...]]) -> list[Check]:
    """Each kernel the folder holds against Pinocchio (`skipped_kernels` names the others)."""
    names = [k for k in KERNELS if lib.has(k)]
    errs = {k: _Errors() for k in names}
    solves = {k: _Residuals() for k in ("f", "dfdt", "ctrl_dyn") if k in names}
    ctrl_m0 = _Errors()
    for q, qd, qdd in states:
        M = pd.M(q)
        want = references(model, pd, q, qd, qdd)
        values = {"q": q, "qd": qd, "qdd": qdd}
        got = {}
        for name in names:
            args = [values[a] for a in KERNELS[name].inputs]
            got[name] = lib.kernel(name, *args, out_size=want[name].size)
            errs[name].add(got[name], want[name])
        # df/dt's right-hand side at a = f: the folder's own f where it has one (the residual
        # then also checks the pair), else Pinocchio's.
        f = got["f"] if "f" in got else pd.f(q, qd)
        if "f" in solves:
            solves["f"].add(M, got["f"], pd.nle(q, qd))
        if "dfdt" in solves:
            solves["dfdt"].add(M, got["dfdt"], pd.drnea_dt(q, qd, qdd, f))
        if "ctrl_dyn" in solves:
            solves["ctrl_dyn"].add(M, got["ctrl_dyn"][M.size:], pd.drnea_dt(q, qd, qdd, f))
            ctrl_m0.add(got["ctrl_dyn"][:M.size], want["M0"])  # its M0 part, judged forward
    out = []
    for k, e in errs.items():
        label = f"kernel {k} vs Pinocchio" + (" (central difference)" if k == "dC0dt" else "")
        detail = f"{len(states)} states"
        rel = e.rel
        if k in solves:  # judged by the residual of the solve (see _Residuals)
            label += " (backward error)"
            detail += f", forward error {e.rel:.1e}"
            rel = solves[k].rel if k != "ctrl_dyn" else max(solves[k].rel, ctrl_m0.rel)
        out.append(Check(label, e.abs, rel, FD_TOL if k == "dC0dt" else KERNEL_TOL, detail))
    return out


def _random_memory(model: RobotModel, rng: np.random.Generator, q: np.ndarray,
                   g: Gains) -> Memory:
    """A state the controller could be in, the law of the last torque drawn from the set (so a
    step may be the first after a switch)."""
    n = model.n
    v = rng.uniform(-1, 1, n) * model.qd_max
    laws = model.controller.laws if model.controller else (g.law,)
    own = {f"{law.name}_{x.name}": rng.normal(0, 1, n) for law in law_set(laws)
           for x in law.memory}
    return Memory(law_prev=laws[int(rng.integers(len(laws)))], blend=rng.normal(0, 2, n),
                  law_mem=own,
                  q_prev=q - g.td * v, vraw_prev=v + rng.normal(0, 0.05, n),
                  filt_v=np.column_stack([v, rng.normal(0, 5, n)]),
                  filt_a=np.column_stack([rng.normal(0, 5, n), rng.normal(0, 500, n)]),
                  filt_known=np.column_stack([rng.normal(0, 50, n), rng.normal(0, 5000, n)]),
                  a_prev=rng.normal(0, 5, n), dp_prev=rng.normal(0, 50, n),
                  dp_prev2=rng.normal(0, 50, n), u=rng.normal(0, 3, n),
                  tau=np.clip(rng.normal(0, 5, n), -model.tau_max, model.tau_max),
                  dh_hat=np.zeros(n), rho=np.zeros(n),
                  approach=rng.normal(0, [[0.05], [0.5], [5.0]], (3, n)),
                  approach_rate=float(rng.uniform(1.0, 40.0)),
                  anchor=int(rng.choice(list(ANCHORS_DRAWN), p=list(ANCHORS_DRAWN.values()))))


def _load_memory(ctrl: Controller, mem: Memory) -> None:
    """The reference's memory into the C state (the field mapping is here only)."""
    s = ctrl.state
    n = ctrl.lib.n
    for name in ("q_prev", "vraw_prev", "a_prev", "dp_prev", "dp_prev2", "u", "tau"):
        getattr(s, name)[:] = list(getattr(mem, name))
    if hasattr(s, "blend"):  # a set with a torque law
        s.blend[:] = list(mem.blend)
        s.law_prev = ctrl.lib.law_code(mem.law_prev)
    s.approach[:] = list(mem.approach.ravel())
    s.approach_rate = mem.approach_rate
    s.anchor = int(mem.anchor)
    for name, value in mem.law_mem.items():  # the laws' own memory: <law>_<name>
        getattr(s, name)[:] = list(value)
    filt = np.zeros((n, 6))
    filt[:, 0:2], filt[:, 2:4], filt[:, 4:6] = mem.filt_v, mem.filt_a, mem.filt_known
    s.filt[:] = list(filt.ravel())


def _compare_state(ctrl: Controller, mem: Memory, errs: _Errors) -> None:
    n = ctrl.lib.n
    filt = ctrl.field("filt").reshape(n, 6)
    blend = hasattr(ctrl.state, "blend")
    own = sorted(mem.law_mem)
    errs.add(np.concatenate([ctrl.field("u"), ctrl.field("a_prev"), ctrl.field("dp_prev"),
                             ctrl.field("dh_hat"), filt.ravel(), ctrl.field("approach"),
                             [ctrl.state.approach_rate]]
                            + ([ctrl.field("blend")] if blend else [])
                            + [ctrl.field(k) for k in own]),
             np.concatenate([mem.u, mem.a_prev, mem.dp_prev, mem.dh_hat,
                             np.hstack([mem.filt_v, mem.filt_a, mem.filt_known]).ravel(),
                             mem.approach.ravel(), [mem.approach_rate]]
                            + ([mem.blend] if blend else []) + [mem.law_mem[k] for k in own]))
    if blend and ctrl.state.law_prev != ctrl.lib.law_code(mem.law_prev):
        errs.fail()
    if ctrl.state.anchor != mem.anchor:
        errs.fail()


def check_steps(model: RobotModel, lib: Library, pd: PinocchioDynamics, law: str, count: int,
                seed: int = 1) -> list[Check]:
    """One step from the same random state and memory, both estimators, first steps included."""
    rng = np.random.default_rng(seed)
    tau_err, state_err = _Errors(), _Errors()
    cases = {"saturated": 0, "rho>0": 0, "rho<0": 0, "first": 0, "switch": 0,
             "status_mismatch": 0}
    for i in range(count):
        estimator = tuple(ESTIMATORS)[i % 2]
        g = Gains.from_model(model, law, estimator)
        ref_ctrl = ReferenceController(model, pd, g)
        c_ctrl = Controller(lib, law=law, estimator=estimator)
        q = rng.uniform(model.q_min, model.q_max)
        c_ctrl.init(q)
        ref_ctrl.init(q)
        first = i % 10 == 0
        if first:
            q_now = q + rng.normal(0, 1e-4, model.n)
            cases["first"] += 1
        else:
            mem = _random_memory(model, rng, q, g)
            ref_ctrl.mem = mem
            _load_memory(c_ctrl, mem)
            cases["switch"] += mem.law_prev != law
            q_now = q
        ref = (q_now + rng.normal(0, 0.05, model.n), rng.normal(0, 1, model.n),
               rng.normal(0, 5, model.n), rng.normal(0, 50, model.n))
        s_c, t_c = c_ctrl.step(q_now, ref)
        s_r, t_r = ref_ctrl.step(q_now, ref)
        cases["status_mismatch"] += s_c != s_r
        cases["saturated"] += s_r == SATURATED
        rho = ref_ctrl.mem.rho
        cases["rho>0"] += int(np.sum(rho > 0))
        cases["rho<0"] += int(np.sum(rho < 0))
        tau_err.add(t_c, t_r)
        _compare_state(c_ctrl, ref_ctrl.mem, state_err)
    detail = ", ".join(f"{k} {v}" for k, v in cases.items())
    if cases["status_mismatch"]:
        tau_err.fail()
    return [Check(f"{law} step torque, C vs reference", tau_err.abs, tau_err.rel, STEP_TOL,
                  f"{count} steps: {detail}"),
            Check(f"{law} step state (U, TDE memory, filters)", state_err.abs, state_err.rel,
                  STEP_TOL, f"{count} steps")]


def _snapshot(src: ctypes.Structure) -> ctypes.Structure:
    copy = type(src)()
    ctypes.memmove(ctypes.addressof(copy), ctypes.addressof(src), ctypes.sizeof(src))
    return copy


def _copy_struct(src: ctypes.Structure, dst: ctypes.Structure) -> None:
    """Field by field, converting double arrays to float ones."""
    for name, _ in src._fields_:
        value = getattr(src, name)
        if isinstance(value, ctypes.Structure):
            _copy_struct(value, getattr(dst, name))
        elif isinstance(value, ctypes.Array):
            getattr(dst, name)[:] = list(value)
        else:
            setattr(dst, name, value)


class _Lockstep:
    """Drives the plant with the C controller and, on the same samples, steps the reference (and
    the float build) beside it, recording how far they are apart at every step."""

    def __init__(self, c_ctrl: Controller, ref_ctrl: ReferenceController,
                 f_ctrl: Controller | None, count: np.ndarray | None = None,
                 count_ctrl: Controller | None = None) -> None:
        self.c, self.ref, self.f = c_ctrl, ref_ctrl, f_ctrl
        self.tau_err, self.state_err, self.float_err = _Errors(), _Errors(), _Errors()
        self.mismatched = 0
        # One encoder count per joint, alternating in sign, and a double controller to apply it.
        self.count = None if count is None else count * (-1.0) ** np.arange(count.size)
        self.count_ctrl = count_ctrl
        self.float_abs: list[float] = []
        self.count_abs: list[float] = []
        # each law's switching gain by its gains.law code (None: no sign term to take out)
        self.switching = {law.code: law.switching for law in registry().values()}
        self.sign_flips = 0  # joint-samples where float and double disagree on sign(rho)
        self.skipped = 0  # samples with a flip while saturated: no linear correction exists
        self._before: ctypes.Structure | None = None

    def init(self, q0: np.ndarray) -> int:
        self.ref.init(q0)
        if self.f:
            self.f.init(q0)
        return self.c.init(q0)

    def step(self, q: np.ndarray, ref: tuple[np.ndarray, ...],
             qd: np.ndarray | None = None) -> tuple[int, np.ndarray]:
        before = _snapshot(self.c.state)
        status, tau = self.c.step(q, ref, qd)
        s_r, t_r = self.ref.step(q, ref, qd)
        self.mismatched += s_r != status
        self.tau_err.add(tau, t_r)
        _compare_state(self.c, self.ref.mem, self.state_err)
        if self.f and self.count_ctrl is not None and self.count is not None:
            # The float build steps from the double one's state: the error of one step, not
            # rounding accumulated through the sliding mode's sign() over the run. Beside it,
            # the double build from the same state with the positions one count off.
            _copy_struct(before, self.f.state)
            s_f, t_f = self.f.step(q, ref, qd)
            self.float_err.add(t_f, tau)
            t_f = self._undo_sign_flips(q, status, s_f, t_f)
            if t_f is None:
                return status, tau
            ctypes.memmove(ctypes.addressof(self.count_ctrl.state), ctypes.addressof(before),
                           ctypes.sizeof(before))
            _, t_c = self.count_ctrl.step(q + self.count, ref, qd)
            self.float_abs.append(float(np.linalg.norm(t_f - tau)))
            self.count_abs.append(float(np.linalg.norm(t_c - tau)))
        return status, tau

    def _undo_sign_flips(self, q: np.ndarray, s_d: int, s_f: int,
                         t_f: np.ndarray) -> np.ndarray | None:
        """Where |rho| is within rounding of 0 the float build may take the other sign of the
        switching term: a jump of td M0 K (sign_f - sign_d), which any perturbation of the
        input (one encoder count too) can cause. Taken out, so the rest is the float error
        of the continuous part of the law; None where a flip met saturation."""
        flip = np.sign(self.f.field("rho")) - np.sign(self.c.field("rho"))
        if not np.any(flip):
            return t_f
        self.sign_flips += int(np.count_nonzero(flip))
        if s_d != 0 or s_f != 0:
            self.skipped += 1
            return None
        gain = self.switching.get(int(self.f.gains.law))
        if gain is None:  # no switching term: no jump to take out
            return t_f
        n = self.c.lib.n
        rest = np.zeros(n)  # M0 from ctrl_dyn, which every controller folder holds
        M = self.c.lib.kernel("ctrl_dyn", q, rest, rest)[:n * n].reshape(n, n, order="F")
        k = np.array(getattr(self.f.gains, py_name(gain)), dtype=np.float64)
        return t_f + self.f.gains.td * (M @ (k * flip))


def check_closed_loop(model: RobotModel, pd: PinocchioDynamics, law: str,
                      duration: float | None, with_float: bool,
                      generated: Path | None = None, td: float | None = None,
                      estimator: str | None = None,
                      values: dict[str, np.ndarray] | None = None) -> list[Check]:
    """The C controller in the loop, the reference (and the float build) on the same samples.
    `td` and `values` (law gains by name) run both with other gains than the model's (set at
    run time in the C)."""
    from smcgen.simulate.loop import simulate
    from smcgen.simulate.world import scenario_world

    def c_controller(precision: str) -> Controller:
        ctrl = Controller(load(model, precision, generated=generated), law=law,
                          estimator=estimator)
        if td:
            ctrl.gains.td = td
        for name, value in (values or {}).items():
            getattr(ctrl.gains, py_name(name))[:] = list(value)
        return ctrl

    gains = Gains.from_model(model, law, estimator).with_values(
        **{k: np.asarray(v, dtype=float) for k, v in (values or {}).items()})
    world, exercise = scenario_world(model)
    lock = _Lockstep(c_controller("double"),
                     ReferenceController(model, pd, replace(gains, td=td or gains.td)),
                     c_controller("float") if with_float else None, count=world.resolution,
                     count_ctrl=c_controller("double") if with_float else None)
    run = simulate(model, world, exercise, lock, law, duration, td=td)
    steps = run.t.size
    if lock.mismatched:
        lock.tau_err.fail()
    refused = int(np.sum(contract_refused(run.status)))
    checks = [Check(f"{law} closed loop torque, C vs reference", lock.tau_err.abs,
                    lock.tau_err.rel, STEP_TOL,
                    f"{steps} steps ({steps * (td or model.controller.sample_time):.1f} s), "
                    f"status mismatches {lock.mismatched}"),
              Check(f"{law} closed loop state (U, TDE memory, filters)", lock.state_err.abs,
                    lock.state_err.rel, STEP_TOL, f"{steps} steps"),
              # A fault-free run must never refuse a sample (a law that produces NaN once a
              # joint rests would, and the comparison above could still agree with a
              # reference that refuses the same way).
              Check(f"{law} closed loop refused samples", refused, refused, 0.0,
                    f"{steps} steps, {_gains_text(model, law, gains)}", unit="samples")]
    if lock.f:
        count_rms = float(np.sqrt(np.mean(np.square(lock.count_abs))))
        ratio = max(lock.float_abs) / count_rms if count_rms > 0 else np.inf
        checks.append(Check(f"{law} float build vs double, in encoder counts (one step each)",
                            lock.float_err.abs, ratio, FLOAT_TOL,
                            f"max |tau_f - tau| {max(lock.float_abs):.2e} N m, one count moves "
                            f"tau by {count_rms:.2e} N m RMS; relative to tau "
                            f"{lock.float_err.rel:.1e}; sign(rho) flips {lock.sign_flips} "
                            f"(removed), {lock.skipped} saturated samples skipped",
                            unit="counts"))
    return checks


def check_start_offset(model: RobotModel, pd: PinocchioDynamics, law: str,
                       generated: Path | None = None, seed: int = 3) -> list[Check]:
    """The C against the reference from a start the reference is away from (posture, side and
    direction drawn: simulate/start_offset.py), over the approach and after it, on the
    scenario's world."""
    from smcgen.simulate.loop import simulate
    from smcgen.simulate.start_offset import draw
    from smcgen.simulate.world import scenario_world

    world, _ = scenario_world(model)
    case = draw(model, np.random.default_rng(seed), duration=0.5)
    lock = _Lockstep(Controller(load(model, generated=generated), law=law),
                     ReferenceController(model, pd, Gains.from_model(model, law)), None)
    run = simulate(model, world, case, lock, law, case.duration)
    if lock.mismatched:
        lock.tau_err.fail()
    return [Check(f"{law} start offset, C vs reference", lock.tau_err.abs, lock.tau_err.rel,
                  STEP_TOL, f"{run.t.size} steps from 0.2 rad and 0.6 rad/s off the arm, "
                  f"saturated {int(np.sum(run.status == SATURATED))}, status mismatches "
                  f"{lock.mismatched}"),
            Check(f"{law} start offset state (U, TDE memory, approach)", lock.state_err.abs,
                  lock.state_err.rel, STEP_TOL, f"{run.t.size} steps")]


class _Switching:
    """A lockstep whose law changes at given samples, in the C (through set_gains) and in the
    reference alike. At each switch it measures what the bumpless transfer promises: into a
    torque law, the torque moves td / (T + td) of the gap to the law's own torque; into a rate
    law, U was M0^-1 tau as applied, so the switch adds nothing to the law's own update."""

    def __init__(self, lock: _Lockstep, at: dict[int, str]) -> None:
        self.lock, self.at = lock, at
        self.k = 0
        self.prev: np.ndarray | None = None
        self.torque_ratio: list[float] = []  # |dtau| / (td/(T+td) |gap|) per torque-law switch
        self.gaps: list[float] = []  # what a hard switch would have jumped, N m
        self.moves: list[float] = []  # what the bumpless switch moved, N m
        self.u_residual: list[float] = []  # |M0 U - tau| / |tau| before a rate-law switch

    def init(self, q0: np.ndarray) -> int:
        self.k, self.prev = 0, None
        return self.lock.init(q0)

    def step(self, q: np.ndarray, ref: tuple[np.ndarray, ...],
             qd: np.ndarray | None = None) -> tuple[int, np.ndarray]:
        law = self.at.get(self.k)
        r = self.lock.ref
        if law is not None:
            c = self.lock.c
            c.gains.law = c.lib.law_code(law)
            assert c.set_gains() == 0
            r.set_gains(replace(r.g, law=law))
            mem = r.mem
            assert mem is not None
            if r.laws[law].kind == "rate":
                applied = r.dyn.M(mem.q_prev) @ mem.u
                self.u_residual.append(float(np.max(np.abs(applied - mem.tau))
                                             / max(np.max(np.abs(mem.tau)), 1e-300)))
        status, tau = self.lock.step(q, ref, qd)
        if law is not None and self.prev is not None and r.laws[law].kind == "torque":
            t_blend = r.g.values["blend_time"]
            keep = t_blend / (t_blend + r.g.td)
            gap = np.abs(r.mem.blend) / keep if keep > 0 else np.abs(tau - self.prev)
            move = np.abs(tau - self.prev)
            bound = (1 - keep) * gap
            self.torque_ratio.append(float(np.max(move / np.maximum(bound, 1e-300))))
            # what a hard switch would apply: the law's own torque, within the limits
            own = np.clip(self.prev - r.mem.blend / keep, -r.g.tau_max, r.g.tau_max) \
                if keep > 0 else tau
            self.gaps.append(float(np.max(np.abs(own - self.prev))))
            self.moves.append(float(np.max(move)))
        self.prev, self.k = tau, self.k + 1
        return status, tau


def check_switching(model: RobotModel, pd: PinocchioDynamics, duration: float | None,
                    generated: Path | None = None, seed: int = 7) -> list[Check]:
    """The closed loop with the law switched at random samples among every law of the set: C vs
    reference (double, and the float build one step each), and the bumpless transfer's
    promises at every switch (see `_Switching`)."""
    from smcgen.simulate.loop import simulate
    from smcgen.simulate.world import scenario_world

    assert model.controller is not None
    laws = model.controller.laws
    world, exercise = scenario_world(model)
    td = model.controller.sample_time
    steps = round((duration or exercise.duration) / td)
    rng = np.random.default_rng(seed)
    at: dict[int, str] = {}
    k, law = 0, laws[0]
    while True:  # a switch every 50 to 400 samples, to another law of the set
        k += int(rng.integers(50, 400))
        if k >= steps:
            break
        law = [x for x in laws if x != law][int(rng.integers(len(laws) - 1))]
        at[k] = law

    def ctrl(precision: str) -> Controller:
        return Controller(load(model, precision, generated=generated), law=laws[0])

    lock = _Lockstep(ctrl("double"), ReferenceController(model, pd, Gains.from_model(model)),
                     ctrl("float"), count=world.resolution, count_ctrl=ctrl("double"))
    sw = _Switching(lock, at)
    run = simulate(model, world, exercise, sw, "switching", duration)
    if lock.mismatched:
        lock.tau_err.fail()
    refused = int(np.sum(contract_refused(run.status)))
    count_rms = float(np.sqrt(np.mean(np.square(lock.count_abs))))
    out = [
        Check("switching closed loop torque, C vs reference", lock.tau_err.abs,
              lock.tau_err.rel, STEP_TOL, f"{run.t.size} steps, {len(at)} switches among "
              f"{', '.join(laws)}, status mismatches {lock.mismatched}, refused {refused}"),
        Check("switching closed loop state (U, TDE memory, filters, blend)",
              lock.state_err.abs, lock.state_err.rel, STEP_TOL, f"{run.t.size} steps"),
        Check("switching float build vs double, in encoder counts (one step each)",
              lock.float_err.abs, max(lock.float_abs) / count_rms if count_rms > 0 else np.inf,
              FLOAT_TOL, f"max |tau_f - tau| {max(lock.float_abs):.2e} N m", unit="counts"),
    ]
    if sw.torque_ratio:
        out.append(Check("switch into a torque law: |dtau| / (td/(T+td) |gap|)",
                         max(sw.moves), max(sw.torque_ratio), 1.0 + 1e-9,
                         f"{len(sw.torque_ratio)} switches: a hard switch would jump up to "
                         f"{max(sw.gaps):.3g} N m, the bumpless one moved at most "
                         f"{max(sw.moves):.3g} N m at the switch", unit="of bound"))
    if sw.u_residual:
        out.append(Check("switch into a rate law: U = M0^-1 tau as applied", 0.0,
                         max(sw.u_residual), 1e-12, f"{len(sw.u_residual)} switches"))
    return out


def _gains_text(model: RobotModel, law: str, gains: Gains) -> str:
    """The law's own gains, each by its distinct values (what the check ran with)."""
    own = law_set((law,))[0].gains
    return "gains " + "; ".join(
        f"{g.name} " + ", ".join(f"{v:.4g}" for v in sorted(set(np.atleast_1d(
            gains.values[g.name]).tolist()))) for g in own) if own else "no gains"


def run_checks(model: RobotModel, states: int = 10000, loop_seconds: float | None = None,
               progress: Callable[[str], None] | None = None,
               generated: Path | None = None) -> Report:
    say = progress or (lambda _m: None)
    t0 = time.perf_counter()
    report = Report(model.name)
    say("building the runtime")
    lib = load(model, generated=generated)
    pd = PinocchioDynamics(from_model(model))
    say(f"kernels at {states} states")
    report.checks += check_kernels(model, lib, pd, sample_states(model, states))
    report.skipped += [f"kernel {k} vs Pinocchio: the folder holds no {k} (generated with "
                       "--kernels without it)" for k in KERNELS if not lib.has(k)]
    if model.controller is None:
        report.skipped.append("controller steps, closed loop, float build: the model has no "
                              "[controller] (a dynamics-only model)")
    if model.controller is None:  # a dynamics-only model: no controller to check
        report.seconds = time.perf_counter() - t0
        return report
    step_count = max(200, states // 10)
    for law in lib.laws:  # every law the folder's controller holds (smcgen.laws)
        say(f"{law}: {step_count} single steps")
        report.checks += check_steps(model, lib, pd, law, step_count)
        say(f"{law}: closed loop")
        report.checks += check_closed_loop(model, pd, law, loop_seconds, with_float=True,
                                           generated=generated)
        if registry()[law].tracks:
            say(f"{law}: a start away from the reference")
            report.checks += check_start_offset(model, pd, law, generated=generated)
    if len(lib.laws) > 1:
        say("switching between the laws at random samples")
        report.checks += check_switching(model, pd, loop_seconds, generated=generated)
    say("every law under ASan + UBSan")
    check_sanitized(model, generated, report)
    report.seconds = time.perf_counter() - t0
    return report


def check_sanitized(model: RobotModel, generated: Path | None, report: Report) -> None:
    """One row: every law's step under the sanitizers (verify/sanitized.py), or a skipped line
    where this machine has no sanitizer runtime."""
    from smcgen.paths import default_generated

    from .sanitized import RUNS, STEPS, run_sanitized

    folder = (generated or default_generated(model.name)).resolve()
    outcome = run_sanitized(model, folder)
    if outcome.passed is None:
        report.skipped.append(f"every law under ASan + UBSan: {outcome.text}")
        return
    report.checks.append(Check("every law's step under ASan + UBSan", 0.0,
                               0.0 if outcome.passed else float("inf"), 0.0,
                               outcome.text if not outcome.passed
                               else f"{RUNS} runs x {STEPS} steps, law switches", unit="reports"))


def print_report(report: Report) -> None:
    width = max(len(c.name) for c in report.checks)
    # The judged figure and its tolerance side by side, in the figure's unit (a float row's is
    # encoder counts, not the N m of its absolute error).
    print(f"{'check':<{width}}  {'max abs err':>11}  {'judged':>18}  {'tol':>7}  result")
    for c in report.checks:
        judged = f"{c.max_rel_err:.2e} {c.unit}"
        print(f"{c.name:<{width}}  {c.max_abs_err:>11.2e}  {judged:>18}  "
              f"{c.tol:>7.0e}  {'pass' if c.passed else 'FAIL'}   {c.detail}")
    for line in report.skipped:
        print(f"skipped: {line}")
    failed = sum(not c.passed for c in report.checks)
    print(f"{report.model}: {len(report.checks) - failed} passed, {failed} failed "
          f"({report.seconds:.1f} s)")

