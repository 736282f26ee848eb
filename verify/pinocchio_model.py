"""Pinocchio models of a robot, built two ways, independently of smcgen.derive's formulation.

`from_model` writes the DH rows as SE3 products in Pinocchio's own algebra; `from_urdf` loads
the URDF that `smcgen urdf` exports. Both must agree with each other and with the CasADi kernels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
from smcgen.derive.model import RobotModel


def _rx(angle: float) -> pin.SE3:
    return pin.SE3(pin.utils.rpyToMatrix(angle, 0.0, 0.0), np.zeros(3))


def _rz(angle: float) -> pin.SE3:
    return pin.SE3(pin.utils.rpyToMatrix(0.0, 0.0, angle), np.zeros(3))


def _tr(x: float, y: float, z: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, y, z]))


def from_model(model: RobotModel) -> pin.Model:
    """Chain of revolute-z joints: joint placement = (previous link offset) * (DH pre-rotation)."""
    pm = pin.Model()
    pm.name = model.name
    pm.gravity = pin.Motion(np.array(model.gravity), np.zeros(3))
    parent = 0
    link_offset = pin.SE3.Identity()  # joint frame i-1 -> DH link frame i-1
    for joint, link in zip(model.joints, model.links, strict=True):
        alpha, a, d = float(joint.alpha), float(joint.a), float(joint.d)
        offset = float(joint.theta_offset)
        if model.convention == "modified":
            pre, post = _rx(alpha) * _tr(a, 0, 0) * _rz(offset), _tr(0, 0, d)
        else:
            pre, post = _rz(offset), _tr(0, 0, d) * _tr(a, 0, 0) * _rx(alpha)
        jid = pm.addJoint(parent, pin.JointModelRZ(), link_offset * pre, joint.name,
                          np.array([joint.tau_max]), np.array([joint.qd_max]),
                          np.array([joint.q_min]), np.array([joint.q_max]))
        inertia_dh = pin.Inertia(link.mass, np.array(link.com), np.array(link.inertia))
        pm.appendBodyToJoint(jid, post.act(inertia_dh), pin.SE3.Identity())
        pm.addFrame(pin.Frame(link.name, jid, post, pin.FrameType.BODY))
        pm.armature[jid - 1] = joint.armature
        link_offset = post
        parent = jid
    return pm


def from_urdf(path: str | Path) -> pin.Model:
    return pin.buildModelFromUrdf(str(path))


class PinocchioDynamics:
    """The reference values of every derived quantity, straight from Pinocchio's algorithms."""

    def __init__(self, pm: pin.Model) -> None:
        self.model = pm
        self.data = pm.createData()

    def M(self, q: np.ndarray) -> np.ndarray:
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def C(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return pin.computeCoriolisMatrix(self.model, self.data, q, qd).copy()

    def G(self, q: np.ndarray) -> np.ndarray:
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def nle(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return pin.nonLinearEffects(self.model, self.data, q, qd).copy()

    def f(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return pin.aba(self.model, self.data, q, qd, np.zeros(self.model.nv)).copy()

    def dfdt(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        zero = np.zeros(self.model.nv)
        pin.computeABADerivatives(self.model, self.data, q, qd, zero)
        return self.data.ddq_dq @ qd + self.data.ddq_dv @ qdd

    def dGdt(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return pin.computeGeneralizedGravityDerivatives(self.model, self.data, q) @ qd

    def dMdt(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        C = self.C(q, qd)
        return C + C.T

    def fk(self, q: np.ndarray, frame: str) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.model.getFrameId(frame)].homogeneous.copy()


def from_urdf_with_armature(path: str | Path, model: RobotModel) -> pin.Model:
    """URDF carries no standard armature element: set it from the model file."""
    pm = from_urdf(path)
    pm.gravity = pin.Motion(np.array(model.gravity), np.zeros(3))
    for joint in model.joints:
        jid = pm.getJointId(joint.name)
        pm.armature[pm.idx_vs[jid]] = joint.armature
    return pm
