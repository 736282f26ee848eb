"""DH rows as joint frames: every joint is `A_i · RotZ(q_i + offset_i) · B_i` with constant A, B.

Modified DH (Craig):  A = RotX(alpha_{i-1}) TransX(a_{i-1}),  B = TransZ(d_i)
Standard DH:          A = I,  B = TransZ(d_i) TransX(a_i) RotX(alpha_i)

The *joint frame* J_i = (previous) · A_i · RotZ(theta_i) has the joint axis as its z axis and its
origin on the axis, for both conventions. Dynamics run in joint frames, where each parent-to-child
step is a constant placement `B_{i-1} A_i` followed by a rotation about z; the DH link frame is
J_i · B_i. Constant rotations are built from exact sympy values, so multiples of pi/2 give exact
0 and ±1 and no 6e-17 residues reach the generated code.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import sympy as sp

from .model import Joint, RobotModel


@dataclass(frozen=True)
class Placement:
    """A constant rigid transform: x_parent = R x_child + p."""

    R: np.ndarray
    p: np.ndarray

    def __matmul__(self, other: Placement) -> Placement:
        return Placement(self.R @ other.R, self.R @ other.p + self.p)

    @staticmethod
    def identity() -> Placement:
        return Placement(np.eye(3), np.zeros(3))


def exact_cos_sin(angle: sp.Expr) -> tuple[float, float]:
    return float(sp.cos(angle)), float(sp.sin(angle))


def _rot_x(angle: sp.Expr) -> np.ndarray:
    c, s = exact_cos_sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(angle: sp.Expr) -> np.ndarray:
    c, s = exact_cos_sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def dh_split(joint: Joint, convention: str) -> tuple[Placement, Placement]:
    """(A, B) of `A · RotZ(q + offset) · B` for one DH row; the offset is folded into A."""
    off = _rot_z(joint.theta_offset)
    a, d = float(joint.a), float(joint.d)
    if convention == "modified":
        A = Placement(_rot_x(joint.alpha), np.array([a, 0.0, 0.0]))
        B = Placement(np.eye(3), np.array([0.0, 0.0, d]))
    else:
        A = Placement.identity()
        B = Placement(_rot_x(joint.alpha), np.array([a, 0.0, d]))
    return A @ Placement(off, np.zeros(3)), B


@dataclass(frozen=True)
class Chain:
    """The serial chain in joint frames: what both the dynamics and the exporters consume."""

    placements: tuple[Placement, ...]  # J_{i-1} -> J_i before the joint rotation (J_{-1} = base)
    to_link: tuple[Placement, ...]  # J_i -> DH link frame i (B_i)
    mass: np.ndarray  # (n,)
    com: np.ndarray  # (n, 3) in joint frames
    inertia: np.ndarray  # (n, 3, 3) about the COM, joint-frame axes
    armature: np.ndarray  # (n,)
    gravity: np.ndarray  # (3,) base frame


def build_chain(model: RobotModel) -> Chain:
    placements, to_link = [], []
    prev_b = Placement.identity()
    coms, inertias = [], []
    for joint, link in zip(model.joints, model.links, strict=True):
        A, B = dh_split(joint, model.convention)
        placements.append(prev_b @ A)
        to_link.append(B)
        coms.append(B.R @ link.com + B.p)
        inertias.append(B.R @ link.inertia @ B.R.T)
        prev_b = B
    return Chain(
        placements=tuple(placements),
        to_link=tuple(to_link),
        mass=np.array([lk.mass for lk in model.links]),
        com=np.array(coms),
        inertia=np.array(inertias),
        armature=model.armature,
        gravity=model.gravity,
    )


def rot_z_sx(c: ca.SX, s: ca.SX) -> ca.SX:
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def joint_rotations(chain: Chain, c: ca.SX, s: ca.SX) -> list[ca.SX]:
    """R_i: parent joint frame -> joint frame i (x_parent = R_i x_i), constants folded in.
    c, s stand for cos(q), sin(q) (see dynamics.py: why they are symbols of their own)."""
    return [ca.mtimes(ca.DM(pl.R), rot_z_sx(c[i], s[i])) for i, pl in enumerate(chain.placements)]


def forward_kinematics(chain: Chain, c: ca.SX, s: ca.SX) -> list[ca.SX]:
    """4x4 base-frame poses of every DH link frame."""
    R = ca.SX.eye(3)
    p = ca.SX.zeros(3)
    poses = []
    for i, Ri in enumerate(joint_rotations(chain, c, s)):
        p = p + ca.mtimes(R, ca.DM(chain.placements[i].p))
        R = ca.mtimes(R, Ri)
        B = chain.to_link[i]
        T = ca.SX.eye(4)
        T[:3, :3] = ca.mtimes(R, ca.DM(B.R))
        T[:3, 3] = p + ca.mtimes(R, ca.DM(B.p))
        poses.append(T)
    return poses
