"""The drives of the simulated world (simulate/actuators.py, runtime_c/sim): each element against
a closed form, the native loop against the Python loop, the scenario's table as data, and the
comparison and campaign that use them. Mirrors simulate/actuators.py and simulate/actuated.py."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from smcgen.derive.errors import ModelError
from smcgen.simulate.actuators import (
    ELEMENTS,
    ActuatorSpec,
    CurrentLoop,
    DrivenPlant,
    Elasticity,
    Ripple,
    drives_of,
    spring_torque,
    windup,
)
from smcgen.simulate.c_plant import CLoop
from smcgen.simulate.integration import TOLERANCE_COUNTS, driven_step_error
from smcgen.simulate.loop import make_controller, simulate
from smcgen.simulate.population import draw
from smcgen.simulate.scenario import load_scenario
from smcgen.simulate.world import build_world

from .support import FIGURES, ROOT, model

TD = 5e-4
ONE = np.ones(1)


def _spring(t1=7.0, t2=25.0, k1=1.3e4, k2=1.8e4, k3=2.3e4, damping=0.0) -> Elasticity:
    return Elasticity(t1=t1 * ONE, t2=t2 * ONE, k1=k1 * ONE, k2=k2 * ONE, k3=k3 * ONE,
                      damping=damping * ONE)


def rotor_world(spec: ActuatorSpec, link_inertia: float = 0.5, rotor: float = 4.75):
    """One joint about the vertical axis (no gravity torque), no friction or disturbance: the
    driven plant's physics alone, duck-typed as the World simulate/actuators.py reads."""
    pm = pin.Model()
    j = pm.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j")
    pm.appendBodyToJoint(j, pin.Inertia(1.0, np.zeros(3), np.diag([0.1, 0.1, link_inertia])),
                         pin.SE3.Identity())
    drives = drives_of(spec, rotor * ONE, 100 * ONE)
    if not drives.elastic:
        pm.armature[0] = rotor  # a rigid drive carries the rotor on the link
    return SimpleNamespace(model=SimpleNamespace(n=1), pin_model=pm, data=pm.createData(),
                           drives=drives, friction=lambda v: 0 * v,
                           disturbance=lambda t: np.zeros(1))


def test_spring_is_the_catalogues_three_segments() -> None:
    """Torque and torsion angle are inverse (the catalogue's formula against the curve), odd,
    continuous at T1 and T2, with the slopes K1, K2, K3."""
    d = drives_of(ActuatorSpec(elasticity=_spring()), ONE, ONE)
    for t in np.concatenate([np.linspace(-40, 40, 161), [7.0, 25.0, -7.0, 1e-9]]):
        phi = windup(d, np.array([t]))
        assert spring_torque(d, phi)[0] == pytest.approx(t, rel=1e-13, abs=1e-12)
    for torque, slope in ((3.0, 1.3e4), (15.0, 1.8e4), (30.0, 2.3e4)):
        phi = windup(d, np.array([torque]))
        dphi = 1e-7
        got = (spring_torque(d, phi + dphi) - spring_torque(d, phi - dphi))[0] / (2 * dphi)
        assert got == pytest.approx(slope, rel=1e-6)
    # the catalogue's worked example (T1 29, T2 108 N m; K 6.7e4, 1.1e5, 1.2e5): 60 N m
    big = drives_of(ActuatorSpec(elasticity=_spring(29, 108, 6.7e4, 1.1e5, 1.2e5)), ONE, ONE)
    assert windup(big, np.array([60.0]))[0] == pytest.approx(29 / 6.7e4 + 31 / 1.1e5)


