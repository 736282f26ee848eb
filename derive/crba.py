"""The composite-rigid-body algorithm: the joint-space inertia M(q) in joint frames, for the
kernels' M0 (known bodies, derive/dynamics.py) and the plant's M(q, theta) (derive/plant.py).

Each body enters by its mass, first moment m c and inertia about its joint-frame origin, in
joint-frame axes; the joints through their kinds (derive/joints.py).
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca

from .joints import cross
from .kinematics import Chain, JointVars, joint_offsets, joint_rotations


def _skew(v: ca.SX) -> ca.SX:
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]),
                      ca.horzcat(-v[1], v[0], 0))


def composite_inertia(chain: Chain, v: JointVars, mass: Sequence, h: Sequence,
                      inertia: Sequence, armature: Sequence) -> ca.SX:
    """M(q) from each body's mass, first moment and inertia about its frame origin (constants
    or symbols), armature on the diagonal."""
    n = v.c.numel()
    Rs = joint_rotations(chain, v)
    ps = joint_offsets(chain, v)
    mass, h, inertia = list(mass), list(h), list(inertia)
    for j in reversed(range(1, n)):
        R = Rs[j]
        p = ps[j]
        hr = ca.mtimes(R, h[j])
        Sp, Sh = _skew(p), _skew(hr)
        inertia[j - 1] = (inertia[j - 1] + ca.mtimes([R, inertia[j], R.T])
                          - mass[j] * ca.mtimes(Sp, Sp) - ca.mtimes(Sp, Sh) - ca.mtimes(Sh, Sp))
        h[j - 1] = h[j - 1] + mass[j] * p + hr
        mass[j - 1] = mass[j - 1] + mass[j]
    M = ca.SX.zeros(n, n)
    # Column i: the spatial force composite body i needs for a unit acceleration of joint i,
    # carried down the chain and projected on each joint below.
    for i, kind in enumerate(chain.kinds):
        force, moment = kind.unit_force(mass[i], h[i], inertia[i])
        M[i, i] = kind.effort(force, moment) + armature[i]
        for j in reversed(range(i)):
            R = Rs[j + 1]
            p = ps[j + 1]
            force = ca.mtimes(R, force)
            moment = ca.mtimes(R, moment) + cross(p, force)
            M[i, j] = chain.kinds[j].effort(force, moment)
            M[j, i] = M[i, j]
    return M


def crba(chain: Chain, v: JointVars) -> ca.SX:
    """The model's M0(q): its own bodies, constants folded in."""
    n = len(chain.kinds)
    return composite_inertia(chain, v, [ca.SX(chain.mass[i]) for i in range(n)],
                             [ca.SX(ca.DM(chain.first_moment[i])) for i in range(n)],
                             [ca.SX(ca.DM(chain.inertia_origin[i])) for i in range(n)],
                             list(chain.armature))
