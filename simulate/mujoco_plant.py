"""MuJoCo as an independent plant: the world written as MJCF and stepped by MuJoCo's own RK4.

The chain becomes nested bodies, one per joint frame (body i sits at the joint's pre-motion
placement in body i-1, a hinge or slide along its z axis), each with the world's true inertial
(mass, COM, full inertia about the COM: from the same `theta` the C plant reads), no geoms and
contacts off. Mapped joint by joint: `armature` (MuJoCo adds it to the diagonal of M, as the
world does), `damping` = the viscous coefficient and `frictionloss` = the Coulomb level.

Where MuJoCo is *not* the world, by design: its friction loss is dry friction solved as a soft
constraint, not the world's tanh(v / 0.01) smoothing, and its damping is applied inside its own
step. Applied forces are held over each MuJoCo step, so the disturbance is taken at the step's
midpoint (the world's RK4 reads it at both ends and the middle). With friction and disturbance
off, the two engines integrate the same ODE and agree to round-off (tests/test_plants.py).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
from smcgen.derive.errors import ModelError
from smcgen.derive.kinematics import build_chain
from smcgen.derive.parameters import nominal_theta
from smcgen.derive.robot import RobotModel

from .exercise import Exercise
from .loop import ControllerLike, Run, simulate
from .world import World


def _num(x: float) -> str:
    return repr(float(x))


def _vec(values: Any) -> str:
    return " ".join(_num(v) for v in np.ravel(values))


def world_mjcf(model: RobotModel, world: World, timestep: float, friction: bool = True) -> str:
    """The MJCF of `world`; `friction=False` writes no damping or friction loss."""
    return mjcf(model, world.theta, world.viscous if friction else 0 * world.viscous,
                world.coulomb if friction else 0 * world.coulomb, timestep)


def model_mjcf(model: RobotModel, timestep: float) -> str:
    """The MJCF of the model itself (its own inertias, armature and friction): `smcgen mjcf`."""
    return mjcf(model, nominal_theta(model), model.viscous,
                model.coulomb, timestep)


def mjcf(model: RobotModel, theta: np.ndarray, viscous: np.ndarray, coulomb: np.ndarray,
         timestep: float) -> str:
    """Nested bodies at the joint frames with the standard parameters `theta` (n x 11)."""
    chain = build_chain(model)
    lines = [f'<mujoco model="{model.name}">',
             '  <compiler angle="radian"/>',
             f'  <option timestep="{_num(timestep)}" integrator="RK4" '
             f'gravity="{_vec(model.gravity)}">',
             '    <flag contact="disable"/>',
             '  </option>',
             '  <worldbody>']
    indent = "    "
    for i, joint in enumerate(model.joints):
        pl = chain.placements[i]
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(pl.R).ravel())
        th = theta[i]
        m, h = th[0], th[1:4]
        c = h / m
        I_o = np.array([[th[4], th[5], th[6]], [th[5], th[7], th[8]], [th[6], th[8], th[9]]])
        I_c = I_o - m * (c @ c * np.eye(3) - np.outer(c, c))
        inertial = _inertial(model, i, c, m, I_c)
        kind = joint.motion.mjcf_type
        damping, loss = viscous[i], coulomb[i]
        lines += [f'{indent}<body name="{joint.name}_body" pos="{_vec(pl.p)}" '
                  f'quat="{_vec(quat)}">',
                  f'{indent}  <joint name="{joint.name}" type="{kind}" axis="0 0 1" '
                  f'armature="{_num(th[10])}" damping="{_num(damping)}" '
                  f'frictionloss="{_num(loss)}"/>',
                  f'{indent}  {inertial}']
        indent += "  "
    for _ in model.joints:
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    lines += ["  </worldbody>", "</mujoco>", ""]
    return "\n".join(lines)


def _inertial(model: RobotModel, i: int, com: np.ndarray, mass: float, I_c: np.ndarray) -> str:
    """The body's <inertial>. MuJoCo refuses principal moments with A + B < C; a body exactly on
    that bound (a lamina, a rod: Stanford's links 4 and 5) lands a rounding below it, so it is
    written in its principal axes with C = A + B (a change of ~1e-17 of it); a body clearly
    beyond the bound (PUMA 560's published link 3, which its model file waives) is refused:
    MuJoCo could only change it (balanceinertia)."""
    moments, axes = np.linalg.eigh(I_c)
    if moments[0] + moments[1] < moments[2] * (1 - 1e-12):
        raise ModelError(model.path, f"links[{i}].inertia", "the body's principal moments "
                         f"{', '.join(f'{x:.4g}' for x in moments)} break the triangle "
                         "inequality: MuJoCo refuses such a body (or changes it with "
                         "balanceinertia), so there is no faithful MJCF of it")
    if moments[0] + moments[1] >= moments[2]:
        full = [I_c[0, 0], I_c[1, 1], I_c[2, 2], I_c[0, 1], I_c[0, 2], I_c[1, 2]]
        return f'<inertial pos="{_vec(com)}" mass="{_num(mass)}" fullinertia="{_vec(full)}"/>'
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(axes).ravel())
    diag = [moments[0], moments[1], moments[0] + moments[1]]
    return (f'<inertial pos="{_vec(com)}" mass="{_num(mass)}" quat="{_vec(quat)}" '
            f'diaginertia="{_vec(diag)}"/>')


class MujocoPlant:
    """The world in MuJoCo, stepped `substeps` times per sample with the torque held."""

    def __init__(self, model: RobotModel, world: World, friction: bool = True,
                 disturbance: bool = True) -> None:
        self.model, self.world = model, world
        td = model.controller.sample_time if model.controller else 1e-3
        self.mj = mujoco.MjModel.from_xml_string(
            world_mjcf(model, world, td / world.substeps, friction))
        self.data = mujoco.MjData(self.mj)
        self.disturbance = disturbance

    def advance(self, world: World, q: np.ndarray, v: np.ndarray, tau: np.ndarray, t: float,
                h: float, substeps: int,
                extra: Callable[[float, np.ndarray, np.ndarray], Any] | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        m, d = self.mj, self.data
        m.opt.timestep = h
        d.qpos[:], d.qvel[:] = q, v
        for s in range(substeps):
            mid = t + s * h + 0.5 * h
            load = world.disturbance(mid) if self.disturbance else 0.0
            push = extra(mid, d.qpos, d.qvel) if extra else 0.0
            d.qfrc_applied[:] = tau - load - push
            mujoco.mj_step(m, d)
        return d.qpos.copy(), d.qvel.copy()

    def run(self, exercise: Exercise, controller: ControllerLike, label: str,
            duration: float | None = None, seed: int = 1) -> Run:
        return simulate(self.model, self.world, exercise, controller, label, duration, seed,
                        plant=self.advance)
