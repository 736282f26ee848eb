"""The three plants of the closed loop agree: Pinocchio's aba under RK4 (the Python loop), the
generated C plant in the native loop, and MuJoCo. Mirrors derive/plant.py, simulate/c_plant.py
and simulate/mujoco_plant.py."""

from __future__ import annotations

import ctypes
import dataclasses
import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from smcgen.derive.plant import plant_function
from smcgen.simulate.c_plant import CLoop
from smcgen.simulate.loop import Run, advance, make_controller, simulate
from smcgen.simulate.mujoco_plant import MujocoPlant
from smcgen.simulate.world import scenario_world

from .support import FIGURES, ROOT, model

PLANT_TOL = 1e-12  # relative to the largest |qdd| of the sample: the plant is exact algebra
LOCKSTEP_TOL = 1e-12  # rad and rad/s, one sample of RK4 from the same state and torque
# Whole runs: the two plants round differently (1e-16 per step) and the loop amplifies it
# where the law switches, so over 2 s the bound is looser, far below an encoder count (3e-5 rad).
RUN_Q_TOL, RUN_TAU_TOL = 1e-9, 1e-6  # rad, N m


@pytest.fixture(scope="module")
def ets_loop() -> CLoop:
    return CLoop(model("ets_marse"))


@pytest.mark.parametrize("name", ["ets_marse", "puma560", "stanford"])
def test_plant_function_is_the_worlds_forward_dynamics(name: str) -> None:
    """qdd of the parametric plant with the world's theta = Pinocchio's aba of the world."""
    m = model(name)
    world, _ = scenario_world(m, 1)
    fn = plant_function(m)
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(40):
        q = rng.uniform(m.q_min, m.q_max)
        v, u = rng.uniform(-2, 2, m.n), rng.uniform(-10, 10, m.n)
        ref = pin.aba(world.pin_model, world.data, q, v, u)
        got = np.array(fn(q, v, u, world.theta.ravel())).ravel()
        worst = max(worst, np.abs(got - ref).max() / max(1.0, np.abs(ref).max()))
    assert worst <= PLANT_TOL
    FIGURES.append(f"plant {name}: parametric forward dynamics vs aba {worst:.1e} (rel)")


def test_c_plant_is_the_printed_function(ets_loop: CLoop) -> None:
    m = model("ets_marse")
    world, _ = scenario_world(m, 2)
    fn = plant_function(m)
    rng = np.random.default_rng(4)
    c_fn = ets_loop.lib.lib.ets_marse_plant
    for _ in range(20):
        args = [rng.uniform(m.q_min, m.q_max), rng.uniform(-2, 2, m.n),
                rng.uniform(-10, 10, m.n), np.ascontiguousarray(world.theta.ravel())]
        out = np.zeros(m.n)
        c_fn(*(a.ctypes.data_as(ctypes.c_void_p) for a in [*args, out]))
        ref = np.array(fn(*args)).ravel()
        assert np.abs(out - ref).max() <= PLANT_TOL * max(1.0, np.abs(ref).max())


@pytest.fixture(scope="module")
def python_run() -> Run:
    m = model("ets_marse")
    world, exercise = scenario_world(m, 1)
    return simulate(m, world, exercise, make_controller(m, "nsotsmc", "c"), "nsotsmc", 2.0)


def test_c_advance_in_lockstep_with_the_python_plant(ets_loop: CLoop, python_run: Run) -> None:
    """From the Python run's state and torque at every sample, one sample of the C plant lands
    where the Python plant did."""
    m = model("ets_marse")
    world, _ = scenario_world(m, 1)
    td = m.controller.sample_time
    h = td / world.substeps
    worst_q = worst_v = 0.0
    for k in range(python_run.t.size - 1):
        q, v = ets_loop.advance(world, python_run.q[k], python_run.v[k], python_run.tau[k],
                                k * td, h)
        worst_q = max(worst_q, np.abs(q - python_run.q[k + 1]).max())
        worst_v = max(worst_v, np.abs(v - python_run.v[k + 1]).max())
    assert worst_q <= LOCKSTEP_TOL and worst_v <= LOCKSTEP_TOL
    FIGURES.append(f"C plant lockstep vs Pinocchio plant, {python_run.t.size} samples: "
                   f"q {worst_q:.1e} rad, v {worst_v:.1e} rad/s")


