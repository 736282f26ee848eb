"""Joints as joint frames: every joint is `A_i · Motion_i(q_i) · B_i` with constant A, B, where the
motion is RotZ(q_i) (revolute) or TransZ(q_i) (prismatic).

Modified DH (Craig):  A = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(offset),  B = TransZ(d_i)
Standard DH:          A = RotZ(offset),  B = TransZ(d_i) TransX(a_i) RotX(alpha_i)
Origin and axis:      A = Trans(xyz) Rz(y) Ry(p) Rx(r) R_axis,  B = R_axis^T   (URDF)

(for a prismatic DH joint q adds to d, which commutes with TransZ). R_axis is a fixed rotation
taking z to the joint axis, so the *joint frame* J_i = (previous) · A_i · Motion_i has the axis as
its z axis and its origin on the axis in every case. Dynamics run in joint frames, where each
parent-to-child step is a constant placement `B_{i-1} A_i` followed by the motion along z; the
link frame (DH, or URDF's child link) is J_i · B_i. Extra frames hang off link frames.

Constant placements are built and composed in exact sympy arithmetic and rounded once at the
end: multiples of pi/2 give exact 0 and ±1 (no 6e-17 residues), and no number that reaches the
generated code passes through BLAS or libm, whose last digits vary by CPU.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import sympy as sp

from .joints import JointKind
from .robot import Joint, Origin, RobotModel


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


def skew(v: sp.MatrixBase) -> sp.Matrix:
    return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _rot_x(angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rot_z(angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def origin_placement(origin: Origin) -> Placement:
    """URDF's <origin xyz rpy>: x_parent = Rz(yaw) Ry(pitch) Rx(roll) x + xyz."""
    r, p, y = origin.rpy
    return Placement.make(_rot_z(y) * _rot_y(p) * _rot_x(r), sp.Matrix(origin.xyz))


def axis_rotation(axis: tuple[sp.Expr, sp.Expr, sp.Expr]) -> sp.Matrix:
    """A rotation R with R z = axis (exact): the shortest one, Rodrigues about z x axis; for
    -z a half turn about x. Axes along ±x, ±y, ±z give permutations with signs."""
    u = sp.Matrix(axis)
    if u[0] == 0 and u[1] == 0:
        return sp.eye(3) if u[2] > 0 else _rot_x(sp.pi)
    k = sp.Matrix([-u[1], u[0], 0])  # z x u, of norm sin(angle)
    K = skew(k)
    return sp.simplify(sp.eye(3) + K + K * K / (1 + u[2]))  # (1 - cos)/sin^2 = 1/(1 + cos)


def joint_split(joint: Joint, convention: str) -> tuple[Placement, Placement]:
    """(A, B) of `A · Motion(q) · B` for one joint (module docstring)."""
    if joint.origin is not None:
        Ra = axis_rotation(joint.axis)
        return origin_placement(joint.origin) @ Placement.make(Ra), Placement.make(Ra.T)
    off = Placement.make(_rot_z(joint.theta_offset))
    a, d = joint.a, joint.d
    if convention == "modified":
        A = Placement.make(_rot_x(joint.alpha), sp.Matrix([a, 0, 0]))
        B = Placement.make(p=sp.Matrix([0, 0, d]))
    else:
        A = Placement.identity()
        B = Placement.make(_rot_x(joint.alpha), sp.Matrix([a, 0, d]))
    return A @ off, B


@dataclass(frozen=True)
class Chain:
    """The serial chain in joint frames: what both the dynamics and the exporters consume.
    Every array is rounded once from exact values (see `to_float`)."""

    placements: tuple[Placement, ...]  # J_{i-1} -> J_i before the joint motion (J_{-1} = base)
    to_link: tuple[Placement, ...]  # J_i -> link frame i (B_i)
    kinds: tuple[JointKind, ...]  # how each joint moves along or about its frame's z
    mass: np.ndarray  # (n,)
    com: np.ndarray  # (n, 3) in joint frames
    inertia: np.ndarray  # (n, 3, 3) about the COM, joint-frame axes
    first_moment: np.ndarray  # (n, 3) mass * com
    inertia_origin: np.ndarray  # (n, 3, 3) about the joint-frame origin (parallel axes)
    armature: np.ndarray  # (n,)
    gravity: np.ndarray  # (3,) base frame
    # extra frames: (link index or -1 for the base, link frame -> frame)
    frames: tuple[tuple[int, Placement], ...] = ()