def test_two_inertia_resonance_is_the_closed_form() -> None:
    """Free vibration in the first segment: the windup oscillates at sqrt(K1 (1/Jm + 1/Jl))."""
    jl, jm, k1 = 0.5, 4.75, 1.3e4
    plant = DrivenPlant(rotor_world(ActuatorSpec(elasticity=_spring(k1=k1)), jl, jm))
    x = (np.zeros(1), np.zeros(1), np.array([2e-4]), np.zeros(1), np.zeros(1))
    h = TD / 10
    phi, t = [2e-4], [0.0]
    for k in range(800):
        x = plant.step_state(x, np.zeros(1), k * TD, h, 10, None)
        phi.append(float(x[2][0] - x[0][0]))
        t.append((k + 1) * TD)
    phi_a, t_a = np.array(phi), np.array(t)
    up = np.nonzero((phi_a[:-1] < 0) & (phi_a[1:] >= 0))[0]
    crossings = t_a[up] - phi_a[up] * (t_a[up + 1] - t_a[up]) / (phi_a[up + 1] - phi_a[up])
    measured = 2 * np.pi * (len(crossings) - 1) / (crossings[-1] - crossings[0])
    expected = math.sqrt(k1 * (1 / jm + 1 / jl))
    assert len(crossings) >= 10
    assert measured == pytest.approx(expected, rel=2e-6)
    momentum = jl * x[1][0] + jm * x[3][0]  # no external torque: it stays zero
    assert abs(momentum) < 1e-12
    FIGURES.append(f"drives: two-inertia resonance {measured / 2 / np.pi:.4f} Hz against "
                   f"{expected / 2 / np.pi:.4f} Hz closed form")


def test_current_loop_is_a_first_order_lag_with_saturation() -> None:
    """The motor's torque after k samples is RK4's exact solution of the lag (R(z)^k), within
    the stated distance of the continuous exp(-w t), and saturates at the limit."""
    bw = 1000.0
    spec = ActuatorSpec(current_loop=CurrentLoop(bandwidth_hz=bw * ONE, limit=2 * ONE))
    plant = DrivenPlant(rotor_world(spec))
    z = 2 * np.pi * bw * TD / 10
    r = 1 - z + z**2 / 2 - z**3 / 6 + z**4 / 24
    for command, target in ((1.0, 1.0), (5.0, 2.0), (-7.0, -2.0)):
        x = tuple(np.zeros(1) for _ in range(5))
        worst_continuous = 0.0
        for k in range(1, 9):
            x = plant.step_state(x, np.array([command]), 0.0, TD / 10, 10, None)
            assert x[4][0] == pytest.approx(target * (1 - r ** (10 * k)), rel=1e-12)
            exact = target * (1 - math.exp(-2 * np.pi * bw * k * TD))
            worst_continuous = max(worst_continuous, abs(x[4][0] - exact) / abs(target))
        assert worst_continuous < 1e-4  # RK4 at td/10 on a 1 kHz lag
    FIGURES.append(f"drives: current loop at td/10 within {worst_continuous:.1e} of exp(-wt)")


