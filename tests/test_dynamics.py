"""The CasADi derivation against Pinocchio (two ways), against sympy Euler-Lagrange, and its
structural properties. Normwise relative error at most 1e-12 for the exact quantities."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from smcgen.derive.dynamics import Dynamics
from smcgen.derive.model import load_model
from smcgen.derive.urdf import to_urdf
from smcgen.oracle.pinocchio_model import PinocchioDynamics, from_urdf_with_armature
from smcgen.verify.checks import sample_states

from .support import ROOT, controller_toml, functions, model, pinocchio

TOL = 1e-12


def _batch(fn: ca.Function, *args: np.ndarray) -> np.ndarray:
    """Evaluate over many states at once; column k is state k's output, column-major."""
    count = args[0].shape[1]
    out = np.array(fn.map(count)(*args))
    rows, cols = out.shape[0], out.shape[1] // count
    return out.reshape(rows, cols, count, order="F").reshape(rows * cols, count, order="F")


def _rel(got: np.ndarray, want: np.ndarray) -> float:
    """Normwise relative error, floored at 1e-3 of the quantity's largest norm (see checks)."""
    err = np.linalg.norm(got - want, axis=0)
    scale = np.linalg.norm(want, axis=0)
    return float(np.max(err / np.maximum(scale, 1e-3 * scale.max())))


@pytest.fixture(scope="module", params=["ets_marse", "puma560"])
def case(request: pytest.FixtureRequest) -> tuple:
    name = request.param
    states = sample_states(model(name), 1000, seed=3)
    Q, QD, QDD = (np.array([s[i] for s in states]).T for i in range(3))
    return name, Q, QD, QDD


def _reference(pd: PinocchioDynamics, Q: np.ndarray, QD: np.ndarray, QDD: np.ndarray) -> dict:
    cols: dict[str, list] = {k: [] for k in ("M0", "C0", "G0", "C0qd", "nle", "dM0dt", "f",
                                              "dfdt", "dG0dt")}
    for q, qd, qdd in zip(Q.T, QD.T, QDD.T, strict=True):
        M, C = pd.M(q), pd.C(q, qd)
        cols["M0"].append(M.ravel(order="F"))
        cols["C0"].append(C.ravel(order="F"))
        cols["G0"].append(pd.G(q))
        cols["C0qd"].append(C @ qd)
        cols["nle"].append(pd.nle(q, qd))
        cols["dM0dt"].append((C + C.T).ravel(order="F"))
        cols["f"].append(pd.f(q, qd))
        cols["dfdt"].append(pd.dfdt(q, qd, qdd))
        cols["dG0dt"].append(pd.dGdt(q, qd))
    return {k: np.array(v).T for k, v in cols.items()}


@pytest.fixture(scope="module")
def reference(case: tuple) -> dict:
    name, Q, QD, QDD = case
    return _reference(pinocchio(name), Q, QD, QDD)


ARGS = {"M0": "q", "G0": "q", "C0": "qv", "C0qd": "qv", "dM0dt": "qv", "f": "qv",
        "dG0dt": "qv", "dfdt": "qva"}


@pytest.mark.parametrize("quantity", list(ARGS))
def test_quantity_matches_pinocchio(case: tuple, reference: dict, quantity: str) -> None:
    name, Q, QD, QDD = case
    args = {"q": (Q,), "qv": (Q, QD), "qva": (Q, QD, QDD)}[ARGS[quantity]]
    got = _batch(functions(name)[quantity], *args)
    assert _rel(got, reference[quantity]) <= TOL


def test_nonlinear_effects(case: tuple, reference: dict) -> None:
    name, Q, QD, _ = case
    fns = functions(name)
    got = _batch(fns["C0qd"], Q, QD) + _batch(fns["G0"], Q)
    assert _rel(got, reference["nle"]) <= TOL


def test_dM_minus_2C_is_skew(case: tuple) -> None:
    name, Q, QD, _ = case
    fns = functions(name)
    n = Q.shape[0]
    D = _batch(fns["dM0dt"], Q, QD) - 2 * _batch(fns["C0"], Q, QD)
    scale = np.abs(_batch(fns["dM0dt"], Q, QD)).max()
    for col in D.T:
        S = col.reshape(n, n, order="F")
        assert np.abs(S + S.T).max() <= TOL * scale


def test_dC0dt_matches_a_central_difference(case: tuple) -> None:
    name, Q, QD, QDD = case
    fns = functions(name)
    h = 1e-5
    got = _batch(fns["dC0dt"], Q, QD, QDD)
    fd = (_batch(fns["C0"], Q + h * QD, QD + h * QDD)
          - _batch(fns["C0"], Q - h * QD, QD - h * QDD)) / (2 * h)
    # Central difference: truncation h^2/6 |C'''| plus rounding eps |C| / h; both ~1e-10 here.
    assert _rel(got, fd) <= 1e-7


def test_urdf_model_agrees(tmp_path: Path, case: tuple, reference: dict) -> None:
    name, Q, QD, QDD = case
    m = model(name)
    path = tmp_path / f"{name}.urdf"
    path.write_text(to_urdf(m))
    pu = PinocchioDynamics(from_urdf_with_armature(path, m))
    other = _reference(pu, Q, QD, QDD)
    for key in ("M0", "C0", "G0", "f", "dfdt", "dG0dt"):
        assert _rel(other[key], reference[key]) <= TOL, key


