"""Fault injection in the closed loop: each scenario with its pass criterion, written first.

Every scenario runs the generated C N-SSOTSMC on the ETS-MARSE world (subject 1) with a fault at
t = 2 s, next to the same run without fault. Criteria common to all: every torque is finite and
within the drive limits; the controller reports the fault through its status where it can see
it; and tracking recovers: over [end of fault + 1 s, + 2 s] the largest error is at most twice
the fault-free run's in the same window, or 0.5 deg if that is larger.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from smcgen.derive.errors import ModelError
from smcgen.derive.model import RobotModel

from .simulate import Run, make_controller, simulate
from .trajectory import exercise_for
from .world import build_world

T_FAULT = 2.0
DURATION = 6.0
RECOVERY = (1.0, 2.0)  # s after the fault ends


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    duration: float  # of the fault, s
    expect_status: int | None  # a status the controller must report during the fault
    fault: Callable[[int, np.ndarray, dict], np.ndarray] | None = None
    extra_torque: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None = None
    jitter: float = 0.0


def _scenarios(model: RobotModel) -> list[Scenario]:
    td = model.controller.sample_time
    k0 = round(T_FAULT / td)
    elbow = np.zeros(model.n)
    elbow[3] = 1.0
    both = np.zeros(model.n)
    both[[2, 3]] = 1.0

    def nan_for(samples: int) -> Callable[[int, np.ndarray, dict], np.ndarray]:
        def fault(k: int, q: np.ndarray, _mem: dict) -> np.ndarray:
            if k0 <= k < k0 + samples:
                q = q.copy()
                q[3] = np.nan
            return q
        return fault

    def stuck(samples: int) -> Callable[[int, np.ndarray, dict], np.ndarray]:
        def fault(k: int, q: np.ndarray, mem: dict) -> np.ndarray:
            if k == k0:
                mem["held"] = q.copy()
            return mem["held"] if k0 <= k < k0 + samples else q
        return fault

    def window(amplitude: np.ndarray, length: float) -> Callable[..., np.ndarray]:
        return lambda t, q, v: amplitude if T_FAULT <= t < T_FAULT + length else 0.0 * amplitude

    held: dict[str, float] = {}

    def block_elbow(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The wearer holds the elbow still: a stiff spring-damper (2000 N m/rad, 40 N m s/rad)
        about where it was when the block began (sign: a load on the plant, like f_dis)."""
        if not T_FAULT <= t < T_FAULT + 1.0:
            held.clear()
            return 0.0 * elbow
        held.setdefault("q", float(q[3]))
        return elbow * (2000.0 * (q[3] - held["q"]) + 40.0 * v[3])

    return [
        Scenario("sample lost (NaN)", "one elbow sample is NaN", td, -1, fault=nan_for(1)),
        Scenario("dropout burst", "the elbow encoder gives NaN for 20 samples (10 ms)",
                 20 * td, -1, fault=nan_for(20)),
        Scenario("stuck sensor", "every encoder repeats one sample for 10 samples (5 ms)",
                 10 * td, None, fault=stuck(10)),
        Scenario("sampling jitter", "every period lasts td (1 +- 10 %), uniform, whole run",
                 DURATION - T_FAULT, None, jitter=0.10),
        Scenario("long saturation", "the wearer holds the elbow still for 1 s while the "
                 "reference moves on: the drive saturates", 1.0, 1, extra_torque=block_elbow),
        Scenario("spastic jerk", "a 6 N m step on elbow and shoulder rotation for 0.3 s",
                 0.3, None, extra_torque=window(6.0 * both, 0.3)),
    ]


@dataclass
class Outcome:
    scenario: Scenario
    run: Run
    nominal: Run
    figures: dict[str, Any] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.failures


def _window_max_error(run: Run, start: float, end: float) -> float:
    sel = (run.t >= start) & (run.t < end)
    j = list(run.joints)
    return float(np.degrees(np.abs(run.q[sel][:, j] - run.q_d[sel][:, j])).max())


def _judge(model: RobotModel, sc: Scenario, run: Run, nominal: Run) -> Outcome:
    out = Outcome(sc, run, nominal)
    during = (run.t >= T_FAULT) & (run.t < T_FAULT + max(sc.duration, model.controller.sample_time))
    statuses = {int(s): int(np.sum(run.status[during] == s)) for s in np.unique(run.status)}
    end = T_FAULT + sc.duration
    lo, hi = end + RECOVERY[0], end + RECOVERY[1]
    if sc.jitter:
        lo, hi = T_FAULT, DURATION
    rec, rec_nom = _window_max_error(run, lo, hi), _window_max_error(nominal, lo, hi)
    bound = max(2 * rec_nom, 0.5)
    out.figures = {
        "statuses_during_fault": statuses,
        "max_abs_torque_nm": float(np.abs(run.tau).max()),
        "max_error_during_fault_deg": _window_max_error(run, T_FAULT, end + 0.5),
        "recovery_window_s": [lo, hi],
        "max_error_recovery_deg": rec,
        "max_error_recovery_nominal_deg": rec_nom,
        "recovery_bound_deg": bound,
    }
    if not np.all(np.isfinite(run.tau)):
        out.failures.append("non-finite torque")
    if np.any(np.abs(run.tau) > model.tau_max * (1 + 1e-12)):
        out.failures.append("torque beyond the drive limits")
    if sc.expect_status is not None and statuses.get(sc.expect_status, 0) == 0:
        out.failures.append(f"status {sc.expect_status} not reported during the fault")
    if rec > bound:
        out.failures.append(f"no recovery: {rec:.3f} deg > {bound:.3f} deg")
    return out


def run_faults(model: RobotModel, law: str = "nsotsmc",
               generated: Path | None = None) -> list[Outcome]:
    if model.name != "ets_marse":
        raise ModelError(model.path, "robot.name", "the fault scenarios are written for "
                         "ETS-MARSE's exercise and world; there are none for "
                         f"'{model.name}' yet")
    exercise = exercise_for(model)
    td = model.controller.sample_time

    def one(sc: Scenario | None) -> Run:
        world = build_world(model, 1)
        mem: dict = {}
        rng = np.random.default_rng(7)
        fault = (lambda k, q: sc.fault(k, q, mem)) if sc and sc.fault else None
        period = ((lambda k: td * (1 + sc.jitter * rng.uniform(-1, 1))
                   if k * td >= T_FAULT else td) if sc and sc.jitter else None)
        ctrl = make_controller(model, world, law, "c", generated)
        return simulate(model, world, exercise, ctrl, law, DURATION, fault=fault,
                        extra_torque=sc.extra_torque if sc else None, period=period)

    nominal = one(None)
    return [_judge(model, sc, one(sc), nominal) for sc in _scenarios(model)]


def print_faults(outcomes: list[Outcome]) -> None:
    print(f"{'scenario':<20} {'statuses during fault':<24} {'max |tau|':>9} {'err fault':>9} "
          f"{'err after':>9} {'bound':>7}  result")
    for o in outcomes:
        f = o.figures
        st = ", ".join(f"{k}: {v}" for k, v in sorted(f["statuses_during_fault"].items()))
        verdict = "pass" if o.passed else "FAIL: " + "; ".join(o.failures)
        print(f"{o.scenario.name:<20} {st:<24} {f['max_abs_torque_nm']:>9.2f} "
              f"{f['max_error_during_fault_deg']:>9.3f} {f['max_error_recovery_deg']:>9.3f} "
              f"{f['recovery_bound_deg']:>7.3f}  {verdict}")
    print("errors in deg over the exercised joints; statuses 0 ok, 1 saturated, -1 non-finite "
          "input (last torque held)")
