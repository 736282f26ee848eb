"""The closed loop of section 4: a controller drives the true plant along the exercise.

Sampled data: the controller runs every td with a zero-order hold on its torque; the plant
(verify/world.py) is integrated by classical RK4 at td / 10 with Pinocchio's aba; positions
reach the controller through the quantised, noisy encoder model. Metrics (Table 3 analogue):

  rms_error_deg  = sqrt(mean over samples k and exercised joints j of (q_j(k) - q_d,j(k))^2)
  rms_torque_nm  = sqrt(mean over samples k and exercised joints j of tau_j(k)^2)

with q the true joint position. Chattering: mean |tau_j(k) - tau_j(k-1)| over the exercised
joints, and the share of the (mean-removed) torque power above 50 Hz.
"""

from __future__ import annotations

import csv
import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from smcgen.derive.model import RobotModel

from .reference import Gains, ReferenceController
from .trajectory import Exercise, exercise_for
from .world import World, build_world

PAPER_TABLE3 = {  # Brahmi et al., Table 3: (rms error deg, rms torque N m)
    1: {"nsotsmc": (1.3695, 2.1125), "sosmc": (2.5894, 3.2147)},
    2: {"nsotsmc": (2.0379, 3.1537), "sosmc": (3.7840, 4.8579)},
}
SUBSTEPS = 10


class ControllerLike(Protocol):
    def init(self, q0: np.ndarray) -> int: ...

    def step(self, q: np.ndarray, ref: tuple[np.ndarray, ...],
             qd: np.ndarray | None = None) -> tuple[int, np.ndarray]: ...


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

    def metrics(self) -> dict[str, Any]:
        j = list(self.joints)
        err = np.degrees(self.q[:, j] - self.q_d[:, j])
        tau = self.tau[:, j]
        dtau = np.abs(np.diff(tau, axis=0)).mean()
        td = float(self.t[1] - self.t[0])
        spec = np.abs(np.fft.rfft(tau - tau.mean(axis=0), axis=0)) ** 2
        freq = np.fft.rfftfreq(tau.shape[0], td)
        hf = float(spec[freq > 50.0].sum() / max(spec.sum(), 1e-300))
        return {
            "subject": self.subject,
            "controller": self.controller,
            "rms_error_deg": float(np.sqrt(np.mean(err**2))),
            "rms_torque_nm": float(np.sqrt(np.mean(tau**2))),
            "max_error_deg": {lab: float(np.abs(err[:, i]).max())
                              for i, lab in enumerate(self.labels)},
            "chattering": {"mean_abs_dtau_nm": float(dtau), "power_above_50hz": hf},
            "saturated_share": float(np.mean(self.status == 1)),
            "errors": int(np.sum(self.status < 0)),
            "finite": bool(np.all(np.isfinite(self.tau))),
        }


def make_controller(model: RobotModel, world: World, law: str, backend: str,
                    generated: Path | None = None) -> ControllerLike:
    if backend == "python":
        from .pinocchio_model import PinocchioDynamics, from_model

        return ReferenceController(model, PinocchioDynamics(from_model(model)),
                                   Gains.from_model(model, law))
    from .runtime import Controller, load

    return Controller(load(model.name, model.n, generated=generated), law=law)


def simulate(model: RobotModel, world: World, exercise: Exercise, controller: ControllerLike,
             label: str, duration: float | None = None, seed: int = 1,
             observer: Callable[[int, np.ndarray, tuple, int, np.ndarray], None] | None = None,
             fault: Callable[[int, np.ndarray], np.ndarray] | None = None,
             extra_torque: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None = None,
             period: Callable[[int], float] | None = None, td: float | None = None) -> Run:
    """Run the sampled-data loop. `observer(k, q_meas, ref, status, tau)` sees every sample.
    Fault injection: `fault(k, q_meas)` may corrupt the sample the controller receives,
    `extra_torque(t, q, v)` adds to the human disturbance, `period(k)` is the true length of
    sampling period k (jitter; the controller still assumes td). `td` is the controller's
    period (default the model's; the controller must be set to the same)."""
    td = td or model.controller.sample_time
    steps = round((duration or exercise.duration) / td)
    rng = np.random.default_rng(seed)
    n = model.n
    q, v = exercise.start.copy(), np.zeros(n)
    logs = {name: np.zeros((steps, n)) for name in ("q", "v", "q_meas", "q_d", "qd_d", "tau")}
    status_log = np.zeros(steps, dtype=int)
    controller.init(world.encoder(q, rng))
    acc = world.acceleration
    extra = extra_torque or (lambda _t, _q, _v: 0.0)
    t = 0.0
    for k in range(steps):
        h = (period(k) if period else td) / SUBSTEPS
        q_meas = world.encoder(q, rng)
        sample = fault(k, q_meas) if fault else q_meas
        ref = exercise.reference(k * td)  # the controller's own clock
        status, tau = controller.step(sample, ref)
        if observer:
            observer(k, sample, ref, status, tau)
        logs["q"][k], logs["v"][k], logs["q_meas"][k] = q, v, q_meas
        logs["q_d"][k], logs["qd_d"][k], logs["tau"][k] = ref[0], ref[1], tau
        status_log[k] = status
        for s in range(SUBSTEPS):  # RK4 with the torque held (zero-order hold)
            ts = t + s * h
            d0, dm, d1 = (world.disturbance(x) for x in (ts, ts + 0.5 * h, ts + h))
            a1 = acc(q, v, tau - d0 - extra(ts, q, v))
            q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
            a2 = acc(q2, v2, tau - dm - extra(ts + 0.5 * h, q2, v2))
            q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
            a3 = acc(q3, v3, tau - dm - extra(ts + 0.5 * h, q3, v3))
            q4, v4 = q + h * v3, v + h * a3
            a4 = acc(q4, v4, tau - d1 - extra(ts + h, q4, v4))
            q = q + (h / 6) * (v + 2 * v2 + 2 * v3 + v4)
            v = v + (h / 6) * (a1 + 2 * a2 + 2 * a3 + a4)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise FloatingPointError(f"{label}: the plant diverged at t = {t:.4f} s")
        t += SUBSTEPS * h
    return Run(subject=world.subject.number, controller=label, t=np.arange(steps) * td,
               status=status_log, joints=exercise.joints, labels=exercise.labels, **logs)


