"""Off the ETS-MARSE path: a robot without a scenario file, a run that diverges or strays, a
URDF without drive limits, an excitation that cannot excite. Each says what it assumed or what
went wrong, names cases by what they are, and flags what is no result (issue 24)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from smcgen.simulate.comparison import Comparison, failures, print_table
from smcgen.simulate.loop import Diverged, Run
from smcgen.simulate.scenario import generic_scenario

from .support import ROOT, model

CLI = [sys.executable, "-m", "smcgen.cli"]


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.fixture(scope="module")
def bare(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """PUMA 560 without its scenario file, generated: a robot smcgen has no scenario for."""
    d = tmp_path_factory.mktemp("bare")
    shutil.copy(ROOT / "models" / "puma560.toml", d / "arm.toml")
    assert _run("generate", "arm.toml", cwd=d).returncode == 0
    return d


def test_simulate_says_it_uses_the_generic_scenario_and_names_cases(bare: Path) -> None:
    p = _run("simulate", "arm.toml", "--duration", "1", "--plot", "plots", cwd=bare)
    assert p.returncode == 0, p.stderr
    assert "scenario: the generic one" in p.stdout and "Table 3" not in p.stdout
    assert "paper" not in p.stdout
    assert "case 1: generic: 1 kg payload" in p.stdout
    assert sorted(f.name for f in (bare / "plots").iterdir()) == [
        "puma560_fig3_case1.png", "puma560_fig3_case2.png"]


@pytest.mark.slow
def test_faults_run_on_a_robot_without_a_scenario(bare: Path) -> None:
    p = _run("faults", "arm.toml", cwd=bare)
    assert p.returncode in (0, 1), p.stderr  # 1: a fault's criterion failed, reported
    for name in ("sample lost (NaN)", "dropout burst", "stuck sensor", "sampling jitter", "push"):
        assert name in p.stdout, name


def _run_of(controller: str, err_deg: float) -> Run:
    t = np.arange(200) * 5e-4
    n = 6
    q_d = np.zeros((200, n))
    q_d[:, 1] = np.radians(10) * np.sin(t)
    q = q_d.copy()
    q[:, 1] += np.radians(err_deg)
    z = np.zeros((200, n))
    return Run(subject=1, controller=controller, t=t, q=q, v=z, q_meas=q, q_d=q_d, qd_d=z,
               tau=z + 1.0, status=np.zeros(200, dtype=int), joints=(1,), labels=("j2",))


def test_a_lost_or_diverged_run_is_flagged_and_forms_no_ratio(
        capsys: pytest.CaptureFixture[str]) -> None:
    m = model("puma560")
    runs = [_run_of("nsotsmc", 0.1), _run_of("sosmc", 400.0), Diverged(2, "nsotsmc", 1.25),
            _run_of("sosmc", 0.2)]
    runs[3].subject = 2
    print_table(Comparison(m, runs, "c", generic_scenario(m)))
    out = capsys.readouterr().out
    assert "DIVERGED" in out and "t = 1.250 s" in out
    lines = [line for line in out.splitlines() if " sosmc " in line and "case 1" in line]
    assert lines and lines[0].rstrip().endswith("LOST")
    assert "proposed/SOSMC" not in out  # neither case has two runs that track
    named = failures(Comparison(m, runs, "c", generic_scenario(m)))
    assert [line.split(" in ")[0] for line in named] == ["sosmc", "nsotsmc"], named
    assert "lost the arm" in named[0] and "diverged at t = 1.250 s" in named[1]


def test_simulate_fails_on_a_law_that_loses_the_arm_and_names_the_estimator(
        tmp_path: Path) -> None:
    """ETS-MARSE with backward differences of its own scenario's encoders: both laws lose the
    arm (N-SSOTSMC saturating on every sample). The table is printed, but the command exits 1
    with each run named, so `smcgen run` and a pipeline stop there."""
    text = (ROOT / "models" / "ets_marse.toml").read_text()
    changed = text.replace('\nestimator = "lowpass"', '\nestimator = "backward"', 1)
    assert changed != text
    (tmp_path / "ets_marse.toml").write_text(changed)
    (tmp_path / "scenarios").mkdir()
    shutil.copy(ROOT / "models" / "scenarios" / "ets_marse.toml", tmp_path / "scenarios")
    assert _run("generate", "ets_marse.toml", cwd=tmp_path).returncode == 0
    p = _run("simulate", "ets_marse.toml", "--subject", "1", "--duration", "2", cwd=tmp_path)
    assert p.returncode == 1, p.stdout + p.stderr
    assert "LOST" in p.stdout and "Traceback" not in p.stderr
    lines = p.stderr.splitlines()
    assert any(x.startswith("smcgen simulate: nsotsmc in subject 1: lost the arm")
               for x in lines), p.stderr
    assert any('estimator = "backward"' in x and "rad/s^2" in x for x in lines), p.stderr


def test_a_continuous_joint_without_limits_needs_them_given(tmp_path: Path) -> None:
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(
        '<robot name="c"><link name="base"/><link name="l0"><inertial><mass value="1"/>'
        '<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="j0" type="continuous"><parent link="base"/><child link="l0"/>'
        '<axis xyz="0 0 1"/></joint></robot>')
    p = _run("import", str(urdf), "-o", "m.toml", cwd=tmp_path)
    assert p.returncode == 2 and "--effort" in p.stderr and not (tmp_path / "m.toml").exists()
    p = _run("import", str(urdf), "-o", "m.toml", "--effort", "5", "--velocity", "3",
             cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "drive limits from --effort/--velocity" in p.stdout
    text = (tmp_path / "m.toml").read_text()
    assert "torque_limit = 5.0" in text and "given to smcgen import" in text


def test_excite_refuses_a_trajectory_identify_would_refuse(tmp_path: Path) -> None:
    """A joint whose limits leave it 0.002 rad cannot be excited: excite says so, naming the
    joint's limits, and writes nothing (before, it wrote a trajectory of condition number 1e10
    without a word). One with room to move but barely excited gets a trajectory and a note
    naming the weakest direction's base parameters, each whole, never cut mid-term."""
    text = (ROOT / "models" / "ets_marse.toml").read_text()
    start = text.index("[[joints]]")
    block_end = text.index("[[joints]]", start + 1)
    block = text[start:block_end]
    line = next(ln for ln in block.splitlines() if ln.startswith("position_limits"))
    for name, limits in (("narrow", "[-0.001, 0.001]"), ("tight", "[-0.03, 0.03]")):
        narrow = block.replace(line, f"position_limits = {limits}")
        (tmp_path / f"{name}.toml").write_text(text[:start] + narrow + text[block_end:])
    p = _run("excite", "narrow.toml", "-o", "t.csv", "--period", "2", "--periods", "1",
             "--harmonics", "2", "--iterations", "2", cwd=tmp_path)
    assert p.returncode == 2, p.stdout + p.stderr
    assert "position_limits: the range leaves the joint 0.0018 rad to move" in p.stderr
    assert not (tmp_path / "t.csv").exists()
    p = _run("excite", "tight.toml", "-o", "t.csv", "--period", "2", "--periods", "1",
             "--harmonics", "2", "--iterations", "2", cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    from smcgen.derive.model import load_model
    from smcgen.derive.regressor import Regressor
    from smcgen.identify.base import base_parameters

    m = load_model(tmp_path / "tight.toml")
    whole = set(base_parameters(m, Regressor(m)).expressions())
    named = p.stdout.split("the weakest is made of ", 1)[1].split(" (more", 1)[0].split("; ")
    assert named and all(x in whole for x in named), named


@pytest.mark.slow
def test_an_imported_arm_whose_rpy_are_rounded_is_told_why_it_cannot_be_identified(
        tmp_path: Path) -> None:
    """xArm7's URDF writes pi/2 as 1.5708 (3.7e-6 rad off): import names those joints, and
    excite's note says that the regrouping coefficients of 1e-9..1e-4 come from them (the
    condition number was 5e10; with the angles written exactly, 1.8e5)."""
    from .test_import import ARMS, _erd

    urdf = _erd(ARMS["xarm7"][0])
    p = _run("import", str(urdf), "-o", "arm.toml", "--name", "xarm7", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "rpy angles within 1e-4 rad of a multiple of pi/2" in p.stdout and "joint2" in p.stdout
    with (tmp_path / "arm.toml").open("a") as fh:
        fh.write("\n[controller]\nsample_time = 5e-4\nphi = 15.7\nlambda = 42.2\nk = 15\n"
                 'beta = 1.5\nestimator = "backward"\nlowpass_cutoff_hz = 20\n'
                 'lowpass_damping = 0.7\nsource = "Table 2"\n')
    p = _run("excite", "arm.toml", "-o", "t.csv", "--period", "5", "--periods", "1",
             "--harmonics", "3", "--iterations", "12", cwd=tmp_path)
    # identify holds what the motion barely sees near the prior, so excite writes the
    # trajectory and says why it is ill-conditioned
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    assert "the weakest is made of" in p.stdout and '"pi/2"' in p.stdout, p.stdout
    assert (tmp_path / "t.csv").exists()
