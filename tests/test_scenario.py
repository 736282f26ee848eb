"""Scenario files: the world, exercise, cases and faults of a robot are data beside its model.
Mirrors simulate/scenario.py; the world built from them is checked in test_plants.py."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from smcgen.derive.errors import ModelError
from smcgen.derive.model import load_model
from smcgen.simulate.scenario import generic_scenario, load_scenario
from smcgen.simulate.world import build_world

from .support import ROOT, model

ETS_SCENARIO = ROOT / "models" / "scenarios" / "ets_marse.toml"


def test_ets_marse_world_is_the_papers_setup() -> None:
    """The numbers the world had in code before it moved to data, read back from the file."""
    sc = load_scenario(model("ets_marse"))
    assert sc.path.endswith("scenarios/ets_marse.toml")
    np.testing.assert_array_equal(sc.world.gear_ratio, [120, 120, 100, 100, 100, 100, 100])
    np.testing.assert_array_equal(sc.world.dis_phase[0], np.linspace(0.3, 2.9, 7))
    np.testing.assert_array_equal(sc.world.dis_phase[1], np.linspace(0.3, 2.9, 7)[::-1] * 1.7)
    assert [(c.number, c.wearer_mass, c.wearer_height) for c in sc.cases] == [
        (1, 75.0, 1.77), (2, 88.0, 1.85)]
    assert sc.exercise.joints == (3, 2)  # elbow flexion, shoulder rotation
    np.testing.assert_array_equal(sc.exercise.start, np.array([20, 40, -30, 30, 0, 0, 0])
                                  * (np.pi / 180))
    assert {f.name for f in sc.faults.cases} == {
        "sample lost (NaN)", "dropout burst", "stuck sensor", "sampling jitter",
        "long saturation", "spastic jerk"}
    assert sc.reference[(1, "nsotsmc")] == (1.3695, 2.1125)


def test_wearer_is_attached_where_the_file_says() -> None:
    """Case 2's heavier wearer adds exactly the de Leva segment masses to links 3, 5 and 7."""
    m = model("ets_marse")
    sc = load_scenario(m)
    w1, w2 = (build_world(m, sc.world, sc.case(k)) for k in (1, 2))
    added = w2.theta[:, 0] - w1.theta[:, 0]
    fractions = {2: 0.0271, 4: 0.0162, 6: 0.0061}  # de Leva mass fractions
    for i in range(m.n):
        assert added[i] == pytest.approx(fractions.get(i, 0.0) * (88.0 - 75.0), abs=1e-12)


def test_exercise_table_is_the_reference_bit_for_bit() -> None:
    ex = load_scenario(model("ets_marse")).exercise
    td = 5e-4
    table = ex.table(td, round(ex.duration / td))
    for k in range(table.shape[0]):
        assert np.array_equal(table[k], np.array(ex.reference(k * td))), k


def test_puma_has_a_scenario_of_its_own() -> None:
    sc = load_scenario(model("puma560"))
    np.testing.assert_allclose(sc.world.gear_ratio, [62.6111, 107.815, 53.7063, 76.0364,
                                                     71.923, 76.686])
    assert not sc.world.wearer and sc.world.payloads and sc.faults is None


def test_robot_without_a_file_gets_the_generic_scenario() -> None:
    m = model("stanford")
    sc = load_scenario(m)
    assert sc.path == "" and sc.exercise.joints
    assert all(not m.joints[j].motion.linear for j in sc.exercise.joints)
    np.testing.assert_array_equal(sc.exercise.start, generic_scenario(m).exercise.start)
    assert [c.number for c in sc.cases] == [1, 2]