def test_ripple_and_cogging_are_the_stated_sinusoids() -> None:
    spec = ActuatorSpec(ripple=Ripple(amplitude=0.05 * ONE, per_revolution=72 * ONE,
                                      cogging=0.24 * ONE, cogging_per_revolution=48 * ONE))
    world = rotor_world(spec, link_inertia=0.5, rotor=4.75)
    plant = DrivenPlant(world)
    for q in (0.0, 0.0123, -0.4, 1.7):
        x = (np.array([q]), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
        acc = plant.derivative(x, np.array([3.0]), np.zeros(1))[1][0]
        made = 3.0 * (1 + 0.05 * math.sin(7200 * q)) + 0.24 * math.sin(4800 * q)
        assert acc == pytest.approx(made / (0.5 + 4.75), rel=1e-12)


def test_delay_line_shifts_the_command_by_whole_samples() -> None:
    for delay in (0, 1, 3):
        plant = DrivenPlant(rotor_world(ActuatorSpec(delay_samples=delay)))
        out = [plant.command(np.array([float(k + 1)]))[0] for k in range(8)]
        assert out == [0.0] * delay + [float(k + 1) for k in range(8 - delay)]


def test_stiff_springs_tend_to_the_rigid_drive() -> None:
    """Constant torque from rest: the two inertias' centre moves as the rigid drive's link,
    and once the ringing has died out the spring holds the windup phi = tau Jl / ((Jl + Jm) K)
    that accelerates the link, so the link trails the rigid one by Jm phi / (Jl + Jm): the
    rigid drive is the limit of stiff springs, approached as 1/K."""
    tau, jl, jm = 2.0, 0.5, 4.75
    rigid = DrivenPlant(rotor_world(ActuatorSpec(), jl, jm))
    xr = rigid.step_state(tuple(np.zeros(1) for _ in range(5)), np.array([tau]), 0.0, TD / 10,
                          10 * 400, None)
    for k1 in (1e4, 1e5):
        s = ActuatorSpec(elasticity=_spring(t1=1e3, t2=2e3, k1=k1, k2=k1, k3=k1,
                                            damping=2 * math.sqrt(k1 * jl)))
        plant = DrivenPlant(rotor_world(s, jl, jm))
        x = plant.step_state(tuple(np.zeros(1) for _ in range(5)), np.array([tau]), 0.0,
                             TD / 40, 40 * 400, None)
        gap = xr[0][0] - x[0][0]
        assert gap == pytest.approx(jm / (jl + jm) * tau * jl / ((jl + jm) * k1), rel=1e-3)


@pytest.fixture(scope="module")
def ets_loop() -> CLoop:
    return CLoop(model("ets_marse"))


def _driven(delay: int | None = None):
    m = model("ets_marse")
    scenario = load_scenario(m).actuated()
    spec = scenario.world.actuators
    if delay is not None:
        spec = spec.scaled(delay=delay)
    world = build_world(m, dataclasses.replace(scenario.world, actuators=spec),
                        scenario.cases[0])
    return m, scenario, world


def test_empty_drives_are_the_rigid_loop_bit_for_bit(ets_loop: CLoop) -> None:
    """A world with the drive path on and no element in it runs exactly the rigid world."""
    m = model("ets_marse")
    scenario = load_scenario(m)
    rigid = build_world(m, scenario.world, scenario.cases[0])
    empty = build_world(m, dataclasses.replace(scenario.world, actuators=ActuatorSpec()),
                        scenario.cases[0])
    a = ets_loop.run(rigid, scenario.exercise, "nsotsmc", duration=0.5)
    b = ets_loop.run(empty, scenario.exercise, "nsotsmc", duration=0.5)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau, b.tau)
    p = simulate(m, empty, scenario.exercise, make_controller(m, "nsotsmc", "c"), "nsotsmc",
                 0.1)
    r = simulate(m, rigid, scenario.exercise, make_controller(m, "nsotsmc", "c"), "nsotsmc",
                 0.1)
    assert np.array_equal(p.q, r.q) and np.array_equal(p.tau, r.tau)


@pytest.fixture(scope="module")
def python_driven():
    m, scenario, world = _driven(delay=3)
    run = simulate(m, world, scenario.exercise, make_controller(m, "nsotsmc", "c"), "nsotsmc",
                   1.0)
    return world, scenario, run


def test_c_driven_plant_in_lockstep_with_the_python_plant(ets_loop: CLoop,
                                                         python_driven) -> None:
    """From the Python loop's state and the command the drive held, one sample of the C plant
    lands where the Python plant did (every element on, a delay of 3 samples)."""
    world, _, run = python_driven
    n, delay = world.model.n, 3
    worst = 0.0
    for k in range(delay, run.t.size - 1, 7):
        x = np.concatenate([run.q[k], run.v[k], run.drive[k]])
        got = ets_loop.advance_driven(world, x, run.tau[k - delay], k * TD, TD / world.substeps)
        want = np.concatenate([run.q[k + 1], run.v[k + 1], run.drive[k + 1]])
        scale = np.maximum(1.0, np.abs(want))
        worst = max(worst, float(np.max(np.abs(got - want) / scale)))
    assert worst <= 1e-12
    FIGURES.append(f"drives: C plant lockstep vs Python plant, all elements: {worst:.1e}")
    assert n == 7


