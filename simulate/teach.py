"""The teach scenario: what the therapist feels moving the arm through the exercise.

The therapist's hand holds the scenario's frame (a cuff) through a spring-damper grip and moves
as the exercise moves that point: F = K (p_d - p) + D (v_d - v), applied to the arm as J^T F.
The robot meets it in one of three ways, each in the same world (the scenario's first case):

- `teach`: the teach law (gravity and friction compensated, speed limited);
- `passive`: zero torque: the therapist carries the exoskeleton and the wearer's arm;
- `hold`: computed torque holding the start posture at `hold_wn`: the robot resists.

The figure a therapist cares about is the interaction force: its RMS and peak over the run,
and how far the cuff lags the hand (the RMS of p_d - p).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from smcgen.contract import refused
from smcgen.derive.errors import ModelError
from smcgen.derive.robot import RobotModel
from smcgen.oracle.pinocchio_model import PinocchioDynamics, from_model

from .loop import Run, simulate
from .scenario import Scenario, TeachSpec, load_scenario
from .world import build_world

MODES = ("teach", "passive", "hold")


@dataclass(frozen=True)
class TeachOutcome:
    mode: str
    rms_force_n: float
    peak_force_n: float
    rms_lag_mm: float
    refused: int

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


class _Passive:
    """No torque at all: what the therapist carries without a compensating robot."""

    def __init__(self, n: int) -> None:
        self.zero = np.zeros(n)

    def init(self, q0: np.ndarray) -> int:
        return 0

    def step(self, q: np.ndarray, ref: tuple, qd: np.ndarray | None = None) -> tuple[int, Any]:
        return 0, self.zero.copy()


class _Hand:
    """The grip: the force at (t, q, v) and the torque it applies, from Pinocchio kinematics."""

    def __init__(self, model: RobotModel, spec: TeachSpec, exercise) -> None:
        self.kin = PinocchioDynamics(from_model(model))
        self.spec, self.exercise = spec, exercise
        self._targets: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def target(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Where the hand is and how fast it moves at t (the same for every mode: kept)."""
        if t not in self._targets:
            q_d, qd_d, _, _ = self.exercise.reference(t)
            self._targets[t] = (self.kin.fk(q_d, self.spec.frame)[:3, 3],
                                self.kin.jacobian(q_d, self.spec.frame)[:3] @ qd_d)
        return self._targets[t]

    def force(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(F in N, J(q)^T F in N m)."""
        p_d, v_d = self.target(t)
        J = self.kin.jacobian(q, self.spec.frame)[:3]
        p = self.kin.fk(q, self.spec.frame)[:3, 3]
        f = self.spec.stiffness * (p_d - p) + self.spec.damping * (v_d - J @ v)
        return f, J.T @ f

    def lag(self, t: float, q: np.ndarray) -> float:
        return float(np.linalg.norm(self.target(t)[0] - self.kin.fk(q, self.spec.frame)[:3, 3]))


def run_teach(model: RobotModel, scenario: Scenario | None = None,
              generated: Path | None = None, duration: float | None = None,
              modes: tuple[str, ...] = MODES) -> list[TeachOutcome]:
    """Each mode through the whole exercise (or `duration` s), driven by the therapist's hand."""
    from smcgen.bindings.runtime import Controller, load

    scenario = scenario or load_scenario(model)
    spec = scenario.teach
    if spec is None:
        raise ModelError(scenario.path or "(generic scenario)", "teach", "the scenario has no "
                         "[teach] section: the therapist's grip (frame, stiffness, damping, "
                         "hold_wn)")
    assert model.controller is not None
    needed = {"teach": "teach", "hold": "computed_torque"}
    missing = sorted({law for mode, law in needed.items() if mode in modes}
                     - set(model.controller.laws))
    if missing:
        raise ModelError(model.path, "controller.laws", f"the teach scenario needs "
                         f"{', '.join(missing)} in [controller] laws")
    world = build_world(model, scenario.world, scenario.cases[0])
    moving = scenario.exercise
    still = replace(moving, amplitude=np.zeros_like(moving.amplitude))  # the hold's reference
    hand = _Hand(model, spec, moving)
    lib = load(model, generated=generated)
    out = []
    for mode in modes:
        if mode == "passive":
            ctrl: Any = _Passive(model.n)
        else:
            ctrl = Controller(lib, law=needed[mode])
            if mode == "hold":
                ctrl.gains.wn[:] = [spec.hold_wn] * model.n
        # simulate's extra torque is a load on the joints (subtracted): the hand's is -J^T F
        run = simulate(model, world, still, ctrl, mode, duration,
                       extra_torque=lambda t, q, v: -hand.force(t, q, v)[1])
        out.append(_outcome(mode, run, hand))
    return out


def _outcome(mode: str, run: Run, hand: _Hand) -> TeachOutcome:
    forces = np.array([np.linalg.norm(hand.force(t, q, v)[0])
                       for t, q, v in zip(run.t, run.q, run.v, strict=True)])
    lags = np.array([hand.lag(t, q) for t, q in zip(run.t, run.q, strict=True)])
    return TeachOutcome(mode=mode, rms_force_n=float(np.sqrt(np.mean(forces**2))),
                        peak_force_n=float(forces.max()),
                        rms_lag_mm=1e3 * float(np.sqrt(np.mean(lags**2))),
                        refused=int(np.sum(refused(run.status))))


def print_teach(outcomes: list[TeachOutcome], spec: TeachSpec) -> None:
    print(f"teach scenario: the therapist's hand holds {spec.frame} (grip {spec.stiffness:g} N/m, "
          f"{spec.damping:g} N s/m) through the exercise; what the hand feels")
    print(f"{'robot':>8} {'rms force (N)':>14} {'peak (N)':>9} {'rms lag (mm)':>13} "
          f"{'refused':>8}")
    for o in outcomes:
        print(f"{o.mode:>8} {o.rms_force_n:>14.2f} {o.peak_force_n:>9.2f} {o.rms_lag_mm:>13.1f} "
              f"{o.refused:>8d}")
    by = {o.mode: o for o in outcomes}
    if "teach" in by and "passive" in by:
        print(f"teach mode: {by['teach'].rms_force_n / by['passive'].rms_force_n:.3f} of the "
              "passive robot's RMS force" + (
                  f", {by['teach'].rms_force_n / by['hold'].rms_force_n:.3f} of the stiff "
                  "hold's" if "hold" in by else ""))
