"""Recording in simulation: a trajectory tracked on a scenario's true world, written as data.

What a test bench would log: the encoder's positions and the efforts the controller applied,
at the controller's sample time. The world (simulate/world.py) is the robot the model does not
know, with friction, the wearer's disturbance and the quantising encoder, so identification
from this file faces the same kinds of error as from a real one.
"""

from __future__ import annotations

import csv
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
from smcgen.codegen.generate import generate
from smcgen.derive.errors import ModelError
from smcgen.derive.regressor import PARAMETER_NAMES, PARAMS_PER_JOINT, Regressor
from smcgen.derive.robot import RobotModel
from smcgen.fileio.atomic import replacing
from smcgen.fileio.folder import write
from smcgen.laws import gains_of_set, law_set
from smcgen.simulate.c_plant import CLoop
from smcgen.simulate.loop import Run
from smcgen.simulate.scenario import load_scenario
from smcgen.simulate.world import World, build_world

# The bench's position loop, what `record` tracks with unless a law is named: computed torque
# on the prior model, critically damped, each joint as stiff as its friction needs. The data
# must show every joint following the excitation, and an error e costs wn^2 M0 e of torque:
# joint i gets the wn that holds the friction its drive plausibly has (identification's prior
# size for it: the model's, or 5 % of the drive limit) within SERVO_ERROR, between
# SERVO_SOFTEST and SERVO_STIFFEST over the sample time. A light wrist (5e-5 kg m^2 against
# 0.2 N m) gets the ceiling, 500 rad/s at 2 kHz, where the paper's gains behind a 20 Hz
# estimator leave it 100 degrees behind; a UR5 shoulder the floor. Velocity from the low-pass
# estimator at SERVO_CUTOFF of the sample rate: backward differences of a 2,000-count encoder
# make the approach's first acceleration quantisation over T^2, which computed torque feeds
# forward (ETS-MARSE's wrists at their 8 N m limits from the first sample); and no stiffer
# than needed, because the encoder's noise through the derivative gain shakes the joint, and
# that jitter under the Coulomb sign reads as viscous friction.
SERVO = "computed_torque"
SERVO_ERROR = 0.01  # rad
SERVO_SOFTEST = 0.05  # wn T
SERVO_STIFFEST = 0.25
SERVO_CUTOFF = 0.1  # of the sample rate: 200 Hz at 2 kHz, 2.5 times the stiffest wn (80 Hz)


def servo(model: RobotModel, posture: np.ndarray) -> RobotModel:
    """`model` with the recording's controller in place of its own, tuned at `posture`."""
    from .estimate import own_inertia, prior_sizes, typical_length
    from .workflow import prior_parameters

    c = model.controller
    assert c is not None
    laws = law_set([SERVO])
    gains = {g.name: c.gains.get(g.name, g.default_value(model.n)) for g in gains_of_set(laws)}
    prior = prior_parameters(model)
    inertia = own_inertia(Regressor(model), prior, posture[None, :])
    friction = prior_sizes(model, prior, typical_length(model), inertia).reshape(
        model.n, PARAMS_PER_JOINT)[:, PARAMETER_NAMES.index("fc")]
    ceiling = min(SERVO_STIFFEST / c.sample_time,
                  0.5 * next(g for g in laws[0].gains if g.name == "wn").high)
    wn = np.sqrt(friction / (np.maximum(inertia, 1e-300) * SERVO_ERROR))
    gains["wn"] = np.clip(wn, SERVO_SOFTEST / c.sample_time, ceiling)
    gains["zeta"] = np.ones(model.n)
    return replace(model, controller=replace(
        c, estimator="lowpass", lowpass_cutoff_hz=SERVO_CUTOFF / c.sample_time,
        lowpass_damping=0.7071, laws=(SERVO,), gains=gains))


def record(model: RobotModel, trajectory, case: int | None = None, law: str | None = None,
           seed: int = 1, generated: Path | None = None, scenario: str | None = None,
           duration: float | None = None) -> tuple[Run, World]:
    """Track `trajectory` (anything with start, duration, table) on the native loop, in the
    world of `case` (the scenario's first by default): with `law` of the controller generated
    in `generated`, or, without a law, with the bench's servo (`servo`), generated here."""
    sc = load_scenario(model, scenario)
    world = build_world(model, sc.world, sc.case(case) if case is not None else sc.cases[0])
    length = duration or trajectory.duration + 0.5
    if law is None:
        bench = servo(model, np.asarray(trajectory.start, dtype=float))
        with tempfile.TemporaryDirectory(prefix="smcgen-servo-") as folder:
            code = Path(folder) / model.name
            write(generate(bench, kernels="controller").files, code, model.name)
            run = CLoop(bench, code).run(world, trajectory, SERVO, seed=seed, duration=length)
        check_within_range(run, model, f"the servo ({SERVO} on the prior)")
        return run, world
    run = CLoop(model, generated).run(world, trajectory, law, seed=seed, duration=length)
    check_within_range(run, model, law)
    return run, world


RANGE_SLACK = 0.02  # of a joint's span: how far past a limit a tracking error may carry it


def check_within_range(run: Run, model: RobotModel, law: str) -> None:
    """Refuse a recording in which the arm left a joint's range: a real one would have hit its
    stop, and the data describe a controller that did not follow the trajectory, not the
    robot's dynamics along it."""
    for i, joint in enumerate(model.joints):
        lo, hi = joint.q_min, joint.q_max
        if not (np.isfinite(lo) and np.isfinite(hi)):
            continue
        slack = RANGE_SLACK * (hi - lo)
        out = np.flatnonzero((run.q[:, i] < lo - slack) | (run.q[:, i] > hi + slack))
        if out.size:
            k = int(out[0])
            err = np.abs(run.q[:, i] - run.q_d[:, i]).max()
            unit = joint.motion.position_unit
            raise ModelError(model.path, f"joints.{joint.name}", f"while recording, {law} let "
                             f"the joint leave its range [{lo:.4g}, {hi:.4g}] (at "
                             f"{run.q[k, i]:.4g} {unit}, t = {run.t[k]:.3f} s; its largest "
                             f"tracking error {err:.3g} {unit}): a real arm would have hit "
                             "its stop, and the data would describe the controller, not the "
                             "robot (a longer --period, fewer --harmonics, or gains that "
                             "track this world)")


def write_recording(run: Run, model: RobotModel, path: Path) -> None:
    """t, q_<joint> (as the encoders read them) and tau_<joint> (as applied)."""
    names = [j.name for j in model.joints]
    with replacing(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", *(f"q_{nm} [{j.motion.position_unit}]"
                           for nm, j in zip(names, model.joints, strict=True)),
                    *(f"tau_{nm} [{j.motion.effort_unit}]"
                      for nm, j in zip(names, model.joints, strict=True))])
        for k in range(run.t.size):
            w.writerow([f"{run.t[k]:.9g}", *(repr(float(v)) for v in run.q_meas[k]),
                        *(repr(float(v)) for v in run.tau[k])])
