"""Recording in simulation: a trajectory tracked on a scenario's true world, written as data.

What a test bench would log: the encoder's positions and the efforts the controller applied,
at the controller's sample time. The world (simulate/world.py) is the robot the model does not
know, with friction, the wearer's disturbance and the quantising encoder, so identification
from this file faces the same kinds of error as from a real one.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from smcgen.derive.errors import ModelError
from smcgen.derive.robot import RobotModel
from smcgen.fileio.atomic import replacing
from smcgen.simulate.c_plant import CLoop
from smcgen.simulate.loop import Run
from smcgen.simulate.scenario import load_scenario
from smcgen.simulate.world import World, build_world


def record(model: RobotModel, trajectory, case: int | None = None, law: str = "nsotsmc",
           seed: int = 1, generated: Path | None = None, scenario: str | None = None,
           duration: float | None = None) -> tuple[Run, World]:
    """Track `trajectory` (anything with start, duration, table) with the generated
    controller on the native loop, in the world of `case` (the scenario's first by default)."""
    sc = load_scenario(model, scenario)
    world = build_world(model, sc.world, sc.case(case) if case is not None else sc.cases[0])
    run = CLoop(model, generated).run(world, trajectory, law, seed=seed,
                                      duration=duration or trajectory.duration + 0.5)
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