@dataclass
class Comparison:
    model: RobotModel
    runs: list[Run]

    def to_json(self) -> dict[str, Any]:
        return {"model": self.model.name, "runs": [r.metrics() for r in self.runs],
                "paper_table3": {str(s): {c: {"rms_error_deg": e, "rms_torque_nm": t}
                                          for c, (e, t) in v.items()}
                                 for s, v in PAPER_TABLE3.items()}}


def _one(args: tuple[RobotModel, int, str, str, float | None, Path | None]) -> Run:
    model, subject, law, backend, duration, generated = args
    world = build_world(model, subject)
    exercise = exercise_for(model)
    return simulate(model, world, exercise,
                    make_controller(model, world, law, backend, generated), law, duration)


def run_comparison(model: RobotModel, subjects: str = "all", controllers: str = "both",
                   backend: str = "c", duration: float | None = None,
                   plot_dir: str | None = None, csv_dir: str | None = None,
                   progress: Callable[[str], None] | None = None,
                   generated: Path | None = None) -> Comparison:
    subs = [1, 2] if subjects == "all" else [int(subjects)]
    laws = ["nsotsmc", "sosmc"] if controllers == "both" else [controllers]
    jobs = [(model, s, law, backend, duration, generated) for s in subs for law in laws]
    if backend == "c":  # build once, before the workers load the library
        from .runtime import build

        build(model.name, generated=generated)
    report = progress or (lambda _m: None)
    runs: list[Run] = []
    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=min(2, len(jobs)), mp_context=ctx) as pool:
        for run in pool.map(_one, jobs):
            report(f"subject {run.subject}, {run.controller} done")
            runs.append(run)
    result = Comparison(model, runs)
    if csv_dir:
        write_csv(result, Path(csv_dir))
    if plot_dir:
        from .plots import plot_fig3

        plot_fig3(result, Path(plot_dir))
    return result


def write_csv(result: Comparison, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    n = result.model.n
    for run in result.runs:
        path = folder / f"{result.model.name}_subject{run.subject}_{run.controller}.csv"
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            cols = ["t", "status"] + [f"{p}_{i}" for p in ("q", "q_meas", "q_d", "v", "qd_d",
                                                          "tau") for i in range(n)]
            w.writerow(cols)
            for k in range(run.t.size):
                w.writerow([f"{run.t[k]:.6f}", run.status[k]] + [
                    f"{x:.10g}" for arr in (run.q, run.q_meas, run.q_d, run.v, run.qd_d, run.tau)
                    for x in arr[k]])


def print_table(result: Comparison) -> None:
    """Table 3 analogue with the paper's figures beside and the proposed/SOSMC ratios."""
    by = {(r.subject, r.controller): r.metrics() for r in result.runs}
    print("Table 3 analogue: RMS over the exercised joints and all samples (definitions in "
          "verify/simulate.py)")
    print(f"{'subject':>7} {'controller':>10} {'rms err (deg)':>14} {'paper':>8} "
          f"{'rms tau (N m)':>14} {'paper':>8} {'|dtau| (N m)':>12} {'>50 Hz':>8} {'sat':>6}")
    for (s, c), m in sorted(by.items()):
        pe, pt = PAPER_TABLE3.get(s, {}).get(c, (float("nan"), float("nan")))
        ch = m["chattering"]
        print(f"{s:>7} {c:>10} {m['rms_error_deg']:>14.4f} {pe:>8.4f} {m['rms_torque_nm']:>14.4f}"
              f" {pt:>8.4f} {ch['mean_abs_dtau_nm']:>12.2e} {ch['power_above_50hz']:>8.2%}"
              f" {m['saturated_share']:>6.1%}")
    for s in sorted({s for s, _ in by}):
        if (s, "nsotsmc") in by and (s, "sosmc") in by:
            a, b = by[(s, "nsotsmc")], by[(s, "sosmc")]
            pe = PAPER_TABLE3[s]["nsotsmc"][0] / PAPER_TABLE3[s]["sosmc"][0]
            pt = PAPER_TABLE3[s]["nsotsmc"][1] / PAPER_TABLE3[s]["sosmc"][1]
            print(f"subject {s}: proposed/SOSMC error {a['rms_error_deg'] / b['rms_error_deg']:.3f}"
                  f" (paper {pe:.3f}), torque {a['rms_torque_nm'] / b['rms_torque_nm']:.3f}"
                  f" (paper {pt:.3f})")
