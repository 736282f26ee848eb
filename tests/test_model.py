"""Model files: the default parses as documented; every defect is one clear line, exit code 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from smcgen.derive.errors import ModelError
from smcgen.derive.model import load_model

from .support import ROOT, model

BASE = (ROOT / "models" / "ets_marse.toml").read_text()


def test_ets_marse_is_table_1() -> None:
    m = model("ets_marse")
    assert m.n == 7 and m.convention == "modified"
    alphas = [float(j.alpha) for j in m.joints]
    assert np.allclose(alphas, np.array([0, -1, 1, -1, 1, -1, -1]) * np.pi / 2)
    assert [float(j.d) for j in m.joints] == [0.0, 0.0, 0.28, 0.0, 0.27, 0.0, 0.0]
    assert float(m.joints[5].theta_offset) == pytest.approx(-np.pi / 2)
    assert list(m.gravity) == [0.0, 0.0, 9.81]
    c = m.controller
    g = c.gains
    assert (g["phi"][0], g["lambda"][0], g["k"][0], g["beta"][0], c.sample_time) == (
        15.7, 42.2, 15, 1.5, 5e-4)


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


def _replace(old: str, new: str, count: int = 1) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, count)


CASES = {
    "truncated": (BASE[: len(BASE) // 3] + "[[joints", "(syntax)", "invalid TOML"),
    "missing field": (_replace('velocity_limit = 2.0\n', ''), "joints[0].velocity_limit",
                      "missing"),
    "unknown field (typo)": (_replace("mass = 1.2", "mas = 1.2"), "links[0].mas", "unknown field"),
    "wrong type": (_replace('dh_convention = "modified"', "dh_convention = 3"),
                   "robot.dh_convention", "expected a string"),
    "unknown convention": (_replace('"modified"', '"craig"'), "robot.dh_convention", "not one of"),
    "nan": (_replace("mass = 1.2", "mass = nan"), "links[0].mass", "non-finite"),
    "infinity": (_replace("torque_limit = 40.0", "torque_limit = inf"), "joints[0].torque_limit",
                 "non-finite"),
    "huge number": (_replace("mass = 1.2", "mass = 1e300"), "links[0].mass", "exceeds"),
    "negative mass": (_replace("mass = 1.2", "mass = -1.2"), "links[0].mass", "positive"),
    "zero mass": (_replace("mass = 1.2", "mass = 0"), "links[0].mass", "positive"),
    "asymmetric inertia": (_replace("[[0.01, 0, 0], [0, 0.01, 0]", "[[0.01, 0.002, 0], [0, 0.01, 0]"),
                           "links[0].inertia", "not symmetric"),
    "inertia not positive definite": (
        _replace("[[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]]", "[[0.01, 0, 0], [0, -0.01, 0], [0, 0, 0.01]]"),
        "links[0].inertia", "positive definite"),
    "triangle inequality": (
        _replace("[[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]]", "[[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.03]]"),
        "links[0].inertia", "triangle inequality"),
    "unknown constant": (_replace('d = "d_e"', 'd = "d_elbow"'), "joints[2].d", "unknown name 'd_elbow'"),
    "call in expression": (_replace('d = "d_e"', "d = \"__import__('os').getcwd()\""),
                           "joints[2].d", "not allowed"),
    "attribute in expression": (_replace('d = "d_e"', 'd = "d_e.real"'), "joints[2].d", "Attribute"),
    "dunder name": (_replace('d = "d_e"', 'd = "__builtins__"'), "joints[2].d", "unknown name"),
    "look-alike unicode": (_replace('d = "d_e"', 'd = "d\u0435"'), "joints[2].d", "non-ASCII"),
    "limits min > max": (_replace('position_limits = ["0", "140*pi/180"]',
                                  'position_limits = ["140*pi/180", "0"]'),
                         "joints[0].position_limits", "below max"),
    "joint/link count mismatch": (BASE[: BASE.rindex("[[links]]")] + BASE[BASE.index("[controller]"):],
                                  "links", "6 links for 7 joints"),
    "beta out of range": (_replace("beta = 1.5", "beta = 2.5"), "controller.beta", "between 1 and 2"),
    "missing source": (_replace('source = { mass = "estimate (reference file: 1.2 kg near the shoulder)", ',
                                'source = { '), "links[0].source.mass", "missing"),
    "duplicate name": (_replace('name = "shoulder_flexion"', 'name = "shoulder_abduction"'),
                       "joints[1].name", "duplicate"),
    "bad robot name": (_replace('name = "ets_marse"', 'name = "ETS MARSE"'), "robot.name", "identifier"),
    "future format": (_replace("format = 1", "format = 2"), "format", "unsupported"),
    "prismatic with a torque limit": (_replace('type = "revolute"', 'type = "prismatic"'),
                                      "joints[0].torque_limit", "'force_limit'"),
    "revolute with a force limit": (_replace("torque_limit = 40.0", "force_limit = 40.0"),
                                    "joints[0].force_limit", "'torque_limit'"),
    "continuous with limits": (_replace('type = "revolute"', 'type = "continuous"'),
                               "joints[0].position_limits", "no position limits"),
    "DH field beside an origin": (_replace("alpha = 0", "origin = { xyz = [0, 0, 0.1] }\nalpha = 0"),
                                  "joints[0].alpha", "one or the other"),
    "origin without dh_convention needed": (
        _replace('dh_convention = "modified"\n', ''), "robot.dh_convention", "joints[0] is a DH row"),
    "non-unit axis": (_replace("alpha = 0\na = 0\nd = \"d_s\"\ntheta_offset = 0",
                               "origin = { xyz = [0, 0, 0.1] }\naxis = [0, 0, 2]"),
                      "joints[0].axis", "unit vector"),
    "cutoff above Nyquist": (_replace("lowpass_cutoff_hz = 20.0", "lowpass_cutoff_hz = 5000"),
                             "controller.lowpass_cutoff_hz", "Nyquist"),
    # the controller's range (float's 1/td^2 overflows below 5.4e-20 s; run time td = 1e-40
    # was accepted by set_gains and then refused every step)
    "a sample time below the controller's range": (_replace("sample_time = 500e-6",
                                                            "sample_time = 1e-7"),
                                                  "controller.sample_time", "be >= 1e-06"),
    "a huge filter damping": (_replace("lowpass_damping = 0.7071", "lowpass_damping = 200"),
                              "controller.lowpass_damping", "<= 100"),
    # accepted in double, but 2 in single precision: the float firmware would refuse its own
    # defaults at init, so the reader refuses what any build would
    "a gain on an open bound in float": (_replace("beta = 1.5", "beta = 1.99999999"),
                                         "controller.beta", "single precision it is 2"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_model_names_file_field_and_reason(tmp_path: Path, case: str) -> None:
    text, field, reason = CASES[case]
    path = _write(tmp_path, text)
    with pytest.raises(ModelError) as info:
        load_model(path)
    err = info.value
    assert err.file == str(path)
    assert field in err.field, err
    assert reason in err.reason, err


def test_missing_file() -> None:
    with pytest.raises(ModelError, match="No such file"):
        load_model("/nonexistent/robot.toml")


@pytest.mark.parametrize("command", ["generate", "urdf", "verify", "simulate"])
def test_cli_bad_model_exit_2_one_line_nothing_written(tmp_path: Path, command: str) -> None:
    path = _write(tmp_path, CASES["asymmetric inertia"][0])
    out = tmp_path / "out"
    extra = {"generate": ["--out", str(out)], "urdf": ["-o", str(out)],
             "verify": ["--json", str(out)], "simulate": ["--json", str(out)]}[command]
    proc = subprocess.run([sys.executable, "-m", "smcgen.cli", command, str(path), *extra],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0] == f"smcgen: error: {path}: links[0].inertia: not symmetric"
    assert not out.exists()


# Corke's Robotics Toolbox, mdl_puma560 (Armstrong, Khatib, Burdick 1986): motor-side Coulomb
# friction Tc = [Tc+, Tc-] and gear ratios G. The model file's joint-side Coulomb friction is
# |G| (Tc+ - Tc-) / 2.
PUMA_TC = [(0.395, -0.435), (0.126, -0.071), (0.132, -0.105), (11.2e-3, -16.9e-3),
           (9.26e-3, -14.5e-3), (3.96e-3, -10.5e-3)]
PUMA_G = [-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686]


def test_puma560_coulomb_friction_is_the_published_table() -> None:
    m = load_model(ROOT / "models" / "puma560.toml")
    for joint, (tp, tn), g in zip(m.joints, PUMA_TC, PUMA_G, strict=True):
        assert joint.coulomb == pytest.approx(abs(g) * (tp - tn) / 2, rel=1e-15), joint.name


def test_twists_within_rounding_of_a_right_angle_are_exact(tmp_path: Path) -> None:
    """A twist as a URDF or CAD file writes it (1.5707963267948966) is pi/2: the same kernels,
    byte for byte, as the hand-written "pi/2", and the summary says it was snapped."""
    from smcgen.codegen.generate import generate

    floats = BASE.replace('alpha = "-pi/2"', "alpha = -1.5707963267948966").replace(
        'alpha = "pi/2"', "alpha = 1.5707963000000000")  # 2.7e-8 off: not snapped
    path = tmp_path / "ets_marse.toml"
    path.write_text(floats)
    m = load_model(path)
    assert m.snapped and all(s.endswith(".alpha") for s in m.snapped)
    assert len(m.snapped) == BASE.count('alpha = "-pi/2"')
    near = load_model(_write(tmp_path, BASE.replace('alpha = "-pi/2"',
                                                    "alpha = -1.5707963267948966")))
    exact, snapped = generate(model("ets_marse")).files, generate(near).files
    for name in exact:
        if name.endswith(".c") and "controller" not in name:  # the banner names the file
            assert exact[name].split("\n", 1)[1] == snapped[name].split("\n", 1)[1], name
    proc = subprocess.run([sys.executable, "-m", "smcgen.cli", "generate", str(path), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, check=True)
    assert f"{len(m.snapped)} angle(s) within 1e-14 rad" in proc.stdout


def test_snap_tolerance_is_the_model_files_choice(tmp_path: Path) -> None:
    """12 digits of pi/2 (UR's and Kinova's URDFs) are 5e-12 off: kept as written by default
    (Pinocchio reads them so), taken as pi/2 when the file says it means that."""
    twelve = BASE.replace('alpha = "-pi/2"', "alpha = -1.57079632679")
    assert not load_model(_write(tmp_path, twelve)).snapped
    meant = twelve.replace('gravity = ', 'snap_tolerance = 1e-11\ngravity = ', 1)
    m = load_model(_write(tmp_path, meant))
    assert len(m.snapped) == BASE.count('alpha = "-pi/2"')
    too_wide = twelve.replace('gravity = ', 'snap_tolerance = 0.01\ngravity = ', 1)
    with pytest.raises(ModelError, match="snap_tolerance"):
        load_model(_write(tmp_path, too_wide))