def build_chain(model: RobotModel) -> Chain:
    placements, to_link = [], []
    prev_b = Placement.identity()
    coms, inertias, moments, origins = [], [], [], []
    for joint, link in zip(model.joints, model.links, strict=True):
        A, B = joint_split(joint, model.convention)
        placements.append(prev_b @ A)
        to_link.append(B)
        com = B.R_exact * link.com_exact + B.p_exact
        inertia = B.R_exact * link.inertia_exact * B.R_exact.T
        sk = skew(com)
        coms.append(_floats(com).ravel())
        inertias.append(_floats(inertia))
        moments.append(_floats(link.mass_exact * com).ravel())
        origins.append(_floats(inertia - link.mass_exact * sk * sk))
        prev_b = B
    return Chain(
        placements=tuple(placements),
        to_link=tuple(to_link),
        kinds=tuple(j.motion for j in model.joints),
        mass=np.array([lk.mass for lk in model.links]),
        com=np.array(coms),
        inertia=np.array(inertias),
        first_moment=np.array(moments),
        inertia_origin=np.array(origins),
        armature=model.armature,
        gravity=model.gravity,
        frames=tuple((f.parent, origin_placement(f.origin)) for f in model.frames),
    )


@dataclass(frozen=True)
class JointVars:
    """The joint coordinates as the expressions see them: c = cos(q) and s = sin(q) stand for a
    revolute joint (see dynamics.py: why they are symbols of their own), q itself for a
    prismatic one."""

    c: ca.SX
    s: ca.SX
    q: ca.SX


def joint_rotations(chain: Chain, v: JointVars) -> list[ca.SX]:
    """R_i: parent joint frame -> joint frame i (x_parent = R_i x_i), constants folded in."""
    return [kind.rotation(ca.DM(pl.R), v.c[i], v.s[i])
            for i, (kind, pl) in enumerate(zip(chain.kinds, chain.placements, strict=True))]


def joint_offsets(chain: Chain, v: JointVars) -> list[ca.SX]:
    """p_i: origin of joint frame i in its parent joint frame (a prismatic joint adds q_i along
    its axis)."""
    return [kind.offset(ca.DM(pl.R), ca.DM(pl.p), v.q[i])
            for i, (kind, pl) in enumerate(zip(chain.kinds, chain.placements, strict=True))]


def joint_poses(chain: Chain, v: JointVars) -> list[tuple[ca.SX, ca.SX]]:
    """(R, p) of every joint frame in the base frame."""
    R = ca.SX.eye(3)
    p = ca.SX.zeros(3)
    out = []
    for Ri, pi in zip(joint_rotations(chain, v), joint_offsets(chain, v), strict=True):
        p = p + ca.mtimes(R, pi)
        R = ca.mtimes(R, Ri)
        out.append((R, p))
    return out


def _pose(R: ca.SX, p: ca.SX, pl: Placement) -> ca.SX:
    T = ca.SX.eye(4)
    T[:3, :3] = ca.mtimes(R, ca.DM(pl.R))
    T[:3, 3] = p + ca.mtimes(R, ca.DM(pl.p))
    return T


def forward_kinematics(chain: Chain, v: JointVars) -> list[ca.SX]:
    """4x4 base-frame poses of every link frame, then of every extra frame."""
    joints = joint_poses(chain, v)
    links = [_pose(R, p, chain.to_link[i]) for i, (R, p) in enumerate(joints)]
    extra = []
    for parent, pl in chain.frames:
        if parent < 0:
            extra.append(_pose(ca.SX.eye(3), ca.SX.zeros(3), pl))
        else:
            R, p = joints[parent]
            extra.append(_pose(R, p, chain.to_link[parent] @ pl))
    return links + extra


def tool_jacobian(chain: Chain, v: JointVars, tool: ca.SX, parent: int) -> ca.SX:
    """6 x n geometric Jacobian of a frame with base-frame pose `tool` (4x4), rows (linear;
    angular) in base axes at the frame's origin: Pinocchio's LOCAL_WORLD_ALIGNED. Column k:
    (z_k x (p - o_k); z_k) for a revolute joint, (z_k; 0) for a prismatic one, and zero for the
    joints after `parent`, the link the frame is fixed to (-1: the base)."""
    p = tool[:3, 3]
    cols = [chain.kinds[k].jacobian_column(R[:, 2], p - o) if k <= parent else ca.SX.zeros(6)
            for k, (R, o) in enumerate(joint_poses(chain, v))]
    return ca.horzcat(*cols)
