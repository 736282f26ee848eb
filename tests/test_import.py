"""`smcgen import`: the fixed-base serial arms of example-robot-data imported, generated, built
and checked against Pinocchio's own URDF parser; round trips; bad URDFs end in one line."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from smcgen.bindings.runtime import load
from smcgen.derive.errors import ModelError
from smcgen.derive.model import load_model
from smcgen.derive.robot import RobotModel
from smcgen.derive.urdf import to_urdf
from smcgen.importers.urdf import ImportedModel, import_urdf
from smcgen.oracle.pinocchio_model import from_model, urdf_oracle
from smcgen.verify.checks import KERNEL_TOL, check_kernels, sample_states

from smcgen import api

from .support import FIGURES, ROOT, model

# Every fixed-base serial arm example-robot-data ships (the rest are legged, humanoid, flying,
# hands or branched without a single arm), with the tip that makes it a chain where it has one.
ARMS = {
    "ur3": ("ur_description/urdf/ur3_robot.urdf", None),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", None),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", None),
    "ur5_gripper": ("ur_description/urdf/ur5_gripper.urdf", None),
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand"),  # fingers locked at 0
    "kinova": ("kinova_description/robots/kinova.urdf", None),  # continuous joints
    "xarm7": ("xarm_description/urdf/xarm7.urdf", None),
    "z1": ("z1_description/urdf/z1.urdf", None),
    "so100": ("so_arm_description/urdf/so100.urdf", None),
    "so101": ("so_arm_description/urdf/so101.urdf", None),
    "talos_left_arm": ("talos_data/robots/talos_left_arm.urdf", None),
    "finger_edu": ("finger_edu_description/robots/finger_edu.urdf", None),
}


def test_a_urdf_without_drive_limits_is_refused_unless_given() -> None:
    """example-robot-data's double pendulum writes effort="0": no drive limit to saturate at
    (--effort and --velocity give one: tests/test_offpath.py); its revolute joints also have
    lower = upper = 0, which stays refused."""
    urdf = _erd("double_pendulum_description/urdf/double_pendulum.urdf")
    with pytest.raises(ModelError, match=r"joint 'joint1' <limit> effort: 0: .* --effort"):
        import_urdf(urdf)
    with pytest.raises(ModelError, match=r"lower 0 must be below upper 0"):
        import_urdf(urdf, effort=5.0, velocity=3.0)


def _erd(rel: str) -> Path:
    import cmeel  # example-robot-data's URDFs live in cmeel's prefix

    path = (Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix" / "share"
            / "example-robot-data" / "robots" / rel)
    if not path.is_file():
        pytest.skip(f"example-robot-data has no {rel}")
    return path


def _names(imported: ImportedModel, m: RobotModel) -> dict[str, str]:
    return dict(zip([lk.name for lk in m.links], imported.links, strict=True)) | dict(
        imported.frames)


def _write(tmp_path: Path, imported: ImportedModel) -> RobotModel:
    path = tmp_path / f"{imported.name}.toml"
    path.write_text(imported.text)
    return load_model(path)


@pytest.mark.slow
@pytest.mark.parametrize("arm", list(ARMS))
def test_imported_arm_matches_pinocchios_urdf_parser(tmp_path: Path, arm: str) -> None:
    """Generated C of the imported model against Pinocchio's parsing of the same file: M0, C0,
    G0, f, df/dt, fk of every frame and the tool Jacobian at 1e-12."""
    rel, tip = ARMS[arm]
    urdf = _erd(rel)
    t0 = time.perf_counter()
    imported = import_urdf(urdf, tip=tip, name=arm)
    m = _write(tmp_path, imported)
    folder = api.generate(m, tmp_path / "gen")
    seconds = time.perf_counter() - t0
    lib = load(m, generated=folder, build_dir=tmp_path / "build")
    oracle = urdf_oracle(urdf, imported.joints, _names(imported, m))
    checks = check_kernels(m, lib, oracle, sample_states(m, 60, seed=1))
    failed = [f"{c.name}: {c.max_rel_err:.1e}" for c in checks if not c.passed]
    assert not failed, failed
    worst = max(c.max_rel_err for c in checks if c.tol == KERNEL_TOL)
    size = sum(p.stat().st_size for p in folder.iterdir() if p.is_file())
    flops = _flops(folder, m.name)
    FIGURES.append(f"import {arm}: {m.n} DOF, ctrl_dyn {flops} flops, {size / 1024:.0f} KiB of C, "
                   f"import+generate {seconds:.2f} s, worst kernel {worst:.1e}, tool "
                   f"{m.tool_frame}, locked {len(imported.locked)}")


def test_a_light_two_joint_arm_passes_at_verifys_state_count(tmp_path: Path) -> None:
    """TwoDofs (0.55 kg links, planar, no gravity torque): every Coriolis term carries sin q2,
    so with the elbow almost straight C0, dM0/dt and df/dt are far below the rounding of the
    terms they are sums of. Judged against the quantity's own scale (the floor in
    verify/checks.py) a correct kernel passes at every state verify draws; judged against each
    state's value it read up to 3e-13 of 1e-12 and the round-four report saw it fail."""
    urdf = _erd("asr_twodof_description/urdf/TwoDofs.urdf")
    imported = import_urdf(urdf)
    m = _write(tmp_path, imported)
    folder = api.generate(m, tmp_path / "gen")
    lib = load(m, generated=folder, build_dir=tmp_path / "build")
    oracle = urdf_oracle(urdf, imported.joints, _names(imported, m))
    checks = check_kernels(m, lib, oracle, sample_states(m, 10000))
    assert [c.name for c in checks if not c.passed] == []
    FIGURES.append("TwoDofs at 10,018 states: " + ", ".join(
        f"{c.name.split()[1]} {c.max_rel_err:.1e}" for c in checks if c.tol == KERNEL_TOL))


