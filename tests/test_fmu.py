"""The controller and the plant as FMUs (fmu/), checked by a real importer: FMPy validates
each FMU and runs it, and the runs are held to smcgen's own native C bit for bit."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from smcgen.bindings.runtime import Controller, load
from smcgen.fmu import cosim
from smcgen.fmu.package import build_controller, build_plant
from smcgen.simulate.c_plant import CLoop
from smcgen.simulate.loop import encoder_noise
from smcgen.simulate.world import scenario_world

from .support import FIGURES, ROOT, model

fmpy = pytest.importorskip("fmpy", reason="run ./setup.sh (FMPy)")
from fmpy.validation import validate_fmu  # noqa: E402

LOOP_SECONDS = 1.0  # of the exercise, per law and FMI version (the whole of it: slow test)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, int], Path]:
    """The controller and plant FMUs of ETS-MARSE's committed folder, FMI 3 and 2, and the
    float controller."""
    d = tmp_path_factory.mktemp("fmu")
    m = model("ets_marse")
    out = {}
    for version in (3, 2):
        out["controller", version] = build_controller(m, d / f"c{version}.fmu", version).path
        out["plant", version] = build_plant(m, d / f"p{version}.fmu", version).path
    out["float", 3] = build_controller(m, d / "f3.fmu", 3, "float").path
    return out


def test_every_fmu_passes_fmpys_validation(fmus: dict) -> None:
    problems = {key: validate_fmu(str(path)) for key, path in fmus.items()}
    assert all(not p for p in problems.values()), problems
    for path in fmus.values():
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
        assert "modelDescription.xml" in names
        assert any(n.startswith("binaries/") and n.endswith(".so") for n in names)
        assert any(n.startswith("sources/fmi") for n in names)


def _recorded(law: str, seconds: float):
    """A native closed-loop run of the exercise: the controller's inputs, sample by sample."""
    m = model("ets_marse")
    world, exercise = scenario_world(m)
    run = CLoop(m).run(world, exercise, law=law, duration=seconds)
    td = m.controller.sample_time
    return m, run, exercise.table(td, run.t.size)


@pytest.mark.parametrize("key", [("controller", 3), ("controller", 2), ("float", 3)])
def test_the_controller_fmu_steps_as_the_native_c(fmus: dict, key: tuple) -> None:
    """Fed a recorded run's measured positions and reference, sample by sample, in a fresh
    FMPy instance: the same torques and statuses as the controller's own C (built by the
    runtime, the same precision), bit for bit."""
    m, run, refs = _recorded("nsotsmc", 0.5)
    precision = "float" if key[0] == "float" else "double"
    unit = cosim._Unit(fmus[key], "controller")
    ctrl = Controller(load(m, precision))
    names = [j.name for j in m.joints]
    try:
        q_vr = unit.refs([f"q.{j}" for j in names])
        ref_vr = [unit.refs([f"{r}.{j}" for j in names]) for r in ("q_d", "qd_d", "qdd_d",
                                                                    "qddd_d")]
        tau_vr, status_vr = unit.refs([f"tau.{j}" for j in names]), unit.refs(["status"])
        unit.set_real(q_vr, run.q_meas[0])
        unit.fmu.exitInitializationMode()
        assert ctrl.init(run.q_meas[0]) >= 0
        td = m.controller.sample_time
        for k in range(run.t.size):
            unit.set_real(q_vr, run.q_meas[k])
            for vr, row in zip(ref_vr, refs[k], strict=True):
                unit.set_real(vr, row)
            unit.step(k * td, td)
            status, tau = ctrl.step(run.q_meas[k], tuple(refs[k]))
            got = unit.get_real(tau_vr)
            assert unit.get_int(status_vr)[0] == status, k
            assert np.array_equal(got, np.asarray(tau, dtype=float)), (k, got - tau)
    finally:
        unit.close()


@pytest.mark.parametrize("version", [3, 2])
def test_controller_and_plant_fmus_close_the_native_loop(fmus: dict, version: int) -> None:
    """The two FMUs coupled at the controller's period (fmu/cosim.py, over FMPy) against
    smcgen's native loop on the same world, reference table and encoder draws: encoder
    readings and torques equal bit for bit, for both of the paper's laws."""
    m = model("ets_marse")
    world, exercise = scenario_world(m)
    td = m.controller.sample_time
    loop = CLoop(m)
    for law in ("nsotsmc", "sosmc"):
        native = loop.run(world, exercise, law=law, duration=LOOP_SECONDS)
        steps = native.t.size
        logs = cosim.run(fmus["controller", version], fmus["plant", version],
                         [j.name for j in m.joints], exercise.table(td, steps),
                         encoder_noise(1, steps, m.n), law_code=m.controller.laws.index(law))
        assert np.array_equal(logs.q_meas, native.q_meas), law
        assert np.array_equal(logs.tau, native.tau), law
        assert np.array_equal(logs.status, native.status), law
        assert np.array_equal(logs.counts * world.resolution, native.q_meas), law
    FIGURES.append(f"FMI {version}: controller + plant FMUs over FMPy, {steps} samples per law, "
                   "torques and encoder readings equal to the native loop's bit for bit")