def test_native_loop_reproduces_the_python_loop(ets_loop: CLoop, python_run: Run) -> None:
    m = model("ets_marse")
    world, exercise = scenario_world(m, 1)
    run = ets_loop.run(world, exercise, "nsotsmc", duration=2.0)
    dq = np.abs(run.q - python_run.q).max()
    dtau = np.abs(run.tau - python_run.tau).max()
    assert np.array_equal(run.q_meas[:100], python_run.q_meas[:100])  # same encoder draws
    assert np.array_equal(run.status, python_run.status)
    assert dq <= RUN_Q_TOL and dtau <= RUN_TAU_TOL
    FIGURES.append(f"native loop vs Python loop, 2 s: q {dq:.1e} rad, tau {dtau:.1e} N m")


def test_mujoco_free_response_is_the_same_ode() -> None:
    """No friction, no disturbance, zero torque: the arm falls the same way in both engines."""
    m = model("ets_marse")
    world, exercise = scenario_world(m, 1)
    world = dataclasses.replace(world, viscous=0 * world.viscous, coulomb=0 * world.coulomb,
                                dis_amp=0 * world.dis_amp)
    mj = MujocoPlant(m, world, friction=False, disturbance=False)
    td = m.controller.sample_time
    h = td / world.substeps
    q, v = exercise.start.copy(), np.zeros(m.n)
    qm, vm = q.copy(), v.copy()
    tau = np.zeros(m.n)
    for k in range(1000):
        q, v = advance(world, q, v, tau, k * td, h, world.substeps)
        qm, vm = mj.advance(world, qm, vm, tau, k * td, h, world.substeps)
    moved = np.abs(q - exercise.start).max()
    assert moved > 0.1  # it did fall
    assert np.abs(q - qm).max() <= 1e-12 and np.abs(v - vm).max() <= 1e-11
    FIGURES.append(f"MuJoCo free response 0.5 s ({moved:.2f} rad of motion): "
                   f"q {np.abs(q - qm).max():.1e} rad")


def test_mujoco_closed_loop_close_to_the_world(python_run: Run) -> None:
    """With MuJoCo's own dry friction (a soft constraint, not the world's tanh) the loops differ
    by the friction model only: RMS error within 25 %, RMS torque within 5 %."""
    m = model("ets_marse")
    world, exercise = scenario_world(m, 1)
    run = MujocoPlant(m, world).run(exercise, make_controller(m, "nsotsmc", "c"), "nsotsmc",
                                    duration=2.0)
    a, b = run.metrics(), python_run.metrics()
    e = a["rms_error_deg"] / b["rms_error_deg"]
    t = a["rms_torque_nm"] / b["rms_torque_nm"]
    assert a["finite"] and 0.75 <= e <= 1.25 and 0.95 <= t <= 1.05
    FIGURES.append(f"MuJoCo vs Pinocchio plant, closed loop 2 s: RMS error x{e:.3f}, "
                   f"RMS torque x{t:.3f}")


@pytest.mark.parametrize("name", ["ets_marse", "stanford"])
def test_exported_mjcf_is_the_model(name: str) -> None:
    """`smcgen mjcf`'s file, read by MuJoCo, has the model's inertia matrix and bias forces."""
    import mujoco
    from smcgen.oracle.pinocchio_model import from_model
    from smcgen.simulate.mujoco_plant import model_mjcf

    m = model(name)
    mj = mujoco.MjModel.from_xml_string(model_mjcf(m, 5e-5))
    data = mujoco.MjData(mj)
    pm = from_model(m)
    pd = pm.createData()
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(20):
        q, v = rng.uniform(m.q_min, m.q_max), rng.uniform(-2, 2, m.n)
        data.qpos[:], data.qvel[:] = q, v
        mujoco.mj_forward(mj, data)
        full = np.zeros((m.n, m.n))
        mujoco.mj_fullM(mj, data, full)
        M = pin.crba(pm, pd, q)
        M = np.triu(M) + np.triu(M, 1).T
        bias = pin.nonLinearEffects(pm, pd, q, v)
        worst = max(worst, np.abs(full - M).max() / np.abs(M).max(),
                    np.abs(data.qfrc_bias - bias).max() / max(1.0, np.abs(bias).max()))
    assert worst <= 1e-12
    FIGURES.append(f"MJCF export {name}: MuJoCo's M and bias vs Pinocchio {worst:.1e} (rel)")


