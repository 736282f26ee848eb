"""Export a model as URDF, so other tools (Pinocchio, ROS, simulators) load the same robot.

Each joint's origin is the constant placement of its joint frame (axis z, type revolute,
continuous or prismatic); the child link is the joint frame, with the inertial expressed there.
A fixed joint adds each link frame (DH or the model's own) under the link's name, and each extra
frame of the model under its name. URDF has no armature element: it is written as an
`<smcgen:armature>` extension that URDF parsers ignore, and verification sets it from the model.
URDF has no gravity either. ROS's convention is gravity down the root link's -z, and `smcgen
import` assumes it: where the model's gravity points elsewhere in its base frame (ETS-MARSE's
+z), the export puts a `world` root link above `base_link`, rotated so that gravity is its -z,
and a reader that follows the convention gets the model's gravity back (the header comment
states its size and direction in `base_link`).
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

import numpy as np

from .kinematics import Placement, build_chain
from .robot import RobotModel

_INERTIA_KEYS = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2),
                 "izz": (2, 2)}


def rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if abs(math.cos(pitch)) < 1e-12:  # gimbal lock: put everything in roll
        return math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def _num(x: float) -> str:
    return repr(float(x) + 0.0)  # + 0.0 turns -0.0 into 0.0


def _origin(pl: Placement) -> str:
    return _origin_of(pl.R, pl.p)


def _origin_of(R: np.ndarray, p: np.ndarray) -> str:
    xyz = " ".join(_num(v) for v in p)
    r = " ".join(_num(v) for v in rpy(R))
    return f'<origin xyz="{xyz}" rpy="{r}"/>'


def gravity_up(gravity: np.ndarray) -> np.ndarray | None:
    """R (world from base) with R g = -|g| z, or None where g already points down -z (or is
    zero): the rotation taking ĝ onto -z about their common normal (Rodrigues)."""
    norm = float(np.linalg.norm(gravity))
    if norm == 0.0:
        return None
    a, b = np.asarray(gravity, dtype=float) / norm, np.array([0.0, 0.0, -1.0])
    c = float(a @ b)
    if c > 1 - 1e-15:
        return None
    if c < -1 + 1e-15:  # straight up: half a turn about x
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(a, b)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)


def to_urdf(model: RobotModel) -> str:
    chain = build_chain(model)
    up = gravity_up(np.asarray(model.gravity, dtype=float))
    out = ['<?xml version="1.0"?>',
           f"<!-- Exported by smcgen from {model.path.split('/')[-1]} "
           f"(sha256 {model.sha256[:16]}). Gravity in base_link: "
           f"{' '.join(_num(g) for g in model.gravity)} m/s^2"
           + (", down the world link's -z." if up is not None else ".") + " -->",
           f'<robot name={quoteattr(model.name)} '
           'xmlns:smcgen="https://smcgen.invalid/urdf">']
    if up is not None:
        out += ['  <link name="world"/>',
                '  <joint name="world_to_base_link" type="fixed">',
                '    <parent link="world"/>',
                '    <child link="base_link"/>',
                f"    {_origin_of(up, np.zeros(3))}",
                "  </joint>"]
    out.append('  <link name="base_link"/>')
    parent = "base_link"
    for i, (joint, link) in enumerate(zip(model.joints, model.links, strict=True)):
        inertia = chain.inertia[i]
        body = f"{link.name}_joint_frame"
        out += [
            f'  <link name="{body}">',
            "    <inertial>",
            f'      <origin xyz="{" ".join(_num(v) for v in chain.com[i])}" rpy="0 0 0"/>',
            f'      <mass value="{_num(link.mass)}"/>',
            "      <inertia " + " ".join(
                f'{key}="{_num(inertia[r, c])}"' for key, (r, c) in _INERTIA_KEYS.items()) + "/>",
            "    </inertial>",
            "  </link>",
            f'  <joint name="{joint.name}" type="{joint.urdf_type}">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{body}"/>',
            f"    {_origin(chain.placements[i])}",
            '    <axis xyz="0 0 1"/>',
            "    <limit " + ("" if joint.continuous else
                             f'lower="{_num(joint.q_min)}" upper="{_num(joint.q_max)}" ')
            + f'effort="{_num(joint.tau_max)}" velocity="{_num(joint.qd_max)}"/>',
            f'    <dynamics damping="{_num(joint.viscous)}" friction="{_num(joint.coulomb)}"/>',
            f'    <smcgen:armature value="{_num(joint.armature)}"/>',
            "  </joint>",
            f'  <link name="{link.name}"/>',
            f'  <joint name="{link.name}_link_frame" type="fixed">',
            f'    <parent link="{body}"/>',
            f'    <child link="{link.name}"/>',
            f"    {_origin(chain.to_link[i])}",
            "  </joint>",
        ]
        parent = body
    for frame, (index, pl) in zip(model.frames, chain.frames, strict=True):
        holder = model.links[index].name if index >= 0 else "base_link"
        out += [
            f'  <link name="{frame.name}"/>',
            f'  <joint name="{frame.name}_fixed" type="fixed">',
            f'    <parent link="{holder}"/>',
            f'    <child link="{frame.name}"/>',
            f"    {_origin(pl)}",
            "  </joint>",
        ]
    out.append("</robot>")
    return "\n".join(out) + "\n"
