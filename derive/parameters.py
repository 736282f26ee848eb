"""The model's bodies as inertial parameters and back: the one place the link-frame bodies of a
model file (mass, COM, inertia about the COM) meet the joint-frame standard parameters the plant
and the regressor are linear in (derive/plant.py's theta, derive/regressor.py's full vector).

Bodies are Pinocchio's spatial inertias, whose algebra (placement, sum) the world's bodies are
built with (simulate/world.py); the kernels never pass through here (derive/dynamics.py folds
the model's bodies in from exact arithmetic), so Pinocchio stays an independent reference for
them.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .kinematics import build_chain
from .plant import PARAMS_PER_BODY
from .regressor import PARAMS_PER_JOINT
from .robot import RobotModel


def standard_parameters(body: pin.Inertia, armature: float) -> np.ndarray:
    """(m, m c, I about the frame origin: xx xy xz yy yz zz, armature) of a body."""
    c = body.lever
    inertia = body.inertia + body.mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([body.mass, *(body.mass * c), inertia[0, 0], inertia[0, 1], inertia[0, 2],
                     inertia[1, 1], inertia[1, 2], inertia[2, 2], armature])


def joint_frame_parameters(model: RobotModel, bodies: list[pin.Inertia],
                           armature: np.ndarray) -> np.ndarray:
    """(n, 11) standard parameters of link-frame bodies, in the joint frames the plant uses."""
    chain = build_chain(model)
    out = np.zeros((model.n, PARAMS_PER_BODY))
    for i, body in enumerate(bodies):
        to_link = pin.SE3(chain.to_link[i].R, chain.to_link[i].p)  # joint frame <- link frame
        out[i] = standard_parameters(to_link.act(body), armature[i])
    return out


def model_bodies(model: RobotModel) -> list[pin.Inertia]:
    """The model file's bodies, each in its link frame."""
    return [pin.Inertia(lk.mass, lk.com, lk.inertia) for lk in model.links]


def nominal_theta(model: RobotModel) -> np.ndarray:
    """The model's own standard parameters per joint frame (what the controller believes)."""
    return joint_frame_parameters(model, model_bodies(model), model.armature)


def link_bodies(model: RobotModel, full: np.ndarray) -> list[pin.Inertia]:
    """Each link's body in its link frame from the full parameters (joint frames, 13 per
    joint): the inverse of `joint_frame_parameters`, for a model file written from them."""
    chain = build_chain(model)
    out = []
    for i in range(model.n):
        t = full[PARAMS_PER_JOINT * i:PARAMS_PER_JOINT * (i + 1)]
        m, h, (ixx, ixy, ixz, iyy, iyz, izz) = t[0], t[1:4], t[4:10]
        body = pin.Inertia.FromDynamicParameters(np.array([m, *h, ixx, ixy, iyy, ixz, iyz, izz]))
        out.append(pin.SE3(chain.to_link[i].R, chain.to_link[i].p).actInv(body))
    return out