BAD = [  # (edit of the ETS-MARSE scenario text, field named, words in the reason)
    ('robot = "ets_marse"', 'robot = "puma560"', "robot", "for 'puma560'"),
    ('joint = "elbow_flexion", amplitude = 60', 'joint = "elbo", amplitude = 60',
     "exercise.moves[0].joint", "not a joint"),
    ('amplitude = 60, label = "elbow', 'amplitude = 160, label = "elbow', "exercise.moves",
     "position limits"),
    ('link = "upper_arm_link"', 'link = "upper_arm"', "world.wearer[0].link", "not a link"),
    ('axis = "x"', 'axis = "w"', "world.wearer[2].axis", "not one of"),
    ("gear_ratio = [120, 120, 100, 100, 100, 100, 100]", "gear_ratio = [120, 120]",
     "world.gear_ratio", "array of 7"),
    ("mass_error = [0.25,", "mass_error = [-1.5,", "world.mass_error", "no body"),
    ("substeps = 10", "substeps = 0", "world.substeps", "integer in"),
    ("substeps = 10", "substep = 10", "world.substep", "unknown field"),
    ('kind = "stuck"', 'kind = "freeze"', "faults.cases[2].kind", "not one of"),
    ('expect_status = "SATURATED"', 'expect_status = "SAT"', "faults.cases[4].expect_status",
     "not one of"),
    ('wearer = { mass = 88.0, height = 1.85 }', "payload_scale = 1", "cases",
     "every case needs wearer"),
    ("coulomb_smoothing = 0.01", 'coulomb_smoothing = "__import__(1)"',
     "world.coulomb_smoothing", ""),
    ("format = 1", "format = 2", "format", "unsupported format"),
    ("substeps = 10", "substeps = 10\narmature_added = [-5, 0, 0, 0, 0, 0, 0]",
     "world.armature_added", "plus this must be >= 0"),
    ("substeps = 10", "substeps = 10\ncoulomb_added = [0, 0]", "world.coulomb_added",
     "array of 7"),
]


def test_what_the_true_robot_has_beyond_the_model_is_added(tmp_path: Path) -> None:
    """armature_added, viscous_added, coulomb_added: the world an imported URDF's zero armature
    and friction cannot describe by relative errors."""
    m = model("ets_marse")
    text = ETS_SCENARIO.read_text().replace(
        "substeps = 10", "substeps = 10\narmature_added = [1, 0, 0, 0, 0, 0, 0.5]\n"
        "viscous_added = [0.1, 0, 0, 0, 0, 0, 0]\ncoulomb_added = [0, 0, 0, 0, 0, 0, 2]", 1)
    path = tmp_path / "added.toml"
    path.write_text(text)
    plain, added = load_scenario(m), load_scenario(m, path)
    case = plain.cases[0]
    w0, w1 = build_world(m, plain.world, case), build_world(m, added.world, case)
    np.testing.assert_allclose(w1.theta[:, 10] - w0.theta[:, 10], [1, 0, 0, 0, 0, 0, 0.5])
    np.testing.assert_allclose(w1.viscous - w0.viscous, [0.1, 0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(w1.coulomb - w0.coulomb, [0, 0, 0, 0, 0, 0, 2])


@pytest.mark.parametrize(("old", "new", "where", "why"), BAD, ids=[b[2] for b in BAD])
def test_bad_scenario_names_file_and_field(tmp_path: Path, old: str, new: str, where: str,
                                           why: str) -> None:
    text = ETS_SCENARIO.read_text()
    assert old in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(ModelError) as exc:
        load_scenario(model("ets_marse"), bad)
    assert exc.value.file == str(bad) and exc.value.field == where
    assert why in exc.value.reason


def test_cli_bad_scenario_is_one_line_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "s.toml"
    bad.write_text(ETS_SCENARIO.read_text().replace("stroke = 3.0", "stroke = -3.0"))
    for cmd in (["simulate", "ets_marse", "--scenario", str(bad), "--duration", "0.01"],
                ["faults", "ets_marse", "--scenario", str(bad)]):
        p = subprocess.run([sys.executable, "-m", "smcgen", *cmd], capture_output=True,
                           text=True)
        assert p.returncode == 2, p.stderr
        assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1
        assert str(bad) in p.stderr and "exercise.stroke" in p.stderr


def test_scenario_file_is_not_a_model(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="a scenario file, not a model file"):
        load_model(ETS_SCENARIO)


def test_faults_need_a_fault_list() -> None:
    from smcgen.simulate.faults import run_faults

    with pytest.raises(ModelError, match=re.escape("no fault list for 'puma560'")):
        run_faults(model("puma560"))
