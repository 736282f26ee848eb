"""Pinocchio models of a robot, built two ways, independently of smcgen.derive's formulation.

`from_model` writes the DH rows (or URDF-style origins) as SE3 products in Pinocchio's own algebra,
with Pinocchio's own joint types (RZ/PZ for DH rows; RX..RZ, PX..PZ or the unaligned ones for an
axis); `from_urdf` loads a URDF with Pinocchio's parser. Both must agree with each other and
with the CasADi kernels. Continuous joints from a URDF are Pinocchio's RUB joints (q stored as
cos, sin): `PinocchioDynamics.config` maps joint angles to Pinocchio's configuration.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
from smcgen.derive.robot import Joint, Origin, RobotModel


def _rx(angle: float) -> pin.SE3:
    return pin.SE3(pin.utils.rpyToMatrix(angle, 0.0, 0.0), np.zeros(3))


def _rz(angle: float) -> pin.SE3:
    return pin.SE3(pin.utils.rpyToMatrix(0.0, 0.0, angle), np.zeros(3))


def _tr(x: float, y: float, z: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, y, z]))


def _origin(origin: Origin) -> pin.SE3:
    r, p, y = (float(v) for v in origin.rpy)
    return pin.SE3(pin.rpy.rpyToMatrix(r, p, y), np.array([float(v) for v in origin.xyz]))


_AXES = {(1.0, 0.0, 0.0): "X", (0.0, 1.0, 0.0): "Y", (0.0, 0.0, 1.0): "Z"}


def _joint_model(joint: Joint) -> pin.JointModel:
    """Pinocchio's joint type for the joint's axis, the way its URDF parser picks one."""
    axis = tuple(float(v) + 0.0 for v in joint.axis)
    letter = _AXES.get(axis)
    kind = joint.motion
    return (getattr(pin, f"JointModel{kind.pinocchio}{letter}")() if letter
            else getattr(pin, kind.pinocchio_unaligned)(np.array(axis)))


def from_model(model: RobotModel) -> pin.Model:
    """The chain in Pinocchio's algebra: joint placement = (previous link offset) * (the joint's
    pre-motion placement); link frames and the model's extra frames as BODY/OP_FRAME frames."""
    pm = pin.Model()
    pm.name = model.name
    pm.gravity = pin.Motion(np.array(model.gravity), np.zeros(3))
    parent = 0
    link_offset = pin.SE3.Identity()  # joint frame i-1 -> link frame i-1
    link_frames = []
    for joint, link in zip(model.joints, model.links, strict=True):
        if joint.origin is not None:  # the joint frame is the link frame (URDF)
            pre, post, jm = _origin(joint.origin), pin.SE3.Identity(), _joint_model(joint)
        else:
            alpha, a, d = float(joint.alpha), float(joint.a), float(joint.d)
            offset = float(joint.theta_offset)
            if model.convention == "modified":
                pre, post = _rx(alpha) * _tr(a, 0, 0) * _rz(offset), _tr(0, 0, d)
            else:
                pre, post = _rz(offset), _tr(0, 0, d) * _tr(a, 0, 0) * _rx(alpha)
            jm = getattr(pin, f"JointModel{joint.motion.pinocchio}Z")()
        jid = pm.addJoint(parent, jm, link_offset * pre, joint.name,
                          np.array([joint.tau_max]), np.array([joint.qd_max]),
                          np.array([joint.q_min]), np.array([joint.q_max]))
        inertia = pin.Inertia(link.mass, np.array(link.com), np.array(link.inertia))
        pm.appendBodyToJoint(jid, post.act(inertia), pin.SE3.Identity())
        pm.addFrame(pin.Frame(link.name, jid, post, pin.FrameType.BODY))
        link_frames.append((jid, post))
        pm.armature[jid - 1] = joint.armature
        link_offset = post
        parent = jid
    for frame in model.frames:
        jid, post = link_frames[frame.parent] if frame.parent >= 0 else (0, pin.SE3.Identity())
        pm.addFrame(pin.Frame(frame.name, jid, post * _origin(frame.origin),
                              pin.FrameType.OP_FRAME))
    return pm


def from_urdf(path: str | Path) -> pin.Model:
    return pin.buildModelFromUrdf(str(path))


