"""A hidden-truth world for an arm smcgen ships no scenario for: the robot a user's bench would
be, written as a scenario file beside the model (the issue's goals for identification).

Masses x0.7..1.4 and centres of mass moved 20-30 % (per link, in a fixed pattern); a payload
of 15 % of the arm's mass at the hand (`payload_link`; case 2: 1.5 times it, which the data
never see); an armature per joint of the inertia its joint moves at the exercise's start (a
geared drive's rotor, which a URDF omits); viscous and Coulomb friction of 2 % of the drive
limit (over the velocity limit); encoder quantisation of 2000 counts on 100:1 drives with
noise; a process disturbance of 0.2 % of each drive limit at two frequencies the excitation
does not contain (at 1 %, a UR3 shoulder's 3.3 N m, half its Coulomb friction, it biases the
viscous/Coulomb split: the held-out error is then 19 % of the prior's, not 10)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from smcgen.derive.regressor import Regressor
from smcgen.derive.robot import RobotModel
from smcgen.identify.estimate import own_inertia
from smcgen.identify.workflow import prior_parameters
from smcgen.simulate.scenario import generic_scenario

DISTURBANCE = 0.002  # of each drive limit: a process disturbance well below the friction
MASS = (0.4, -0.3, 0.25, -0.2, 0.3, -0.25, 0.35, -0.15)
COM = (-0.2, 0.25, -0.3, 0.2, -0.25, 0.3, -0.2, 0.25)


def _list(values) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def payload_link(model: RobotModel) -> str:
    """Where the payload is held: the last link, unless the last joint is a gripper's (Z1's
    jointGripper, SO-100's jaw), whose finger would then carry it; then the hand it hangs on."""
    last = model.joints[-1].name.lower()
    if model.n > 1 and ("grip" in last or "jaw" in last):
        return model.links[-2].name
    return model.links[-1].name


def hidden_world(model: RobotModel) -> str:
    n = model.n
    ex = generic_scenario(model).exercise
    names = [j.name for j in model.joints]
    tau = model.tau_max
    qd = np.where(np.isfinite(model.qd_max), model.qd_max, 3.0)
    armature = own_inertia(Regressor(model), prior_parameters(model), ex.start[None, :])
    mass = sum(lk.mass for lk in model.links)
    phase = np.linspace(0.3, 2.9, n)
    moves = ",\n".join(f'  {{ joint = "{names[j]}", amplitude = {float(np.degrees(a))!r}, '
                       f'label = "{names[j]}" }}' for j, a in zip(ex.joints, ex.amplitude,
                                                                  strict=True))
    return f"""format = 1
robot = "{model.name}"

[exercise]
angle_unit = "deg"
start = {_list(np.degrees(ex.start))}
moves = [
{moves},
]
stroke = {ex.stroke!r}
repetitions = {ex.repetitions}
rest = {ex.rest!r}

[world]
mass_error = {_list(MASS[i % len(MASS)] for i in range(n))}
com_error = {_list(COM[i % len(COM)] for i in range(n))}
armature_error = {_list(np.zeros(n))}
armature_added = {_list(armature)}
viscous_added = {_list(0.02 * tau / qd)}
coulomb_added = {_list(0.02 * tau)}
coulomb_smoothing = 0.01
substeps = 10
gear_ratio = {_list(np.full(n, 100.0))}
encoder_counts = 2000
encoder_noise_counts = 0.25

[world.disturbance]
amplitude = {_list(DISTURBANCE * tau)}
frequency = [0.35, 1.3]
weight = [0.6, 0.4]
phase = [{_list(phase)}, {_list(phase[::-1] * 1.7)}]

[[world.payloads]]
link = "{payload_link(model)}"
mass = {float(0.15 * mass)!r}
com = [0, 0, 0.02]
inertia = {_list(np.full(3, 0.15 * mass * 0.03**2))}

[[cases]]
number = 1
note = "the bench: a payload of 15 % of the arm's mass"

[[cases]]
number = 2
note = "1.5 times that payload, never recorded"
payload_scale = 1.5
"""


def write_hidden_world(model: RobotModel, folder: Path) -> Path:
    """The scenario file beside the model, where smcgen finds it (scenario_path)."""
    from smcgen.simulate.scenario import scenario_path

    path = scenario_path(model)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(hidden_world(model))
    return path