@pytest.mark.slow
@pytest.mark.parametrize("version", [3, 2])
def test_the_whole_exercise_through_the_fmus(fmus: dict, version: int) -> None:
    """Table 3's exercise whole (the fast test runs its first second), both laws."""
    m = model("ets_marse")
    world, exercise = scenario_world(m)
    td = m.controller.sample_time
    loop = CLoop(m)
    for law in ("nsotsmc", "sosmc"):
        native = loop.run(world, exercise, law=law)
        steps = native.t.size
        logs = cosim.run(fmus["controller", version], fmus["plant", version],
                         [j.name for j in m.joints], exercise.table(td, steps),
                         encoder_noise(1, steps, m.n), law_code=m.controller.laws.index(law))
        assert np.array_equal(logs.tau, native.tau) and np.array_equal(logs.q_meas,
                                                                       native.q_meas), law
    FIGURES.append(f"FMI {version}: the whole exercise ({steps} samples) through the FMUs, "
                   "both laws, bit for bit the native loop's")


def test_the_plant_with_drives_closes_the_native_driven_loop(fmus: dict, tmp_path: Path) -> None:
    """--actuators: the scenario's drives (springs, current loop, a command delay, the encoder
    on the rotor) at the step simulate --actuators chooses; the FMU loop is the native driven
    loop's, bit for bit."""
    from dataclasses import replace

    from fmpy import read_model_description
    from smcgen.simulate.scenario import load_scenario
    from smcgen.simulate.world import build_world

    m = model("ets_marse")
    plant = build_plant(m, tmp_path / "driven.fmu", actuators=True).path
    assert validate_fmu(str(plant)) == []
    text = read_model_description(str(plant)).description
    substeps = int(text.split("drives, ")[1].split(" RK4")[0])
    scenario = load_scenario(m).actuated()
    world = replace(build_world(m, scenario.world, scenario.cases[0]), substeps=substeps)
    assert world.drives is not None and world.drives.delay > 0
    td = m.controller.sample_time
    native = CLoop(m).run(world, scenario.exercise, law="nsotsmc", duration=0.5)
    steps = native.t.size
    logs = cosim.run(fmus["controller", 3], plant, [j.name for j in m.joints],
                     scenario.exercise.table(td, steps), encoder_noise(1, steps, m.n),
                     law_code=0)
    assert np.array_equal(logs.tau, native.tau) and np.array_equal(logs.q_meas, native.q_meas)


def test_a_second_importer_runs_the_same_loop(fmus: dict) -> None:
    """libcosim (the Open Simulation Platform's co-simulation library, over the FMI Library:
    no code of ours or FMPy's) couples the FMI 2 FMUs with its fixed-step algorithm, which
    steps both units on the values exchanged after the previous step. The arm holds its start
    against the wearer's disturbance; torques and encoder readings equal, bit for bit, those
    of the FMPy master run with the same (Jacobi) exchange, whose only difference from the
    native loop is the one sample the torque takes to reach the plant."""
    lc = pytest.importorskip("libcosimpy.CosimExecution", reason="run ./setup.sh (libcosimpy)")
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    m = model("ets_marse")
    names, n, td = [j.name for j in m.joints], m.n, m.controller.sample_time
    start = scenario_world(m)[1].start
    steps = round(LOOP_SECONDS / td)
    ex = lc.CosimExecution.from_step_size(step_size=round(td * 1e9))  # ns
    paths = {u: str(fmus[u, 2]) for u in ("controller", "plant")}
    c = ex.add_local_slave(CosimLocalSlave(fmu_path=paths["controller"], instance_name="c"))
    p = ex.add_local_slave(CosimLocalSlave(fmu_path=paths["plant"], instance_name="p"))
    vc, vp = (cosim.value_references(paths[u]) for u in ("controller", "plant"))
    for j in names:
        ex.connect_real_variables(p, vp[f"q_meas.{j}"], c, vc[f"q.{j}"])
        ex.connect_real_variables(c, vc[f"tau.{j}"], p, vp[f"tau.{j}"])
    for j, s in zip(names, start, strict=True):
        ex.real_initial_value(c, vc[f"q_d.{j}"], float(s))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    tau, meas = np.zeros((steps, n)), np.zeros((steps, n))
    for k in range(steps):
        assert ex.step(1)
        tau[k] = obs.last_real_values(c, [vc[f"tau.{j}"] for j in names])
        meas[k] = obs.last_real_values(p, [vp[f"q_meas.{j}"] for j in names])
    refs = np.zeros((steps, 4, n))
    refs[:, 0] = start
    ours = cosim.run(fmus["controller", 2], fmus["plant", 2], names, refs,
                     np.zeros((steps + 1, n)), scheme="jacobi")
    assert np.array_equal(tau, ours.tau)
    assert np.array_equal(meas[:-1], ours.q_meas[1:])  # the reading after step k, used at k+1
    held = float(np.degrees(np.abs(meas - start).max()))
    assert held < 1.0, held
    FIGURES.append(f"libcosim: {steps} samples of the FMI 2 loop equal to FMPy's Jacobi run bit "
                   f"for bit; the arm held within {held:.3f} deg of its start")