def test_native_driven_loop_reproduces_the_python_loop(ets_loop: CLoop, python_driven) -> None:
    """Whole runs: the same encoder counts and statuses until the two plants' last-bit
    differences first move a count (the motor encoder reads a rotor that rings), then within
    two counts; the run's figures within 1 %."""
    world, scenario, py = python_driven
    c = ets_loop.run(world, scenario.exercise, "nsotsmc", duration=1.0)
    counts = np.abs(c.q_meas - py.q_meas) / world.resolution
    first = int(np.argmax(counts.max(axis=1) > 0.5)) if np.any(counts > 0.5) else c.t.size
    assert first >= 200  # 0.1 s at least: not an error of the model, a rounding cascade
    assert np.array_equal(c.status[:first], py.status[:first])
    assert np.max(np.abs(c.q - py.q) / world.resolution) <= 2.0
    a, b = c.metrics(), py.metrics()
    for key in ("rms_error_deg", "rms_torque_nm"):
        assert a[key] == pytest.approx(b[key], rel=1e-2)
    FIGURES.append(f"drives: native vs Python loop, 1 s: same counts for {first} samples, q "
                   f"within {np.max(np.abs(c.q - py.q) / world.resolution):.2f} counts")


def test_integration_step_meets_the_criterion_with_drives(ets_loop: CLoop) -> None:
    _, scenario, world = _driven()
    choice = driven_step_error(ets_loop, world, scenario.exercise, TD, duration=1.0)
    assert choice.error_counts <= TOLERANCE_COUNTS
    FIGURES.append(f"drives: RK4 at td/{choice.substeps}, largest per-sample error "
                   f"{choice.error_counts:.1e} counts (criterion {TOLERANCE_COUNTS:g})")


BAD = [
    ("t2 = [25.0, 25.0, 12.0, 12.0, 6.9, 6.9, 6.9]", "t2 = [5.0, 25.0, 12.0, 12.0, 6.9, 6.9, 6.9]",
     "actuators.elasticity.t2", "exceed"),
    ("k1 = [1.3e4,", "k1 = [-1.3e4,", "actuators.elasticity.k1", "positive"),
    ("amplitude = 0.05", "amplitude = 1.5", "actuators.ripple.amplitude", "reverses"),
    ("damping = [8.0,", "backlash = -1e-3\ndamping = [8.0,", "actuators.elasticity.backlash",
     "non-negative"),
    ("delay_samples = 1", "delay_samples = 9", "actuators.delay_samples", "[0, 8]"),
    ("delay_samples = 1", "delay_samples = 1\nbacklash = 0.1", "actuators.backlash",
     "unknown field"),
    ('encoder = "motor"', 'encoder = "wrist"', "actuators.encoder", "link"),
    ("bandwidth_hz = 1000.0", 'bandwidth_hz = "__import__(1)"', "actuators.current_loop",
     "bandwidth_hz"),
]


@pytest.mark.parametrize("old,new,field,reason", BAD)
def test_bad_actuator_tables_are_named(tmp_path: Path, old: str, new: str, field: str,
                                       reason: str) -> None:
    text = (ROOT / "models" / "scenarios" / "ets_marse.toml").read_text()
    assert text.count(old) == 1
    path = tmp_path / "scenario.toml"
    path.write_text(text.replace(old, new))
    with pytest.raises(ModelError) as err:
        load_scenario(model("ets_marse"), path)
    assert field in str(err.value) and reason in str(err.value)
    assert str(path) in str(err.value)