def _flops(folder: Path, robot: str) -> int:
    head = (folder / f"{robot}_ctrl_dyn.c").read_text().split("\n", 3)[2]
    return int(head.split("*")[1].split("flops")[0])


def test_import_is_deterministic_and_keeps_verbatim_origins(tmp_path: Path) -> None:
    urdf = _erd(ARMS["ur5"][0])
    first, second = import_urdf(urdf), import_urdf(urdf)
    assert first.text == second.text
    # UR writes pi/2 with 12 digits: kept as written (Pinocchio reads it so), not snapped.
    assert "rpy = [0.0, 1.57079632679, 0.0]" in first.text
    assert first.tool == "tool0" and "ee_link" in dict(first.frames)


@pytest.mark.parametrize("name", ["ets_marse", "puma560", "stanford"])
def test_urdf_round_trip_keeps_the_dynamics(tmp_path: Path, name: str) -> None:
    """`smcgen urdf` then `smcgen import`: the same M0, C0 qd, G0, f to 1e-12 (armature is not
    part of URDF; the comparison sets it on both sides to the model's)."""
    from smcgen.derive.dynamics import Dynamics

    original = model(name)
    path = tmp_path / f"{name}.urdf"
    path.write_text(to_urdf(original))
    # URDF has no gravity: the export follows ROS's convention (down the root link's -z, a world
    # link above base_link where the model's points elsewhere), which the import assumes.
    imported = import_urdf(path, name=f"{name}_rt")
    back = _write(tmp_path, imported)
    assert [j.kind for j in back.joints] == [j.kind for j in original.joints]
    f_orig, f_back = Dynamics(original).functions(), Dynamics(back).functions()
    arm = original.armature
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(original.q_min, original.q_max)
        qd = rng.uniform(-1, 1, original.n)
        M0, M1 = np.array(f_orig["M0"](q)), np.array(f_back["M0"](q)) + np.diag(arm)
        assert np.linalg.norm(M1 - M0) <= 1e-12 * np.linalg.norm(M0)
        for k in ("G0", "C0qd"):
            a = np.array(f_orig[k](*((q,) if k == "G0" else (q, qd)))).ravel()
            b = np.array(f_back[k](*((q,) if k == "G0" else (q, qd)))).ravel()
            assert np.linalg.norm(a - b) <= 1e-12 * max(np.linalg.norm(a), 1e-3), k


def test_prismatic_model_matches_pinocchio() -> None:
    """The Stanford arm's third joint slides: its kernels against Pinocchio's PZ joint."""
    m = model("stanford")
    assert [j.kind for j in m.joints].count("prismatic") == 1
    from smcgen.oracle.pinocchio_model import PinocchioDynamics

    pd = PinocchioDynamics(from_model(m))
    from smcgen.derive.dynamics import Dynamics

    fn = Dynamics(m).functions()
    for q, qd, _ in sample_states(m, 100, seed=2):
        M = np.array(fn["M0"](q))
        assert np.linalg.norm(M - pd.M(q)) <= 1e-12 * np.linalg.norm(M)
        f = np.array(fn["f"](q, qd)).ravel()
        assert np.linalg.norm(f - pd.f(q, qd)) <= 1e-12 * max(np.linalg.norm(f), 1e-3)


