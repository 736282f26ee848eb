"""The closed loop of section 4: a controller drives the true plant along the exercise.

Sampled data: the controller runs every td with a zero-order hold on its torque; the plant
(simulate/world.py) is integrated by classical RK4 at td / substeps (the scenario's, 10 by
default) with Pinocchio's aba; positions reach the controller through the quantised, noisy
encoder model. The C plant (simulate/c_plant.py) runs the same loop in native code. Metrics
(Table 3 analogue):

  rms_error_deg  = sqrt(mean over samples k and exercised joints j of (q_j(k) - q_d,j(k))^2)
  rms_torque_nm  = sqrt(mean over samples k and exercised joints j of tau_j(k)^2)

with q the true joint position. Chattering: mean |tau_j(k) - tau_j(k-1)| over the exercised
joints, and the share of the (mean-removed) torque power above 50 Hz.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from smcgen.contract import SATURATED, refused
from smcgen.derive.bounds import check_samples
from smcgen.derive.errors import ModelError
from smcgen.derive.robot import RobotModel
from smcgen.oracle.reference import Gains, ReferenceController

from .exercise import Exercise
from .rk4 import State, rk4
from .world import World


class ControllerLike(Protocol):
    def init(self, q0: np.ndarray) -> int: ...

    def step(self, q: np.ndarray, ref: tuple[np.ndarray, ...],
             qd: np.ndarray | None = None) -> tuple[int, np.ndarray]: ...


# A run is "lost" when an exercised joint ends further from its reference than the exercise
# moves it (and more than this): its RMS figures then describe no tracking, and every table
# says so instead of printing them as a result.
LOST_FLOOR_DEG = 5.0


class PlantDiverged(FloatingPointError):
    """The true plant left the finite numbers (the controller or the world is unstable)."""

    def __init__(self, law: str, t: float) -> None:
        super().__init__(f"{law}: the plant diverged at t = {t:.4f} s")
        self.law, self.t = law, t


@dataclass
class Diverged:
    """What is left of a run whose plant diverged: when, and no figures."""

    subject: int
    controller: str
    at: float  # s

    def metrics(self) -> dict[str, Any]:
        nan = float("nan")
        return {"case": self.subject, "controller": self.controller, "diverged_at_s": self.at,
                "lost": True, "rms_error_deg": nan, "rms_torque_nm": nan, "max_error_deg": {},
                "rms_error_deg_by_joint": {}, "rms_torque_nm_by_joint": {},
                "chattering": {"mean_abs_dtau_nm": nan, "power_above_50hz": nan},
                "saturated_share": nan, "errors": -1, "finite": False}


@dataclass
class Run:
    subject: int
    controller: str
    t: np.ndarray
    q: np.ndarray  # true positions (k, n)
    v: np.ndarray  # true velocities
    q_meas: np.ndarray
    q_d: np.ndarray
    qd_d: np.ndarray
    tau: np.ndarray
    status: np.ndarray
    joints: tuple[int, ...]
    labels: tuple[str, ...]
    drive: np.ndarray | None = None  # (k, 3n) theta, omega, tau_m of a driven world

    def metrics(self) -> dict[str, Any]:
        j = list(self.joints)
        err = np.degrees(self.q[:, j] - self.q_d[:, j])
        tau = self.tau[:, j]
        dtau = np.abs(np.diff(tau, axis=0)).mean()
        hf = self.power_above(50.0)
        return {
            "case": self.subject,
            "controller": self.controller,
            "rms_error_deg": float(np.sqrt(np.mean(err**2))),
            "rms_torque_nm": float(np.sqrt(np.mean(tau**2))),
            "max_error_deg": {lab: float(np.abs(err[:, i]).max())
                              for i, lab in enumerate(self.labels)},
            "rms_error_deg_by_joint": {lab: float(np.sqrt(np.mean(err[:, i] ** 2)))
                                       for i, lab in enumerate(self.labels)},
            "rms_torque_nm_by_joint": {lab: float(np.sqrt(np.mean(tau[:, i] ** 2)))
                                       for i, lab in enumerate(self.labels)},
            "chattering": {"mean_abs_dtau_nm": float(dtau), "power_above_50hz": hf},
            "saturated_share": float(np.mean(self.status == SATURATED)),
            "errors": int(np.sum(refused(self.status))),
            "finite": bool(np.all(np.isfinite(self.tau))),
            "diverged_at_s": None,
            "lost": self.lost(err),
        }

    def power_above(self, hz: float) -> float:
        """The share of the exercised joints' torque power (mean removed) above hz."""
        tau = self.tau[:, list(self.joints)]
        spec = np.abs(np.fft.rfft(tau - tau.mean(axis=0), axis=0)) ** 2
        freq = np.fft.rfftfreq(tau.shape[0], float(self.t[1] - self.t[0]))
        return float(spec[freq > hz].sum() / max(spec.sum(), 1e-300))

    def lost(self, err_deg: np.ndarray) -> bool:
        """Whether an exercised joint strayed further than the motion itself (LOST_FLOOR_DEG)."""
        j = list(self.joints)
        motion = np.degrees(np.ptp(self.q_d[:, j], axis=0))
        worst = np.abs(err_deg).max(axis=0) if err_deg.size else np.zeros(len(j))
        return bool(np.any(~np.isfinite(worst)) or
                    np.any(worst > np.maximum(motion, LOST_FLOOR_DEG)))