def test_elements_and_subsets() -> None:
    spec = load_scenario(model("ets_marse")).actuators
    assert spec is not None and spec.elements == ELEMENTS
    assert spec.only(("delay",)).elements == ("delay",)
    with pytest.raises(ValueError):
        spec.only(("gearbox",))
    with pytest.raises(ModelError, match="describes no drives"):
        load_scenario(model("puma560")).actuated()


def test_campaign_draws_drives_after_the_rigid_draw() -> None:
    """An actuated draw is the rigid draw (same wearer, errors, noise seed) plus its drives."""
    m = model("ets_marse")
    scenario = load_scenario(m)
    for run in range(6):
        rigid = draw(m, scenario, scenario.population, 3, run)
        driven = draw(m, scenario, scenario.population, 3, run, actuators=True)
        assert rigid.seed == driven.seed and rigid.case == driven.case
        assert np.array_equal(rigid.world.mass_error, driven.world.mass_error)
        s, b, d = driven.drives
        assert 0.7 <= s <= 1.3 and 0.5 <= b <= 2.0 and d in (0, 1, 2)
        spec = driven.world.actuators
        assert spec.delay_samples == d
        assert np.allclose(spec.elasticity.k1, scenario.actuators.elasticity.k1 * s)
        assert {"stiffness_scale", "bandwidth_scale", "delay_samples"} <= set(driven.columns())