URDF_HEAD = '<robot name="bad"><link name="base"/>'
BODY = ('<inertial><origin xyz="0 0 0.1"/><mass value="{m}"/><inertia ixx="0.01" ixy="0" '
        'ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>')


def _joint(name: str, parent: str, child: str, kind: str = "revolute", axis: str = "0 0 1",
           extra: str = "") -> str:
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 0.1"/><axis xyz="{axis}"/>'
            f'<limit lower="-1" upper="1" effort="10" velocity="1"/>{extra}</joint>')


def _link(name: str, mass: str | None = "1") -> str:
    return f'<link name="{name}">{BODY.format(m=mass) if mass is not None else ""}</link>'


BAD_URDFS = {
    "branches": (_link("a") + _link("b") + _joint("j1", "base", "a") + _joint("j2", "base", "b"),
                 "link 'base'", "--tip"),
    "loop": (_link("a") + _joint("j1", "base", "a") + _joint("j2", "a", "base", "fixed"),
             "", "loop"),
    "two parents": (_link("a") + _link("b") + _joint("j1", "base", "a")
                    + _joint("j2", "a", "b") + _joint("j3", "base", "b", "fixed"),
                    "link 'b'", "two parent joints"),
    "floating base": (_link("a") + _joint("j1", "base", "a", "floating"), "joint 'j1'",
                      "fixed-base"),
    "planar": (_link("a") + _joint("j1", "base", "a", "planar"), "joint 'j1'", "fixed-base"),
    "mimic": (_link("a") + _link("b") + _joint("j1", "base", "a")
              + _joint("j2", "a", "b", extra='<mimic joint="j1" multiplier="1"/>'),
              "joint 'j2'", "mimic"),
    "missing inertia": (_link("a", None) + _joint("j1", "base", "a"), "link 'a'", "no mass"),
    "zero mass with children": (_link("a", "0") + _link("b") + _joint("j1", "base", "a")
                                + _joint("j2", "a", "b"), "link 'a'", "no mass"),
    "non-unit axis": (_link("a") + _joint("j1", "base", "a", axis="0 0 2"), "joint 'j1' <axis>",
                      "unit vector"),
    "nan mass": (_link("a", "nan") + _joint("j1", "base", "a"), "link 'a'", "finite"),
    "nan origin": (_link("a") + _joint("j1", "base", "a").replace('xyz="0 0 0.1"', 'xyz="nan 0 0"'),
                   "", ""),
    "no limit": (_link("a") + _joint("j1", "base", "a").replace(
        '<limit lower="-1" upper="1" effort="10" velocity="1"/>', ""), "joint 'j1' <limit>", ""),
    "no moving joint": (_link("a") + _joint("j1", "base", "a", "fixed"), "(tree)",
                        "no revolute"),
    "not xml": ("<robot", "(urdf)", "not a readable URDF"),
}