def make_controller(model: RobotModel, law: str, backend: str,
                    generated: Path | None = None) -> ControllerLike:
    assert model.controller is not None
    if law not in model.controller.laws:
        raise ModelError(model.path, "--controller", f"'{law}' is not a law of the model's "
                         f"controller ({', '.join(model.controller.laws)})")
    if backend == "python":
        from smcgen.oracle.pinocchio_model import PinocchioDynamics, from_model

        return ReferenceController(model, PinocchioDynamics(from_model(model)),
                                   Gains.from_model(model, law))
    from smcgen.bindings.runtime import Controller, load

    return Controller(load(model, generated=generated), law=law)


# (world, q, v, tau, t, h, substeps, extra) -> (q, v) one sample later: `advance` or another plant.
Plant = Callable[..., tuple[np.ndarray, np.ndarray]]


def encoder_noise(seed: int, steps: int, n: int) -> np.ndarray:
    """(steps + 1, n) standard-normal draws: row 0 for the initial sample, row k + 1 for sample
    k. Both plants read the same rows."""
    return np.random.default_rng(seed).standard_normal((steps + 1, n))


def advance(world: World, q: np.ndarray, v: np.ndarray, tau: np.ndarray, t: float, h: float,
            substeps: int, extra: Callable[[float, np.ndarray, np.ndarray], Any] | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """`substeps` classical RK4 steps of length h from time t with the torque held (zero-order
    hold): the human disturbance and `extra(t, q, v)` load the plant."""
    load = extra or (lambda _t, _q, _v: 0.0)

    def derivative(ts: float, x: State, d: np.ndarray) -> State:
        q, v = x
        return v, world.acceleration(q, v, tau - d - load(ts, q, v))

    q, v = rk4(derivative, world.disturbance, (q, v), t, h, substeps)
    return q, v


def simulate(model: RobotModel, world: World, exercise: Exercise, controller: ControllerLike,
             label: str, duration: float | None = None, seed: int = 1,
             observer: Callable[[int, np.ndarray, tuple, int, np.ndarray], None] | None = None,
             fault: Callable[[int, np.ndarray], np.ndarray] | None = None,
             extra_torque: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None = None,
             period: Callable[[int], float] | None = None, td: float | None = None,
             plant: Plant | None = None) -> Run:
    """Run the sampled-data loop. `observer(k, q_meas, ref, status, tau)` sees every sample.
    Fault injection: `fault(k, q_meas)` may corrupt the sample the controller receives,
    `extra_torque(t, q, v)` adds to the human disturbance, `period(k)` is the true length of
    sampling period k (jitter; the controller still assumes td). `td` is the controller's
    period (default the model's; the controller must be set to the same)."""
    td = td or model.controller.sample_time
    steps = check_samples("--duration", "(option)", duration or exercise.duration, td)
    n = model.n
    refs = exercise.table(td, steps)  # the controller's own clock: sample k at k td
    noise = encoder_noise(seed, steps, n)
    q, v = exercise.start.copy(), np.zeros(n)
    logs = {name: np.zeros((steps, n)) for name in ("q", "v", "q_meas", "q_d", "qd_d", "tau")}
    status_log = np.zeros(steps, dtype=int)
    driven = None
    if world.drives is not None and plant is None:
        from .actuators import DrivenPlant

        driven = DrivenPlant(world)
        driven.start(q)
        plant = driven.advance
    sensed = driven.sensed if driven else (lambda x: x)
    drive_log = np.zeros((steps, 3 * n)) if driven else None
    controller.init(world.encoder(sensed(q), noise[0]))
    substeps = world.substeps
    t = 0.0
    for k in range(steps):
        h = (period(k) if period else td) / substeps
        q_meas = world.encoder(sensed(q), noise[k + 1])
        sample = fault(k, q_meas) if fault else q_meas
        ref = tuple(refs[k])
        status, tau = controller.step(sample, ref)
        if observer:
            observer(k, sample, ref, status, tau)
        logs["q"][k], logs["v"][k], logs["q_meas"][k] = q, v, q_meas
        logs["q_d"][k], logs["qd_d"][k], logs["tau"][k] = ref[0], ref[1], tau
        if driven:
            drive_log[k] = driven.state
        status_log[k] = status
        q, v = (plant or advance)(world, q, v, tau, t, h, substeps, extra_torque)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise PlantDiverged(label, t)
        t += substeps * h
    return Run(subject=world.subject, controller=label, t=np.arange(steps) * td,
               status=status_log, joints=exercise.joints, labels=exercise.labels,
               drive=drive_log, **logs)
