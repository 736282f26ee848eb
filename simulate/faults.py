"""Fault injection in the closed loop: each fault of the scenario with its pass criterion.

Every fault runs the generated C controller on the scenario's world (its fault case) with the
fault at `start`, next to the same run without fault. Criteria common to all: every torque is
finite and within the drive limits; the controller reports the fault through its status where
the scenario says it can see it; and tracking recovers: over [end of fault + 1 s, + 2 s] the
largest error is at most twice the fault-free run's in the same window, or 0.5 deg if that is
larger (for jitter, which lasts to the end: over [start, end of run]).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from smcgen.derive.errors import ModelError
from smcgen.derive.robot import RobotModel

from .loop import Run, make_controller, simulate
from .scenario import FaultCase, FaultPlan, Scenario, load_scenario, scenario_path
from .world import build_world

RECOVERY = (1.0, 2.0)  # s after the fault ends


@dataclass
class Outcome:
    scenario: FaultCase
    run: Run
    nominal: Run
    figures: dict[str, Any] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.failures


def _length(fc: FaultCase, plan: FaultPlan, td: float) -> float:
    """How long the fault lasts, s."""
    if fc.kind in ("nan", "stuck"):
        return fc.samples * td
    if fc.kind == "jitter":
        return plan.duration - plan.start
    return fc.seconds


def _injection(fc: FaultCase, plan: FaultPlan, n: int, td: float) -> dict[str, Any]:
    """simulate()'s fault, extra_torque and period arguments for one fault."""
    k0 = round(plan.start / td)
    if fc.kind == "nan":
        def nan(k: int, q: np.ndarray) -> np.ndarray:
            if k0 <= k < k0 + fc.samples:
                q = q.copy()
                q[list(fc.joints)] = np.nan
            return q
        return {"fault": nan}
    if fc.kind == "stuck":
        held: dict[str, np.ndarray] = {}

        def stuck(k: int, q: np.ndarray) -> np.ndarray:
            if k == k0:
                held["q"] = q.copy()
            return held["q"] if k0 <= k < k0 + fc.samples else q
        return {"fault": stuck}
    if fc.kind == "jitter":
        rng = np.random.default_rng(7)
        return {"period": lambda k: (td * (1 + fc.jitter * rng.uniform(-1, 1))
                                     if k * td >= plan.start else td)}
    mask = np.zeros(n)
    mask[list(fc.joints)] = 1.0
    on = (plan.start, plan.start + fc.seconds)
    if fc.kind == "push":
        return {"extra_torque": lambda t, q, v: fc.torque * mask if on[0] <= t < on[1]
                else 0.0 * mask}
    hold: dict[str, np.ndarray] = {}

    def held_still(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """A stiff spring-damper about where the joints were when the hold began (a load on the
        plant, like the disturbance)."""
        if not on[0] <= t < on[1]:
            hold.clear()
            return 0.0 * mask
        hold.setdefault("q", q.copy())
        return mask * (fc.stiffness * (q - hold["q"]) + fc.damping * v)
    return {"extra_torque": held_still}


def _window_max_error(run: Run, start: float, end: float) -> float:
    sel = (run.t >= start) & (run.t < end)
    j = list(run.joints)
    return float(np.degrees(np.abs(run.q[sel][:, j] - run.q_d[sel][:, j])).max())


def _judge(model: RobotModel, plan: FaultPlan, fc: FaultCase, run: Run,
           nominal: Run) -> Outcome:
    out = Outcome(fc, run, nominal)
    td = model.controller.sample_time
    length = _length(fc, plan, td)
    during = (run.t >= plan.start) & (run.t < plan.start + max(length, td))
    statuses = {int(s): int(np.sum(run.status[during] == s)) for s in np.unique(run.status)}
    end = plan.start + length
    lo, hi = end + RECOVERY[0], end + RECOVERY[1]
    if fc.kind == "jitter":
        lo, hi = plan.start, plan.duration
    rec, rec_nom = _window_max_error(run, lo, hi), _window_max_error(nominal, lo, hi)
    bound = max(2 * rec_nom, 0.5)
    out.figures = {
        "statuses_during_fault": statuses,
        "max_abs_torque_nm": float(np.abs(run.tau).max()),
        "max_error_during_fault_deg": _window_max_error(run, plan.start, end + 0.5),
        "recovery_window_s": [lo, hi],
        "max_error_recovery_deg": rec,
        "max_error_recovery_nominal_deg": rec_nom,
        "recovery_bound_deg": bound,
    }
    if not np.all(np.isfinite(run.tau)):
        out.failures.append("non-finite torque")
    if np.any(np.abs(run.tau) > model.tau_max * (1 + 1e-12)):
        out.failures.append("torque beyond the drive limits")
    if fc.expect_status is not None and statuses.get(fc.expect_status, 0) == 0:
        out.failures.append(f"status {fc.expect_status} not reported during the fault")
    if rec > bound:
        out.failures.append(f"no recovery: {rec:.3f} deg > {bound:.3f} deg")
    return out


def run_faults(model: RobotModel, law: str = "nsotsmc", generated: Path | None = None,
               scenario: Scenario | None = None) -> list[Outcome]:
    scenario = scenario or load_scenario(model)
    plan = scenario.faults
    if plan is None:
        where = scenario.path or f"{scenario_path(model)} (there is none: the generic scenario)"
        raise ModelError(where, "faults", f"no fault list for '{model.name}': add a [faults] "
                         "table to its scenario file (models/scenarios/ets_marse.toml has one)")
    scenario.case(plan.case)  # a clear error before any run
    from smcgen.bindings.runtime import build

    build(model, generated=generated)  # once, before the workers load it
    jobs = [(model, scenario, law, generated, i) for i in range(-1, len(plan.cases))]
    # The runs are independent and each is one process's Python loop: two at a time on the
    # machine's two cores (the same runs, the same order, as one after the other).
    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=min(2, len(jobs)), mp_context=ctx) as pool:
        nominal, *runs = pool.map(_one, jobs)
    return [_judge(model, plan, fc, run, nominal)
            for fc, run in zip(plan.cases, runs, strict=True)]


def _one(job: tuple[RobotModel, Scenario, str, Path | None, int]) -> Run:
    """Run `index` of the scenario's fault plan (-1: the run without fault)."""
    model, scenario, law, generated, index = job
    plan = scenario.faults
    assert plan is not None
    fc = plan.cases[index] if index >= 0 else None
    world = build_world(model, scenario.world, scenario.case(plan.case))
    inject: dict[str, Callable[..., Any]] = (
        _injection(fc, plan, model.n, model.controller.sample_time) if fc else {})
    return simulate(model, world, scenario.exercise, make_controller(model, law, "c", generated),
                    law, plan.duration, **inject)


def print_faults(outcomes: list[Outcome]) -> None:
    print(f"{'fault':<20} {'statuses during fault':<24} {'max |tau|':>9} {'err fault':>9} "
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
