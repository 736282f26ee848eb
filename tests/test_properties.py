"""Properties of the derivation on random robots (hypothesis): 1-8 joints, both conventions.

M0 symmetric positive definite; dM0/dt - 2 C0 skew; C0 qd + G0 equal to Pinocchio's nonlinear
effects; and the free plant (tau = 0, no friction) integrated with RK4 keeps its energy."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from smcgen.derive.dynamics import Dynamics
from smcgen.derive.model import load_model
from smcgen.oracle.pinocchio_model import from_model

from .support import controller_toml

HEADER = """format = 1
[robot]
name = "random_arm"
title = "random arm"
dh_convention = "{convention}"
angle_unit = "rad"
length_unit = "m"
gravity = [{g0!r}, {g1!r}, {g2!r}]
gravity_source = "test"
"""
JOINT = """[[joints]]
name = "j{i}"
type = "revolute"
alpha = {alpha}
a = {a!r}
d = {d!r}
theta_offset = {offset!r}
position_limits = ["-pi", "pi"]
velocity_limit = 3
torque_limit = 100
armature = {armature!r}
friction = {{ viscous = 0, coulomb = 0 }}
source = {{ geometry = "t", limits = "t", armature = "t", friction = "t" }}
"""
LINK = """[[links]]
name = "l{i}"
mass = {mass!r}
com = [{c0!r}, {c1!r}, {c2!r}]
inertia = [[{I00!r}, {I01!r}, {I02!r}], [{I01!r}, {I11!r}, {I12!r}], [{I02!r}, {I12!r}, {I22!r}]]
source = {{ mass = "t", com = "t", inertia = "t" }}
"""

ALPHAS = ["0", '"pi/2"', '"-pi/2"', '"pi"']


def physical(lo: float, hi: float) -> st.SearchStrategy[float]:
    """Floats in [lo, hi], with magnitudes below 1e-12 taken as 0: the loader refuses numbers
    a float build of the C cannot hold (below 1.2e-38), and no robot has such a length."""
    return st.floats(lo, hi, allow_nan=False).map(lambda x: 0.0 if abs(x) < 1e-12 else x)


real = physical(-0.4, 0.4)


@st.composite
def robots(draw: st.DrawFn) -> str:
    n = draw(st.integers(1, 8))
    g = np.array(draw(st.lists(st.floats(-1, 1), min_size=3, max_size=3))) + np.array([0, 0, 1e-3])
    g = 9.81 * g / np.linalg.norm(g)
    g[np.abs(g) < 1e-12] = 0.0
    text = HEADER.format(convention=draw(st.sampled_from(["modified", "standard"])),
                         g0=float(g[0]), g1=float(g[1]), g2=float(g[2]))
    for i in range(n):
        alpha = draw(st.one_of(st.sampled_from(ALPHAS), physical(-3, 3).map(repr)))
        text += JOINT.format(i=i, alpha=alpha, a=draw(real), d=draw(real),
                             offset=draw(physical(-3, 3)), armature=draw(physical(0, 0.3)))
    for i in range(n):
        moments = draw(st.lists(st.floats(1e-3, 0.1), min_size=3, max_size=3))
        principal = np.diag([moments[1] + moments[2], moments[0] + moments[2],
                             moments[0] + moments[1]])
        axis = np.array(draw(st.lists(st.floats(-1, 1), min_size=3, max_size=3))) + np.array([1e-3, 0, 0])
        R = pin.exp3(axis)
        inertia = R @ principal @ R.T
        inertia = 0.5 * (inertia + inertia.T)
        inertia[np.abs(inertia) < 1e-15] = 0.0  # below float range is refused (see physical)
        com = draw(st.lists(physical(-0.2, 0.2), min_size=3, max_size=3))
        text += LINK.format(i=i, mass=draw(st.floats(0.1, 5.0)), c0=com[0], c1=com[1], c2=com[2],
                            **{f"I{r}{c}": float(inertia[r, c]) for r in range(3)
                               for c in range(r, 3)})
    return text + controller_toml()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(robots(), st.integers(0, 2**32 - 1))
def test_random_robot_properties(tmp_path: Path, text: str, seed: int) -> None:
    path = tmp_path / "random_arm.toml"
    path.write_text(text)
    model = load_model(path)
    dyn = Dynamics(model)
    fns = {k: dyn.function(k) for k in ("M0", "C0", "G0", "C0qd", "dM0dt", "f")}
    pm = from_model(model)
    data = pm.createData()
    n = model.n
    rng = np.random.default_rng(seed)
    for _ in range(5):
        q, qd = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n)
        M = fns["M0"](q).full()
        assert np.allclose(M, M.T, rtol=0, atol=1e-14 * np.abs(M).max())
        assert np.linalg.eigvalsh(M)[0] > 0
        S = fns["dM0dt"](q, qd).full() - 2 * fns["C0"](q, qd).full()
        assert np.abs(S + S.T).max() <= 1e-12 * max(1.0, np.abs(S).max())
        nle = fns["C0qd"](q, qd).full().ravel() + fns["G0"](q).full().ravel()
        want = pin.nonLinearEffects(pm, data, q, qd)
        assert np.linalg.norm(nle - want) <= 1e-12 * max(1.0, np.linalg.norm(want))

    # Energy of the free plant: RK4 with the derived f, energy from M0 and Pinocchio's potential.
    def energy(q: np.ndarray, qd: np.ndarray) -> float:
        kinetic = 0.5 * qd @ fns["M0"](q).full() @ qd
        return kinetic + pin.computePotentialEnergy(pm, data, q)

    def acc(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return fns["f"](q, qd).full().ravel()

    q, qd = rng.uniform(-np.pi, np.pi, n), rng.uniform(-1, 1, n)
    e0 = energy(q, qd)
    scale = abs(e0) + 0.5 * qd @ fns["M0"](q).full() @ qd + 1e-3
    h = 1e-3
    for _ in range(1000):  # 1 s
        k1q, k1v = qd, acc(q, qd)
        k2q, k2v = qd + 0.5 * h * k1v, acc(q + 0.5 * h * k1q, qd + 0.5 * h * k1v)
        k3q, k3v = qd + 0.5 * h * k2v, acc(q + 0.5 * h * k2q, qd + 0.5 * h * k2v)
        k4q, k4v = qd + h * k3v, acc(q + h * k3q, qd + h * k3v)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    drift = abs(energy(q, qd) - e0)
    # RK4's local error is O(h^5 |x^(5)|); over 1000 steps at h = 1 ms on these robots the
    # energy error stays below 1e-6 of the energy scale, far below any modelling error.
    assert math.isfinite(drift) and drift <= 1e-6 * scale, (drift, scale)