def test_cli_actuators_as_deployed(tmp_path: Path) -> None:
    """A real process from another folder: the rigid row is the native loop's rigid run, and
    every row states the integration's error and the resonance."""
    out = tmp_path / "rows.json"
    p = subprocess.run([sys.executable, "-m", "smcgen", "actuators",
                        str(ROOT / "models" / "ets_marse.toml"), "--variants", "quick",
                        "--duration", "1.5", "--json", str(out), "--generated",
                        str(ROOT / "generated" / "ets_marse")],
                       cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "Table 3 under the drives" in p.stdout and "paper, case 1" in p.stdout
    rows = json.loads(out.read_text())["rows"]
    assert {r["variant"] for r in rows} == {"rigid, ideal drives", "elasticity + motor encoder",
                                            "all drives"}
    m = model("ets_marse")
    scenario = load_scenario(m)
    rigid = CLoop(m).run(build_world(m, scenario.world, scenario.cases[0]), scenario.exercise,
                         "nsotsmc", duration=1.5).metrics()
    row = next(r for r in rows if r["variant"] == "rigid, ideal drives" and r["case"] == 1)
    assert row["runs"]["nsotsmc"]["rms_error_deg"] == rigid["rms_error_deg"]
    for r in rows:
        assert r["resonance_hz"] > 5
        if r["variant"] != "rigid, ideal drives":
            assert r["integration_error_counts"] <= TOLERANCE_COUNTS
    bad = subprocess.run([sys.executable, "-m", "smcgen", "actuators",
                          str(ROOT / "models" / "puma560.toml")], cwd=tmp_path,
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "no drives" in bad.stderr and "Traceback" not in bad.stderr


def test_backlash_is_a_dead_zone_of_the_stated_width() -> None:
    """No torque inside the lost motion, the catalogue's spring (and its damping) shifted by
    half of it beyond; none given is the spring itself, bit for bit."""
    from smcgen.simulate.actuators import transmitted

    b = 2e-3
    with_gap = drives_of(ActuatorSpec(elasticity=dataclasses.replace(
        _spring(damping=3.0), backlash=b * ONE)), ONE, ONE)
    plain = drives_of(ActuatorSpec(elasticity=_spring(damping=3.0)), ONE, ONE)
    for phi in (-0.999e-3, 0.0, 0.5e-3, 0.999e-3):
        assert transmitted(with_gap, np.array([phi]), np.array([0.7]))[0] == 0.0
    for phi in (1.2e-3, -4e-3, 0.02):
        shifted = np.array([phi - math.copysign(b / 2, phi)])
        assert transmitted(with_gap, np.array([phi]), np.array([0.7]))[0] == pytest.approx(
            spring_torque(plain, shifted)[0] + 3.0 * 0.7, rel=1e-14)
    phis = np.linspace(-0.01, 0.01, 101)
    assert np.array_equal(transmitted(plain, phis, 0.7 + 0 * phis),
                          spring_torque(plain, phis) + 3.0 * 0.7)


def test_c_backlash_in_lockstep_with_the_python_plant(ets_loop: CLoop) -> None:
    m = model("ets_marse")
    scenario = load_scenario(m).actuated()
    spec = scenario.world.actuators
    e = spec.elasticity
    spec = dataclasses.replace(spec, elasticity=dataclasses.replace(
        e, backlash=np.radians(0.5) + 0 * e.k1))
    world = build_world(m, dataclasses.replace(scenario.world, actuators=spec),
                        scenario.cases[0])
    run = simulate(m, world, scenario.exercise, make_controller(m, "nsotsmc", "c"), "nsotsmc",
                   0.5)
    worst = 0.0
    delay = spec.delay_samples
    for k in range(delay, run.t.size - 1, 5):
        x = np.concatenate([run.q[k], run.v[k], run.drive[k]])
        got = ets_loop.advance_driven(world, x, run.tau[k - delay], k * TD, TD / world.substeps)
        want = np.concatenate([run.q[k + 1], run.v[k + 1], run.drive[k + 1]])
        worst = max(worst, float(np.max(np.abs(got - want) / np.maximum(1.0, np.abs(want)))))
    assert worst <= 1e-12
    windups = np.abs(run.drive[:, :7] - run.q)
    assert np.any(windups > np.radians(0.25))  # the gap was crossed, not only sat in


def test_elastic_drives_need_a_rotor_and_say_which_joint_has_none(tmp_path: Path) -> None:
    from smcgen.derive.model import load_model

    text = (ROOT / "models" / "ets_marse.toml").read_text()
    (tmp_path / "scenarios").mkdir()
    path = tmp_path / "ets_marse.toml"
    path.write_text(text.replace("armature = 0.15", "armature = 0", 1))
    (tmp_path / "scenarios" / "ets_marse.toml").write_bytes(
        (ROOT / "models" / "scenarios" / "ets_marse.toml").read_bytes())
    with pytest.raises(ModelError) as err:
        load_scenario(load_model(path))
    assert err.value.field == "joints[2].armature" and "elastic" in str(err.value)


@pytest.mark.slow
def test_a_drive_closer_to_ideal_is_integrated_not_diverged(tmp_path: Path) -> None:
    """A 20 kHz current loop (any of 10 kHz or faster did it) was reported DIVERGED by simulate
    and crashed `actuators` and `campaign --actuators`: the fixed RK4 step of the scenario was
    unstable for it, not the plant. The step is now refined until the closed loop is stable
    and the criterion holds."""
    text = (ROOT / "models" / "scenarios" / "ets_marse.toml").read_text()
    assert "bandwidth_hz = 1000.0" in text
    fast = tmp_path / "fast_loop.toml"
    fast.write_text(text.replace("bandwidth_hz = 1000.0", "bandwidth_hz = 20000.0"))
    cli = [sys.executable, "-m", "smcgen"]
    p = subprocess.run([*cli, "actuators", "ets_marse", "--scenario", str(fast), "--variants",
                        "all drives", "--duration", "0.3"], capture_output=True, text=True,
                       cwd=ROOT)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr[-2000:]
    assert "DIVERGED" not in p.stdout and "diverged" not in p.stdout, p.stdout[-2000:]
    row = next(line for line in p.stdout.splitlines() if line.strip().startswith("all drives"))
    assert "td/10 " not in row, row  # refined beyond the scenario's step
    p = subprocess.run([*cli, "simulate", "ets_marse", "--scenario", str(fast), "--actuators",
                        "--duration", "0.3"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0 and "DIVERGED" not in p.stdout, p.stdout[-2000:]
