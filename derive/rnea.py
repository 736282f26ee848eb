"""The recursive Newton-Euler algorithm in joint frames: the one recursion behind the kernels'
RNEA, G0 and C0 qd (derive/dynamics.py), the simulator's plant and identification's regressor
(derive/plant.py, derive/regressor.py).

The joints are visited through their kinds (derive/joints.py); the bodies through their wrench,
so the same recursion serves known inertias (the controller's model, constants folded in) and
inertias that are inputs (the plant's theta, in which the result stays linear).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import casadi as ca

from .joints import cross
from .kinematics import Chain, JointVars, joint_offsets, joint_rotations


class Body(Protocol):
    def wrench(self, a: ca.SX, w: ca.SX, wd: ca.SX) -> tuple[ca.SX, ca.SX]:
        """(force, moment about the frame origin) that accelerates the body, from the frame's
        linear acceleration a, angular velocity w and angular acceleration wd."""
        ...


@dataclass(frozen=True)
class KnownBody:
    """A body of known inertia, in centre-of-mass form: with the numbers folded in as constants
    this is the cheaper form for the generated kernels."""

    mass: float
    com: ca.DM  # joint frame
    inertia: ca.DM  # about the COM, joint-frame axes

    def wrench(self, a: ca.SX, w: ca.SX, wd: ca.SX) -> tuple[ca.SX, ca.SX]:
        c, Ic = self.com, self.inertia
        ac = a + cross(wd, c) + cross(w, cross(w, c))
        F = self.mass * ac
        return F, ca.mtimes(Ic, wd) + cross(w, ca.mtimes(Ic, w)) + cross(c, F)


@dataclass(frozen=True)
class ParametricBody:
    """A body whose standard parameters are expressions (mass m, first moment h = m c, inertia I
    about the frame origin): the first-moment form, linear in them."""

    mass: ca.SX
    h: ca.SX
    inertia: ca.SX

    def wrench(self, a: ca.SX, w: ca.SX, wd: ca.SX) -> tuple[ca.SX, ca.SX]:
        m, h, inertia = self.mass, self.h, self.inertia
        return (m * a + cross(wd, h) + cross(w, cross(w, h)),
                ca.mtimes(inertia, wd) + cross(w, ca.mtimes(inertia, w)) + cross(h, a))


def known_bodies(chain: Chain) -> list[KnownBody]:
    return [KnownBody(float(chain.mass[i]), ca.DM(chain.com[i]), ca.DM(chain.inertia[i]))
            for i in range(len(chain.kinds))]


def newton_euler(chain: Chain, v: JointVars, qd: ca.SX, qdd: ca.SX, bodies: Sequence[Body],
                 armature: Sequence[float] | None = None, gravity: bool = True) -> ca.SX:
    """Joint efforts M qdd + C qd + G (+ armature qdd when given): a torque about the axis for
    a revolute joint, a force along it for a prismatic one."""
    n = qd.numel()
    Rs = joint_rotations(chain, v)
    ps = joint_offsets(chain, v)
    w = ca.SX.zeros(3)
    wd = ca.SX.zeros(3)
    # The base accelerates upwards at -g: gravity acts on every body without a separate term.
    a = -ca.DM(chain.gravity) if gravity else ca.SX.zeros(3)
    forces, moments = [], []
    for i, kind in enumerate(chain.kinds):
        Et = Rs[i].T
        p = ps[i]
        a = ca.mtimes(Et, a + cross(wd, p) + cross(w, cross(w, p)))
        w, wd, a = kind.propagate(ca.mtimes(Et, w), ca.mtimes(Et, wd), a, qd[i], qdd[i])
        F, N = bodies[i].wrench(a, w, wd)
        forces.append(F)
        moments.append(N)
    tau = [None] * n
    f, m = forces[-1], moments[-1]
    for i in reversed(range(n)):
        if i + 1 < n:
            f_c = ca.mtimes(Rs[i + 1], f)
            m = moments[i] + ca.mtimes(Rs[i + 1], m) + cross(ps[i + 1], f_c)
            f = forces[i] + f_c
        tau[i] = chain.kinds[i].effort(f, m)
        if armature is not None:
            tau[i] = tau[i] + armature[i] * qdd[i]
    return ca.vertcat(*tau)