class PinocchioDynamics:
    """The reference values of every derived quantity, straight from Pinocchio's algorithms."""

    def __init__(self, pm: pin.Model, frame_names: dict[str, str] | None = None) -> None:
        """`frame_names` maps the model's frame names to Pinocchio's where they differ (an
        imported URDF's names are made identifiers)."""
        self.model = pm
        self.data = pm.createData()
        self._names = frame_names or {}
        self._neutral = pin.neutral(pm)
        self._plain = pm.nq == pm.nv

    def config(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration for joint coordinates q (cos, sin for RUB joints)."""
        return q if self._plain else pin.integrate(self.model, self._neutral, q)

    def M(self, q: np.ndarray) -> np.ndarray:
        M = pin.crba(self.model, self.data, self.config(q))
        return np.triu(M) + np.triu(M, 1).T

    def C(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return pin.computeCoriolisMatrix(self.model, self.data, self.config(q), qd).copy()

    def G(self, q: np.ndarray) -> np.ndarray:
        return pin.computeGeneralizedGravity(self.model, self.data, self.config(q)).copy()

    def nle(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return pin.nonLinearEffects(self.model, self.data, self.config(q), qd).copy()

    def f(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return pin.aba(self.model, self.data, self.config(q), qd, np.zeros(self.model.nv)).copy()

    def dfdt(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        zero = np.zeros(self.model.nv)
        pin.computeABADerivatives(self.model, self.data, self.config(q), qd, zero)
        return self.data.ddq_dq @ qd + self.data.ddq_dv @ qdd

    def drnea_dt(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                 a: np.ndarray) -> np.ndarray:
        """d/dt RNEA(q, qd, a) along (qd, qdd) with a held fixed: M df/dt = -this at a = f."""
        dq, dv, _ = pin.computeRNEADerivatives(self.model, self.data, self.config(q), qd, a)
        return dq @ qd + dv @ qdd

    def dGdt(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return pin.computeGeneralizedGravityDerivatives(self.model, self.data, self.config(q)) @ qd

    def dMdt(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        C = self.C(q, qd)
        return C + C.T

    def fk(self, q: np.ndarray, frame: str) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, self.config(q))
        return self.data.oMf[self.frame_id(frame)].homogeneous.copy()

    def frame_id(self, frame: str) -> int:
        """The frame of that name; a link's BODY frame where a joint shares its name."""
        name = self._names.get(frame, frame)
        for kind in (pin.FrameType.BODY, pin.FrameType.OP_FRAME):
            if self.model.existFrame(name, kind):
                return self.model.getFrameId(name, kind)
        return self.model.getFrameId(name)

    def jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        """6 x n, (linear; angular), base axes at the frame's origin."""
        return pin.computeFrameJacobian(self.model, self.data, self.config(q),
                                        self.frame_id(frame),
                                        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).copy()


def from_urdf_with_armature(path: str | Path, model: RobotModel) -> pin.Model:
    """URDF carries no standard armature element: set it from the model file."""
    pm = from_urdf(path)
    # the model's gravity is in base_link, which the export may have put under a world link
    base = pm.frames[pm.getFrameId("base_link")].placement.rotation
    pm.gravity = pin.Motion(base @ np.array(model.gravity), np.zeros(3))
    for joint in model.joints:
        jid = pm.getJointId(joint.name)
        pm.armature[pm.idx_vs[jid]] = joint.armature
    return pm


def urdf_oracle(path: str | Path, joints: tuple[str, ...], names: dict[str, str],
                gravity: np.ndarray | None = None) -> PinocchioDynamics:
    """Pinocchio's own reading of a URDF, as the reference for a model imported from it: the
    joints off the imported chain locked at 0 (buildReducedModel, as `import --tip` does), the
    model's frame names mapped to the URDF's."""
    pm = from_urdf(path)
    keep = {pm.getJointId(j) for j in joints}
    lock = [j for j in range(1, pm.njoints) if j not in keep]
    if lock:
        pm = pin.buildReducedModel(pm, lock, pin.neutral(pm))
    if gravity is not None:
        pm.gravity = pin.Motion(np.array(gravity), np.zeros(3))
    return PinocchioDynamics(pm, names)