@pytest.mark.parametrize("robot", ["puma560", "stanford"])
def test_other_robots_fmus_close_the_native_loop(tmp_path: Path, robot: str) -> None:
    """PUMA 560 (the paper's two laws only: no torque law's state fields) and the Stanford arm
    (a prismatic joint: forces, metres): valid FMUs whose loop is the native one, bit for bit."""
    m = model(robot)
    c = build_controller(m, tmp_path / "c.fmu").path
    p = build_plant(m, tmp_path / "p.fmu").path
    assert validate_fmu(str(c)) == [] and validate_fmu(str(p)) == []
    world, exercise = scenario_world(m)
    td = m.controller.sample_time
    native = CLoop(m).run(world, exercise, law=m.controller.laws[0], duration=0.5)
    steps = native.t.size
    logs = cosim.run(c, p, [j.name for j in m.joints], exercise.table(td, steps),
                     encoder_noise(1, steps, m.n), law_code=0)
    assert np.array_equal(logs.tau, native.tau) and np.array_equal(logs.q_meas, native.q_meas)


def test_a_bad_parameter_is_an_fmi_error_and_the_next_call_works(fmus: dict) -> None:
    """NaN gain, an out-of-range law code, a negative td, writing an output, a fixed parameter
    after initialisation, a step of the wrong size: each fmi3Error with the reason logged,
    the state unchanged, and the next good call works."""
    from fmpy.fmi1 import FMICallException

    m = model("ets_marse")
    unit = cosim._Unit(fmus["controller", 3], "controller")
    try:
        names = [j.name for j in m.joints]
        q0 = 0.5 * (m.q_min + m.q_max)
        unit.set_real(unit.refs([f"q.{j}" for j in names]), q0)
        with pytest.raises(FMICallException):  # td < 0 is out of its range: init refuses it
            unit.set_real(unit.refs(["td"]), [-5e-4])
            unit.fmu.exitInitializationMode()
        unit.set_real(unit.refs(["td"]), [m.controller.sample_time])
        unit.fmu.exitInitializationMode()
        td = m.controller.sample_time
        phi = unit.refs([f"phi.{names[0]}"])
        before = unit.get_real(phi)
        bad = [lambda: unit.set_real(phi, [float("nan")]),
               lambda: unit.set_int(unit.refs(["law"]), [99]),
               lambda: unit.set_real(unit.refs([f"tau.{names[0]}"]), [1.0]),
               lambda: unit.set_real(unit.refs(["td"]), [1e-3]),
               lambda: unit.step(0.0, 2 * td)]
        for call in bad:
            with pytest.raises(FMICallException, match="status 3"):
                call()
        assert np.array_equal(unit.get_real(phi), before)
        unit.set_real(unit.refs(["q_d." + j for j in names]), q0)
        unit.step(0.0, td)
        assert unit.get_int(unit.refs(["status"]))[0] >= 0
        unit.set_real(phi, [2 * before[0]])  # a good value after the refusals is taken
        assert unit.get_real(phi)[0] == 2 * before[0]
    finally:
        unit.close()


def test_fmu_command_as_deployed(tmp_path: Path) -> None:
    """`smcgen fmu` in another folder, a real process: the file, its default name, the
    refusal to overwrite, and the same bytes from a second build."""
    cmd = [sys.executable, "-m", "smcgen", "fmu", str(ROOT / "models" / "ets_marse.toml"),
           "--generated", str(ROOT / "generated" / "ets_marse")]
    first = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    path = tmp_path / "ets_marse_controller.fmu"
    data = path.read_bytes()
    again = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert again.returncode == 2 and "pass --force" in again.stderr
    assert "Traceback" not in again.stderr and path.read_bytes() == data
    forced = subprocess.run([*cmd, "--force"], cwd=tmp_path, capture_output=True, text=True,
                            timeout=600)
    assert forced.returncode == 0, forced.stderr
    assert path.read_bytes() == data  # byte for byte the same FMU
    # FMPy's own driver, in a fresh process in that folder: a reference step of 0.1 rad
    script = ("import fmpy, numpy as np\n"
              "r = fmpy.simulate_fmu('ets_marse_controller.fmu', stop_time=0.05, "
              "output_interval=5e-4, start_values={'q_d.elbow_flexion': 0.1})\n"
              "assert len(r) == 101 and (r['status'] >= 0).all(), r['status']\n"
              "assert np.isfinite(r['tau.elbow_flexion']).all()\n"
              "print(r['tau.elbow_flexion'][-1])\n")
    ran = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                         text=True, timeout=300)
    assert ran.returncode == 0, ran.stderr
    FIGURES.append(f"controller FMU (FMI 3, ETS-MARSE, four laws): {len(data) / 1024:.0f} KiB")
