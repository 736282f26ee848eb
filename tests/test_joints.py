"""The joint kinds (derive/joints.py): each kind's four pieces of mechanics agree with one another,
so the recursions that visit them (derive/rnea.py, derive/crba.py, derive/kinematics.py) are
right for every kind at once; and the names each kind goes by are the ones the readers,
importers and exporters use.

The end-to-end checks against Pinocchio and sympy are tests/test_dynamics.py's; these fail on a
kind whose pieces disagree, before any model is built.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from smcgen.derive.joints import KINDS, MOVING_URDF_TYPES, JointKind, Z, kind_of_urdf
from smcgen.derive.model import JOINT_TYPES
from smcgen.derive.rnea import ParametricBody

RNG = np.random.default_rng(7)
KIND_LIST = list(KINDS.values())


def _num(x: ca.SX) -> np.ndarray:
    return np.array(ca.evalf(x)).ravel()


def _random_body() -> tuple[float, np.ndarray, np.ndarray]:
    A = RNG.standard_normal((3, 3))
    return float(RNG.uniform(0.5, 3)), RNG.standard_normal(3), A @ A.T + np.eye(3)


def _rotation() -> np.ndarray:
    Q, _ = np.linalg.qr(RNG.standard_normal((3, 3)))
    return Q * np.sign(np.linalg.det(Q))


@pytest.mark.parametrize("kind", KIND_LIST, ids=lambda k: k.name)
def test_unit_force_is_the_wrench_of_a_unit_joint_acceleration(kind: JointKind) -> None:
    """The composite-body recursion's column equals what Newton-Euler gives the same body when
    the joint accelerates at 1 from rest."""
    zero = ca.SX.zeros(3)
    for _ in range(5):
        m, h, inertia = _random_body()
        w, wd, a = kind.propagate(zero, zero, zero, ca.SX(0), ca.SX(1))
        F, N = ParametricBody(ca.SX(m), ca.SX(ca.DM(h)), ca.SX(ca.DM(inertia))).wrench(a, w, wd)
        uF, uN = kind.unit_force(ca.SX(m), ca.SX(ca.DM(h)), ca.SX(ca.DM(inertia)))
        np.testing.assert_allclose(_num(uF), _num(F), rtol=0, atol=1e-14)
        np.testing.assert_allclose(_num(uN), _num(N), rtol=0, atol=1e-14)


@pytest.mark.parametrize("kind", KIND_LIST, ids=lambda k: k.name)
def test_jacobian_column_is_the_acceleration_of_a_point_from_rest(kind: JointKind) -> None:
    """From rest, a unit joint acceleration moves a point d of the frame at a + wd x d and turns
    the frame at wd: the Jacobian's column, in the joint frame's own axes."""
    zero = ca.SX.zeros(3)
    w, wd, a = kind.propagate(zero, zero, zero, ca.SX(0), ca.SX(1))
    assert not np.any(_num(w))
    for _ in range(5):
        d = RNG.standard_normal(3)
        col = _num(kind.jacobian_column(ca.SX(Z), ca.SX(ca.DM(d))))
        np.testing.assert_allclose(col[:3], _num(a) + np.cross(_num(wd), d), atol=1e-14)
        np.testing.assert_allclose(col[3:], _num(wd), atol=1e-14)


@pytest.mark.parametrize("kind", KIND_LIST, ids=lambda k: k.name)
def test_effort_is_the_dual_of_the_motion(kind: JointKind) -> None:
    """The effort a joint transmits is the power-conjugate of its motion: S^T (F; N), with S the
    Jacobian column at the frame origin. Any other projection would make M non-symmetric or
    the efforts wrong by a kind."""
    S = _num(kind.jacobian_column(ca.SX(Z), ca.SX.zeros(3)))
    for _ in range(5):
        F, N = RNG.standard_normal(3), RNG.standard_normal(3)
        got = float(ca.evalf(kind.effort(ca.SX(ca.DM(F)), ca.SX(ca.DM(N)))))
        assert got == pytest.approx(S @ np.r_[F, N], abs=1e-14)


@pytest.mark.parametrize("kind", KIND_LIST, ids=lambda k: k.name)
def test_the_motion_moves_as_the_jacobian_says(kind: JointKind) -> None:
    """A central difference of the joint frame's placement (rotation, offset) in q: a point d of
    the child frame moves at the Jacobian column's linear part, in the parent's axes."""
    R, p, d = _rotation(), RNG.standard_normal(3), RNG.standard_normal(3)

    def point(q: float) -> np.ndarray:
        c, s = ca.SX(np.cos(q)), ca.SX(np.sin(q))
        Rq = np.array(ca.evalf(kind.rotation(ca.DM(R), c, s)))
        pq = _num(kind.offset(ca.DM(R), ca.DM(p), ca.SX(q)))
        return pq + Rq @ d, Rq

    q, eps = 0.3, 1e-6
    velocity = (point(q + eps)[0] - point(q - eps)[0]) / (2 * eps)
    pos, Rq = point(q)
    z = Rq[:, 2]
    origin = _num(kind.offset(ca.DM(R), ca.DM(p), ca.SX(q)))
    col = _num(kind.jacobian_column(ca.SX(ca.DM(z)), ca.SX(ca.DM(pos - origin))))
    np.testing.assert_allclose(velocity, col[:3], atol=1e-8)


def test_every_moving_urdf_type_has_one_kind() -> None:
    assert JOINT_TYPES == MOVING_URDF_TYPES
    owners = [k.name for t in MOVING_URDF_TYPES for k in KIND_LIST if t in k.urdf_types]
    assert len(owners) == len(MOVING_URDF_TYPES)  # no type claimed twice
    assert kind_of_urdf("fixed") is None and kind_of_urdf("floating") is None
    assert kind_of_urdf("continuous") is KINDS["revolute"]


@pytest.mark.parametrize("kind", KIND_LIST, ids=lambda k: k.name)
def test_each_kind_names_what_pinocchio_and_mujoco_call_it(kind: JointKind) -> None:
    import mujoco
    import pinocchio as pin

    for axis in "XYZ":
        assert hasattr(pin, f"JointModel{kind.pinocchio}{axis}")
    assert hasattr(pin, kind.pinocchio_unaligned)
    xml = (f'<mujoco><worldbody><body><joint type="{kind.mjcf_type}"/>'
           '<geom size="0.1"/></body></worldbody></mujoco>')
    assert mujoco.MjModel.from_xml_string(xml).njnt == 1
    assert kind.position_unit == kind.position_units[0]
    assert kind.linear == (kind.position_unit == "m")