def test_mjcf_refuses_what_mujoco_would_change() -> None:
    """PUMA 560's published link-3 inertia breaks the triangle inequality (the model file waives
    the check); MuJoCo would refuse it or, with balanceinertia, change it: refused, named."""
    from smcgen.derive.errors import ModelError
    from smcgen.simulate.mujoco_plant import model_mjcf

    with pytest.raises(ModelError) as exc:
        model_mjcf(model("puma560"), 5e-5)
    assert exc.value.field.startswith("links[") and "triangle" in exc.value.reason


def test_cli_mjcf(tmp_path: Path) -> None:
    import subprocess
    import sys

    import mujoco

    for extra, name in (([], "model.xml"), (["--case", "2"], "world.xml")):
        out = tmp_path / name
        p = subprocess.run([sys.executable, "-m", "smcgen", "mjcf", "ets_marse", "-o", str(out),
                            *extra], capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
        assert mujoco.MjModel.from_xml_path(str(out)).nv == 7
    bad = subprocess.run([sys.executable, "-m", "smcgen", "mjcf", "ets_marse", "-o",
                          str(tmp_path / "x.xml"), "--case", "9"], capture_output=True, text=True)
    assert bad.returncode == 2 and "no case 9" in bad.stderr and "Traceback" not in bad.stderr


def test_the_native_loops_world_struct_is_what_ctypes_mirrors(tmp_path: Path) -> None:
    """c_plant._World mirrors smc_sim.h's smc_sim_world by hand: the C compiler says where
    every field is and how big the struct is, and the disturbance's term limit is one number."""
    import subprocess

    from smcgen.bindings.toolchain import robot_defines
    from smcgen.simulate.actuators import (
        CURRENT_LOOP,
        ELASTIC,
        MAX_DELAY,
        MOTOR_ENCODER,
        PARAMS,
    )
    from smcgen.simulate.c_plant import _World
    from smcgen.simulate.scenario import MAX_DISTURBANCE_TERMS

    from .support import ROOT

    fields = [name for name, _ in _World._fields_]
    src = tmp_path / "probe.c"
    src.write_text("#include <stdio.h>\n#include <stddef.h>\n#include \"smc_sim.h\"\n"
                   "int main(void) {\n"
                   + "".join(f'  printf("{f} %zu\\n", offsetof(smc_sim_world, {f}));\n'
                             for f in fields)
                   + '  printf("size %zu\\n", sizeof(smc_sim_world));\n'
                   '  printf("max_terms %d\\n", SMC_SIM_MAX_TERMS);\n'
                   '  printf("max_delay %d\\n", SMC_SIM_MAX_DELAY);\n'
                   + "".join(f'  printf("param_{p} %d\\n", SMC_SIM_{p.upper()});\n'
                             for p in PARAMS)
                   + '  printf("params %d\\n", SMC_SIM_DRIVE_PARAMS);\n'
                   '  printf("flags %d %d %d\\n", SMC_SIM_ELASTIC, SMC_SIM_CURRENT_LOOP, '
                   'SMC_SIM_MOTOR_ENCODER);\n  return 0;\n}\n')
    exe = tmp_path / "probe"
    rt = ROOT / "runtime_c"
    subprocess.run(["gcc", "-std=c99", *robot_defines("ets_marse"), f"-I{rt / 'include'}",
                    f"-I{rt / 'sim'}", f"-I{ROOT / 'generated' / 'ets_marse'}", str(src), "-o",
                    str(exe)], check=True)
    out = dict(line.split(maxsplit=1) for line in subprocess.run(
        [str(exe)], check=True, capture_output=True, text=True).stdout.splitlines())
    for name in fields:
        assert int(out[name]) == getattr(_World, name).offset, name
    assert int(out["size"]) == ctypes.sizeof(_World)
    assert int(out["max_terms"]) == MAX_DISTURBANCE_TERMS
    # the drives' per-joint layout and flags (simulate/actuators.py)
    assert int(out["max_delay"]) == MAX_DELAY
    assert [int(out[f"param_{p}"]) for p in PARAMS] == list(range(len(PARAMS)))
    assert int(out["params"]) == len(PARAMS)
    assert out["flags"] == f"{ELASTIC} {CURRENT_LOOP} {MOTOR_ENCODER}"


def test_a_native_loop_of_other_code_never_runs(tmp_path: Path, monkeypatch) -> None:
    """A cached library is loaded only if it says it was built from this model's code: one of
    another robot copied over the cached file is rebuilt, and one passed explicitly is refused
    (before, it ran silently with wrong results and wrong campaign rows)."""
    import shutil

    from smcgen.derive.errors import ModelError
    from smcgen.simulate import c_plant

    monkeypatch.setenv("SMCGEN_CACHE_DIR", str(tmp_path / "cache"))
    ets, puma = model("ets_marse"), model("puma560")
    lib_ets, lib_puma = c_plant.build(ets), c_plant.build(puma)
    with pytest.raises(ModelError, match="built from other code"):
        CLoop(ets, library=lib_puma)
    shutil.copyfile(lib_puma, tmp_path / "other.so")
    os.replace(tmp_path / "other.so", lib_ets)  # the cache's file replaced (a new inode: the
    # loaded one stays mapped as it was)
    from smcgen.paths import default_generated

    ids = {m.name: c_plant.build_id(m, default_generated(m.name).resolve()) for m in (ets, puma)}
    assert c_plant._built_from(lib_ets) == ids["puma560"]
    # A fresh process (this one has the replaced file loaded under its path, and the loader
    # reuses a path it knows): the library is rebuilt in its place and runs.
    import subprocess
    import sys

    code = ("from smcgen.derive.model import load_model\n"
            "from smcgen.simulate import c_plant\n"
            "m = load_model('models/ets_marse.toml')\n"
            "c_plant.CLoop(m)\n"
            "print(c_plant._built_from(c_plant.build(m)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, env={**os.environ, "SMCGEN_CACHE_DIR": str(tmp_path / "cache")})
    assert out.returncode == 0 and out.stdout.strip() == ids["ets_marse"], out.stderr[-2000:]


def _stiff_world(smoothing: float):
    """ETS-MARSE's case-1 world with its Coulomb friction sharpened to `smoothing` rad/s: at
    1e-5 the friction at rest is a damper RK4 at the scenario's td/10 cannot integrate."""
    from smcgen.simulate.scenario import load_scenario
    from smcgen.simulate.world import build_world

    m = model("ets_marse")
    sc = load_scenario(m)
    spec = dataclasses.replace(sc.world, coulomb_smoothing=smoothing)
    return m, sc, build_world(m, spec, sc.cases[0])


def test_a_world_is_integrated_no_coarser_than_its_friction_allows() -> None:
    """Below the stable step a joint at rest chatters: the integrator, not the robot, sets what
    the encoder reads (a hobby arm's gripper moved 0.07 rad/s RMS at rest, and identification
    fitted the chatter). The world raises every step count asked of it to the stable one, and
    a joint braked by friction comes to rest."""
    m, sc, world = _stiff_world(1e-5)
    td = m.controller.sample_time
    assert world.stable_substeps > sc.world.substeps
    assert world.substeps == world.stable_substeps
    assert dataclasses.replace(world, substeps=1).substeps == world.stable_substeps
    # ETS-MARSE's own world needs no more than its scenario's td/10: its figures stay put
    _, _, own = _stiff_world(sc.world.coulomb_smoothing)
    assert own.stable_substeps == 1 and own.substeps == sc.world.substeps

    q = np.asarray(sc.exercise.start, dtype=float)
    hold = pin.rnea(world.pin_model, world.data, q, np.zeros(m.n), np.zeros(m.n))
    disturbance = world.disturbance
    world.disturbance = lambda t: np.zeros(m.n)  # only friction brakes the joints
    try:
        tails = {}
        for sub in (sc.world.substeps, world.substeps):
            x, v = q.copy(), np.full(m.n, 1e-3)  # rad/s: friction stops it in ms
            speeds = []
            for k in range(200):
                x, v = advance(world, x, v, hold, k * td, td / sub, sub)
                speeds.append(np.abs(v).max())
            tails[sub] = max(speeds[-50:])
    finally:
        world.disturbance = disturbance
    FIGURES.append(f"stiff friction at rest: |v| after 0.075 s {tails[sc.world.substeps]:.3g} "
                   f"rad/s at td/{sc.world.substeps}, {tails[world.substeps]:.3g} at the "
                   f"world's td/{world.substeps}")
    # at td/10 the joints chatter across the whole of tanh's linear band, which on a hobby
    # arm's gripper (0.01 rad/s) read as viscous friction
    assert tails[world.substeps] < 1e-3 * world.coulomb_smoothing, tails
    assert tails[sc.world.substeps] > 0.5 * world.coulomb_smoothing, tails


def test_a_world_too_stiff_for_a_fixed_step_is_refused() -> None:
    from smcgen.derive.errors import ModelError

    with pytest.raises(ModelError) as info:
        _stiff_world(1e-9)
    assert info.value.field == "world.coulomb_smoothing", str(info.value)
    assert "steps per sample" in str(info.value)
