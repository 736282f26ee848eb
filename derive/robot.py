"""What a robot model is: the immutable types a model file is read into (derive/model.py).

Joints, links, extra frames and the controller's defaults, and the `RobotModel` that holds them
with the per-joint views every stage reads (limits, armature). A model built or replaced in code
is checked for the names that become files and symbols, like one read from a file.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from .errors import ModelError
from .joints import KINDS, JointKind
from .names import robot_name_problem, title_problem


@dataclass(frozen=True)
class Origin:
    """A constant placement as URDF writes it: x_parent = Rz(y) Ry(p) Rx(r) x + xyz (exact)."""

    xyz: tuple[sp.Expr, sp.Expr, sp.Expr]  # m
    rpy: tuple[sp.Expr, sp.Expr, sp.Expr]  # rad


@dataclass(frozen=True)
class Joint:
    """One joint. Its placement is a DH row (alpha, a, d, theta_offset, in the model's
    convention) or, when `origin` is set, a URDF-style origin in the parent link frame and an
    axis in the joint's own frame (then the DH fields are zero and unused)."""

    name: str
    alpha: sp.Expr  # exact, rad
    a: sp.Expr  # exact, m
    d: sp.Expr  # exact, m
    theta_offset: sp.Expr  # exact, rad
    q_min: float  # rad or m
    q_max: float
    qd_max: float  # rad/s or m/s
    tau_max: float  # drive limit: N m, or N for a prismatic joint
    armature: float  # reflected rotor inertia, kg m^2 (kg for a prismatic joint)
    viscous: float  # N m s / rad (N s / m), plant only
    coulomb: float  # N m (N), plant only
    kind: str = "revolute"  # a key of derive/joints.py's KINDS
    continuous: bool = False  # a revolute joint without position limits (URDF "continuous")
    origin: Origin | None = None
    axis: tuple[sp.Expr, sp.Expr, sp.Expr] = (sp.Integer(0), sp.Integer(0), sp.Integer(1))

    @property
    def motion(self) -> JointKind:
        """The kind's mechanics, units and names (derive/joints.py)."""
        return KINDS[self.kind]

    @property
    def urdf_type(self) -> str:
        return "continuous" if self.continuous else self.kind


@dataclass(frozen=True)
class Frame:
    """A named frame fixed to a link (flange, TCP, sensor) or to the base (parent -1)."""

    name: str
    parent: int  # link index, -1 for the base
    origin: Origin
    tool: bool  # the frame the generated Jacobian is of


@dataclass(frozen=True)
class Link:
    name: str
    mass_exact: sp.Expr  # kg
    com_exact: sp.ImmutableMatrix  # (3, 1), link frame, m
    inertia_exact: sp.ImmutableMatrix  # (3, 3) about the COM, link frame, kg m^2

    # Doubles for checks and exporters; the derivation composes the exact values (kinematics.py).
    @property
    def mass(self) -> float:
        return float(self.mass_exact)

    @property
    def com(self) -> np.ndarray:
        return np.array([float(v) for v in self.com_exact])

    @property
    def inertia(self) -> np.ndarray:
        return np.array([[float(self.inertia_exact[i, j]) for j in range(3)] for i in range(3)])


@dataclass(frozen=True)
class ControllerDefaults:
    sample_time: float
    estimator: str
    lowpass_cutoff_hz: float
    lowpass_damping: float
    max_missed: int  # refused samples in a row before the controller faults out (fault_timeout)
    laws: tuple[str, ...]  # what is generated, the first the default law (smcgen.laws)
    gains: dict[str, Any]  # the laws' gains by name: per joint an array of n, else a float


@dataclass(frozen=True)
class RobotModel:
    path: str
    sha256: str
    name: str
    title: str
    convention: str  # DH rows: "modified" (Craig), "standard"; "" when every joint has an origin
    gravity: np.ndarray  # (3,), base frame, m/s^2
    constants: Mapping[str, float]
    joints: tuple[Joint, ...]
    links: tuple[Link, ...]
    controller: ControllerDefaults | None  # None: a dynamics-only model (kernels, no controller)
    snapped: tuple[str, ...] = ()  # fields whose angle was taken as an exact multiple of pi/2
    snap_tolerance: float = 1e-14  # rad, how close "close" was ([robot] snap_tolerance)
    frames: tuple[Frame, ...] = ()

    @property
    def tool_frame(self) -> str:
        """The frame of the generated Jacobian: the one marked `tool`, else the last link's."""
        return next((f.name for f in self.frames if f.tool), self.links[-1].name)

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Every pose `fk` writes, in order: the link frames, then the extra frames."""
        return tuple(lk.name for lk in self.links) + tuple(f.name for f in self.frames)

    def __post_init__(self) -> None:
        # The name becomes file and symbol names: checked here too, not only by the loader,
        # so a model built or replaced in code cannot write outside its folder.
        problem = robot_name_problem(self.name)
        if problem:
            raise ModelError(self.path, "robot.name", problem)
        problem = title_problem(self.title)
        if problem:
            raise ModelError(self.path, "robot.title", problem)

    @property
    def n(self) -> int:
        return len(self.joints)

    def per_joint(self, field: str) -> np.ndarray:
        """One field of every joint as an array, in joint order (`Joint` names the fields)."""
        return np.array([getattr(j, field) for j in self.joints])

    @property
    def q_min(self) -> np.ndarray:
        return self.per_joint("q_min")

    @property
    def q_max(self) -> np.ndarray:
        return self.per_joint("q_max")

    @property
    def qd_max(self) -> np.ndarray:
        return self.per_joint("qd_max")

    @property
    def tau_max(self) -> np.ndarray:
        return self.per_joint("tau_max")

    @property
    def armature(self) -> np.ndarray:
        return self.per_joint("armature")

    @property
    def viscous(self) -> np.ndarray:
        return self.per_joint("viscous")

    @property
    def coulomb(self) -> np.ndarray:
        return self.per_joint("coulomb")