@pytest.mark.parametrize("case", list(BAD_URDFS))
def test_bad_urdf_is_one_line_and_exit_2(tmp_path: Path, case: str) -> None:
    body, where, reason = BAD_URDFS[case]
    path = tmp_path / "bad.urdf"
    path.write_text(body if case == "not xml" else URDF_HEAD + body + "</robot>")
    with pytest.raises(ModelError) as info:
        import_urdf(path)
    assert where in info.value.field and reason in str(info.value), info.value
    out = tmp_path / "out.toml"
    proc = subprocess.run([sys.executable, "-m", "smcgen.cli", "import", str(path), "-o",
                           str(out)], capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert not out.exists()


def test_import_cli_writes_a_model_and_refuses_to_overwrite(tmp_path: Path) -> None:
    urdf = _erd(ARMS["panda"][0])
    out = tmp_path / "panda.toml"
    cmd = [sys.executable, "-m", "smcgen.cli", "import", str(urdf), "--tip", "panda_hand",
           "-o", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "locked at 0: panda_finger_joint1, panda_finger_joint2" in proc.stdout
    m = load_model(out)
    assert m.n == 7 and m.controller is None and m.tool_frame == "panda_hand"
    before = out.read_bytes()
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 2 and "--force" in again.stderr
    assert out.read_bytes() == before
    assert subprocess.run([*cmd, "--force"], capture_output=True).returncode == 0


def test_dynamics_only_model_generates_kernels_without_a_controller(tmp_path: Path) -> None:
    urdf = _erd(ARMS["ur5"][0])
    m = _write(tmp_path, import_urdf(urdf))
    from smcgen.codegen.generate import generate

    files = generate(m).files
    assert "ur5_controller.c" not in files
    layout = json.loads(files["ur5_layout.json"])  # the kernels and the model's hash, no structs
    assert "structs" not in layout and "M0" in layout["kernels"] and layout["model_sha256"] == m.sha256
    assert "ur5_step" not in files["ur5.h"] and "ur5_M0" in files["ur5.h"]
    assert "UR5_HAS_CONTROLLER OFF" in files["CMakeLists.txt"]
    from smcgen.derive.errors import ModelError

    with pytest.raises(ModelError, match="the model has no \\[controller\\] section"):
        generate(m, kernels="controller")  # named so, not as an empty kernel list
    for command in ("simulate", "faults"):
        proc = subprocess.run([sys.executable, "-m", "smcgen.cli", command,
                               str(tmp_path / "ur5.toml")], capture_output=True, text=True)
        assert proc.returncode == 2 and "[controller]" in proc.stderr, proc.stderr


def test_dynamics_only_folder_builds_in_the_runtime(tmp_path: Path) -> None:
    """The runtime's CMake takes a folder without a controller: libraries, -Werror in double and
    float, C++ and clang compile checks; no controller tests."""
    m = _write(tmp_path, import_urdf(_erd(ARMS["ur5"][0])))
    folder = api.generate(m, tmp_path / "gen")
    out = tmp_path / "build"
    subprocess.run(["cmake", "-S", str(ROOT / "runtime_c"), "-B", str(out), f"-DROBOT={m.name}",
                    f"-DGENERATED_DIR={folder}", "-DCMAKE_BUILD_TYPE=Release"], check=True,
                   capture_output=True)
    proc = subprocess.run(["cmake", "--build", str(out), "-j2"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    proc = subprocess.run(["ctest", "--output-on-failure"], cwd=out, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-4000:]
    assert " compiles_as_cxx " in proc.stdout and " api " not in proc.stdout


def test_prismatic_revolute_chain_matches_lagrange(tmp_path: Path) -> None:
    """An independent derivation: a slider carrying a pendulum (cart-pole turned upright),
    Euler-Lagrange in sympy, against the CasADi M0, C0 qd and G0."""
    import sympy as sp
    from smcgen.derive.dynamics import Dynamics

    text = (ROOT / "tests" / "data" / "slider_pendulum.toml").read_text()
    path = tmp_path / "slider.toml"
    path.write_text(text)
    m = load_model(path)
    fn = Dynamics(m).functions()
    x, th, xd, thd = sp.symbols("x th xd thd")
    m1, m2, c2, I2, g = 2.0, 0.5, 0.3, 0.02, 9.81  # the file's values
    # Slider along base x; pendulum about base y at the slider, COM at c2 along its -z.
    pc = sp.Matrix([x - c2 * sp.sin(th), 0, -c2 * sp.cos(th)])  # R_y(th) (0, 0, -c2)
    vc = pc.jacobian([x, th]) * sp.Matrix([xd, thd])
    T = m1 * xd**2 / 2 + m2 * (vc.T * vc)[0] / 2 + I2 * thd**2 / 2
    V = m2 * g * pc[2]
    L = T - V
    qs, qds = [x, th], [xd, thd]
    M = sp.Matrix(2, 2, lambda i, j: sp.diff(L, qds[i], qds[j]))
    G = sp.Matrix([sp.diff(V, q) for q in qs])
    h = sp.Matrix([sum(sp.diff(sp.diff(L, qds[i]), qs[k]) * qds[k] for k in range(2))
                   - sp.diff(T, qs[i]) for i in range(2)])
    rng = np.random.default_rng(4)
    for _ in range(20):
        q, qd = rng.uniform(-1, 1, 2), rng.uniform(-2, 2, 2)
        subs = {x: q[0], th: q[1], xd: qd[0], thd: qd[1]}
        assert np.allclose(np.array(fn["M0"](q)), np.array(M.subs(subs), dtype=float),
                           rtol=1e-12, atol=1e-13)
        assert np.allclose(np.array(fn["G0"](q)).ravel(), np.array(G.subs(subs), dtype=float)
                           .ravel(), rtol=1e-12, atol=1e-13)
        assert np.allclose(np.array(fn["C0qd"](q, qd)).ravel(),
                           np.array(h.subs(subs), dtype=float).ravel(), rtol=1e-12, atol=1e-13)
