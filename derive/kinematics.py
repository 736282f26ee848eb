"""DH rows as joint frames: every joint is `A_i · RotZ(q_i + offset_i) · B_i` with constant A, B.

Modified DH (Craig):  A = RotX(alpha_{i-1}) TransX(a_{i-1}),  B = TransZ(d_i)
Standard DH:          A = I,  B = TransZ(d_i) TransX(a_i) RotX(alpha_i)

The *joint frame* J_i = (previous) · A_i · RotZ(theta_i) has the joint axis as its z axis and its
origin on the axis, for both conventions. Dynamics run in joint frames, where each parent-to-child
step is a constant placement `B_{i-1} A_i` followed by a rotation about z; the DH link frame is
J_i · B_i. Constant placements are built and composed in exact sympy arithmetic and rounded
once at the end: multiples of pi/2 give exact 0 and ±1 (no 6e-17 residues), and no number that
reaches the generated code passes through BLAS or libm, whose last digits vary by CPU.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import sympy as sp

from .model import Joint, RobotModel


def to_float(value: sp.Expr) -> float:
    """The one way an exact value becomes a double: evaluated to 40 digits in software (mpmath)
    and rounded, so the result is the same on every machine (no BLAS, no libm)."""
    if isinstance(value, sp.Rational):
        return float(value)  # correctly rounded
    return float(sp.N(value, 40))


def _floats(m: sp.MatrixBase) -> np.ndarray:
    return np.array([[to_float(v) for v in row] for row in m.tolist()]).reshape(m.shape)


@dataclass(frozen=True)
class Placement:
    """A constant rigid transform x_parent = R x_child + p, held exactly (sympy) and composed
    exactly, so every number that reaches the generated code is rounded once, by `to_float`."""

    R_exact: sp.ImmutableMatrix
    p_exact: sp.ImmutableMatrix

    def __matmul__(self, other: Placement) -> Placement:
        return Placement(sp.ImmutableMatrix(self.R_exact * other.R_exact),
                         sp.ImmutableMatrix(self.R_exact * other.p_exact + self.p_exact))

    @property
    def R(self) -> np.ndarray:
        return _floats(self.R_exact)

    @property
    def p(self) -> np.ndarray:
        return _floats(self.p_exact).ravel()

    @staticmethod
    def make(R: sp.MatrixBase | None = None, p: sp.MatrixBase | None = None) -> Placement:
        return Placement(sp.ImmutableMatrix(R if R is not None else sp.eye(3)),
                         sp.ImmutableMatrix(p if p is not None else sp.zeros(3, 1)))

    @staticmethod
    def identity() -> Placement:
        return Placement.make()


def _rot_x(angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_z(angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def dh_split(joint: Joint, convention: str) -> tuple[Placement, Placement]:
    """(A, B) of `A · RotZ(q + offset) · B` for one DH row; the offset is folded into A."""
    off = Placement.make(_rot_z(joint.theta_offset))
    a, d = joint.a, joint.d
    if convention == "modified":
        A = Placement.make(_rot_x(joint.alpha), sp.Matrix([a, 0, 0]))
        B = Placement.make(p=sp.Matrix([0, 0, d]))
    else:
        A = Placement.identity()
        B = Placement.make(_rot_x(joint.alpha), sp.Matrix([a, 0, d]))
    return A @ off, B


def _skew(v: sp.MatrixBase) -> sp.Matrix:
    return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


@dataclass(frozen=True)
class Chain:
    """The serial chain in joint frames: what both the dynamics and the exporters consume.
    Every array is rounded once from exact values (see `to_float`)."""

    placements: tuple[Placement, ...]  # J_{i-1} -> J_i before the joint rotation (J_{-1} = base)
    to_link: tuple[Placement, ...]  # J_i -> DH link frame i (B_i)
    mass: np.ndarray  # (n,)
    com: np.ndarray  # (n, 3) in joint frames
    inertia: np.ndarray  # (n, 3, 3) about the COM, joint-frame axes
    first_moment: np.ndarray  # (n, 3) mass * com
    inertia_origin: np.ndarray  # (n, 3, 3) about the joint-frame origin (parallel axes)
    armature: np.ndarray  # (n,)
    gravity: np.ndarray  # (3,) base frame


def build_chain(model: RobotModel) -> Chain:
    placements, to_link = [], []
    prev_b = Placement.identity()
    coms, inertias, moments, origins = [], [], [], []
    for joint, link in zip(model.joints, model.links, strict=True):
        A, B = dh_split(joint, model.convention)
        placements.append(prev_b @ A)
        to_link.append(B)
        com = B.R_exact * link.com_exact + B.p_exact
        inertia = B.R_exact * link.inertia_exact * B.R_exact.T
        sk = _skew(com)
        coms.append(_floats(com).ravel())
        inertias.append(_floats(inertia))
        moments.append(_floats(link.mass_exact * com).ravel())
        origins.append(_floats(inertia - link.mass_exact * sk * sk))
        prev_b = B
    return Chain(
        placements=tuple(placements),
        to_link=tuple(to_link),
        mass=np.array([lk.mass for lk in model.links]),
        com=np.array(coms),
        inertia=np.array(inertias),
        first_moment=np.array(moments),
        inertia_origin=np.array(origins),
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
