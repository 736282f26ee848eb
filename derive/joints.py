"""Joint kinds: everything that differs between a revolute and a prismatic joint, in one object
per kind that the recursions visit instead of branching on (Pinocchio's joint models).

A joint moves its joint frame about (revolute) or along (prismatic) the frame's own z axis, so a
kind owns four pieces of the mechanics, each in joint-frame axes:

- the motion: the parent-to-joint rotation and offset given the constant placement;
- the velocity step of Newton-Euler: how the joint's rate and acceleration enter the frame's
  angular velocity, angular acceleration and linear acceleration;
- the projection: which component of a body's spatial force the joint transmits (its effort);
- the unit motion: the spatial force a composite body needs for a unit acceleration of the
  joint (the composite-body recursion), and the joint's column of a geometric Jacobian;

and the names it goes by: units of position, velocity and effort, the model file's limit
field, URDF's joint types, MuJoCo's and Pinocchio's joint names. Adding a kind (a helical
joint, say) is a subclass here and an entry in `KINDS`; docs/extending.md lists the steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

Z = ca.DM([0.0, 0.0, 1.0])  # the joint axis, in the joint frame


def cross(a: ca.SX, b: ca.SX) -> ca.SX:
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                      a[0] * b[1] - a[1] * b[0])


def rot_z(c: ca.SX, s: ca.SX) -> ca.SX:
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


@dataclass(frozen=True)
class JointKind:
    """The interface; `Revolute` and `Prismatic` below are the kinds."""

    name: str  # the model file's `type`
    urdf_types: tuple[str, ...]  # URDF <joint type> values of this kind
    mjcf_type: str  # MuJoCo <joint type>
    pinocchio: str  # Pinocchio's letter: JointModel<letter><axis>, e.g. JointModelRZ
    pinocchio_unaligned: str  # Pinocchio's joint model about any other axis
    linear: bool  # q is a length (m), not an angle
    position_unit: str  # SI unit of q
    position_units: tuple[str, ...]  # units a data file may give q in, the SI one first
    velocity_unit: str
    effort_unit: str
    effort_field: str  # the model file's drive limit field
    armature_unit: str  # reflected rotor inertia (or mass)
    viscous_unit: str

    # The motion ---------------------------------------------------------------------------
    def rotation(self, R: ca.DM, c: ca.SX, s: ca.SX) -> ca.SX:
        """Parent joint frame -> this joint frame, after the constant rotation R."""
        raise NotImplementedError

    def offset(self, R: ca.DM, p: ca.DM, q: ca.SX) -> ca.SX:
        """This joint frame's origin in the parent joint frame, after the constant placement."""
        raise NotImplementedError

    # Newton-Euler's velocity step -----------------------------------------------------------
    def propagate(self, w_in: ca.SX, wd_in: ca.SX, a: ca.SX, qd: ca.SX,
                  qdd: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(w, wd, a) of the joint frame from the parent's, already in this frame's axes
        (w_in, wd_in, a), and the joint's rate and acceleration."""
        raise NotImplementedError

    def effort(self, force: ca.SX, moment: ca.SX) -> ca.SX:
        """The component of the spatial force (about the frame origin) the joint transmits."""
        raise NotImplementedError

    # Unit motion ----------------------------------------------------------------------------
    def unit_force(self, mass: ca.SX, h: ca.SX, inertia: ca.SX) -> tuple[ca.SX, ca.SX]:
        """(force, moment) a body of mass, first moment h and inertia about the frame origin
        needs for a unit joint acceleration from rest."""
        raise NotImplementedError

    def jacobian_column(self, z: ca.SX, d: ca.SX) -> ca.SX:
        """Column (linear; angular) of the geometric Jacobian of a point d from the joint's
        origin, with z the joint axis, both in base axes."""
        raise NotImplementedError


class Revolute(JointKind):
    def rotation(self, R: ca.DM, c: ca.SX, s: ca.SX) -> ca.SX:
        return ca.mtimes(R, rot_z(c, s))

    def offset(self, R: ca.DM, p: ca.DM, q: ca.SX) -> ca.SX:
        return ca.SX(p)

    def propagate(self, w_in: ca.SX, wd_in: ca.SX, a: ca.SX, qd: ca.SX,
                  qdd: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        return w_in + qd * Z, wd_in + qdd * Z + cross(w_in, qd * Z), a

    def effort(self, force: ca.SX, moment: ca.SX) -> ca.SX:
        return moment[2]

    def unit_force(self, mass: ca.SX, h: ca.SX, inertia: ca.SX) -> tuple[ca.SX, ca.SX]:
        moment = ca.mtimes(inertia, Z)
        return cross(Z, h), moment

    def jacobian_column(self, z: ca.SX, d: ca.SX) -> ca.SX:
        return ca.vertcat(z[1] * d[2] - z[2] * d[1], z[2] * d[0] - z[0] * d[2],
                          z[0] * d[1] - z[1] * d[0], z)


class Prismatic(JointKind):
    def rotation(self, R: ca.DM, c: ca.SX, s: ca.SX) -> ca.SX:
        return ca.SX(R)

    def offset(self, R: ca.DM, p: ca.DM, q: ca.SX) -> ca.SX:
        return ca.SX(p) + R[:, 2] * q  # q along the axis, the placement's z column

    def propagate(self, w_in: ca.SX, wd_in: ca.SX, a: ca.SX, qd: ca.SX,
                  qdd: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        # the Coriolis term 2 w x (qd z) and the sliding acceleration
        return w_in, wd_in, a + 2 * cross(w_in, qd * Z) + qdd * Z

    def effort(self, force: ca.SX, moment: ca.SX) -> ca.SX:
        return force[2]

    def unit_force(self, mass: ca.SX, h: ca.SX, inertia: ca.SX) -> tuple[ca.SX, ca.SX]:
        return mass * Z, cross(h, Z)

    def jacobian_column(self, z: ca.SX, d: ca.SX) -> ca.SX:
        return ca.vertcat(z, ca.SX.zeros(3))


REVOLUTE = Revolute(
    name="revolute", urdf_types=("revolute", "continuous"), mjcf_type="hinge",
    pinocchio="R", pinocchio_unaligned="JointModelRevoluteUnaligned", linear=False,
    position_unit="rad", position_units=("rad", "deg"),
    velocity_unit="rad/s", effort_unit="N m", effort_field="torque_limit",
    armature_unit="kg m^2", viscous_unit="N m s/rad")
PRISMATIC = Prismatic(
    name="prismatic", urdf_types=("prismatic",), mjcf_type="slide",
    pinocchio="P", pinocchio_unaligned="JointModelPrismaticUnaligned", linear=True,
    position_unit="m", position_units=("m", "mm"),
    velocity_unit="m/s", effort_unit="N", effort_field="force_limit",
    armature_unit="kg", viscous_unit="N s/m")

KINDS: dict[str, JointKind] = {k.name: k for k in (REVOLUTE, PRISMATIC)}
MOVING_URDF_TYPES = tuple(t for k in KINDS.values() for t in k.urdf_types)
EFFORT_FIELDS = tuple(dict.fromkeys(k.effort_field for k in KINDS.values()))


def kind_of_urdf(urdf_type: str) -> JointKind | None:
    """The kind of a URDF joint type, None for a type that does not move (fixed) or is not
    supported (floating, planar)."""
    return next((k for k in KINDS.values() if urdf_type in k.urdf_types), None)