def test_forward_kinematics(case: tuple) -> None:
    name, Q, _, _ = case
    m, pd = model(name), pinocchio(name)
    got = _batch(functions(name)["fk"], Q[:, :200])
    want = np.array([np.concatenate([pd.fk(q, lk.name).ravel(order="F") for lk in m.links])
                     for q in Q[:, :200].T]).T
    assert _rel(got, want) <= TOL


def test_d_s_does_not_change_M_C_G(tmp_path: Path) -> None:
    text = (ROOT / "models" / "ets_marse.toml").read_text()
    path = tmp_path / "shifted.toml"
    path.write_text(text.replace("d_s = { value = 0.0,", "d_s = { value = 0.37,"))
    shifted = Dynamics(load_model(path)).functions()
    base = functions("ets_marse")
    rng = np.random.default_rng(5)
    m = model("ets_marse")
    Q = rng.uniform(m.q_min, m.q_max, (50, 7)).T
    QD = rng.uniform(-2, 2, (50, 7)).T
    for key, args in (("M0", (Q,)), ("G0", (Q,)), ("C0", (Q, QD))):
        assert _rel(_batch(shifted[key], *args), _batch(base[key], *args)) <= TOL
    assert not np.allclose(_batch(shifted["fk"], Q), _batch(base["fk"], Q))


TWO_LINK = """
format = 1
[robot]
name = "two_link"
title = "planar two-link arm"
dh_convention = "standard"
angle_unit = "rad"
length_unit = "m"
gravity = [0, -9.81, 0]
gravity_source = "test"
{joints}
{links}
"""
JOINT = """[[joints]]
name = "j{i}"
type = "revolute"
alpha = 0
a = {a}
d = 0
theta_offset = 0
position_limits = ["-pi", "pi"]
velocity_limit = 3
torque_limit = 100
armature = {arm}
friction = {{ viscous = 0, coulomb = 0 }}
source = {{ geometry = "test", limits = "test", armature = "test", friction = "test" }}
"""
LINK = """[[links]]
name = "l{i}"
mass = {m}
com = [{c}, 0.01, 0]
inertia = [[0.01, 0, 0], [0, 0.02, 0], [0, 0, {izz}]]
source = {{ mass = "test", com = "test", inertia = "test" }}
"""


def test_against_sympy_euler_lagrange(tmp_path: Path) -> None:
    """An independent derivation: the Lagrangian of a planar 2-link arm, differentiated by sympy."""
    p = {"a": (0.6, 0.4), "m": (2.0, 1.5), "c": (-0.3, -0.2), "izz": (0.025, 0.028),
         "arm": (0.2, 0.1)}
    joints = "".join(JOINT.format(i=i, a=p["a"][i], arm=p["arm"][i]) for i in range(2))
    links = "".join(LINK.format(i=i, m=p["m"][i], c=p["c"][i], izz=p["izz"][i]) for i in range(2))
    path = tmp_path / "two_link.toml"
    path.write_text(TWO_LINK.format(joints=joints, links=links) + controller_toml("0.001"))
    fns = Dynamics(load_model(path)).functions()

    q1, q2, v1, v2 = sp.symbols("q1 q2 v1 v2")
    q, v = sp.Matrix([q1, q2]), sp.Matrix([v1, v2])
    a1, a2 = p["a"]
    # Standard DH, alpha = 0: frame i at the end of link i, x along the link. COM of link i at
    # (c_i, 0.01) in frame i.
    th = [q1, q1 + q2]
    o1 = sp.Matrix([a1 * sp.cos(q1), a1 * sp.sin(q1)])
    origins = [o1, o1 + sp.Matrix([a2 * sp.cos(th[1]), a2 * sp.sin(th[1])])]
    T = sp.Integer(0)
    V = sp.Integer(0)
    omega = [v1, v1 + v2]
    for i in range(2):
        R = sp.Matrix([[sp.cos(th[i]), -sp.sin(th[i])], [sp.sin(th[i]), sp.cos(th[i])]])
        com = origins[i] + R * sp.Matrix([p["c"][i], 0.01])
        vel = com.jacobian(q) * v
        T += sp.Rational(1, 2) * p["m"][i] * (vel.T * vel)[0] + sp.Rational(1, 2) * p["izz"][i] * omega[i] ** 2
        T += sp.Rational(1, 2) * p["arm"][i] * [v1, v2][i] ** 2
        V += p["m"][i] * 9.81 * com[1]
    M = sp.hessian(T, v)
    G = sp.Matrix([V]).jacobian(q).T
    C = sp.zeros(2, 2)
    for i in range(2):
        for j in range(2):
            C[i, j] = sum(sp.Rational(1, 2) * (sp.diff(M[i, j], q[k]) + sp.diff(M[i, k], q[j])
                                               - sp.diff(M[j, k], q[i])) * v[k] for k in range(2))
    lam = sp.lambdify((q1, q2, v1, v2), (M, C, G), "numpy")
    rng = np.random.default_rng(11)
    for _ in range(50):
        qq, vv = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        Ms, Cs, Gs = (np.array(x, dtype=float) for x in lam(*qq, *vv))
        assert np.linalg.norm(np.array(fns["M0"](qq)) - Ms) <= TOL * np.linalg.norm(Ms)
        assert np.linalg.norm(np.array(fns["C0"](qq, vv)) - Cs) <= TOL * np.linalg.norm(Cs)
        assert np.linalg.norm(np.array(fns["G0"](qq)).ravel() - Gs.ravel()) <= TOL * max(
            np.linalg.norm(Gs), 1.0)
