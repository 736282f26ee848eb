"""Identification of every example-robot-data arm against a hidden truth (tests/hidden_world.py):
excite, record on the true robot, identify, regenerate, and judge the result by what the truth
says, not by the data it was fitted to.

Per arm, with the loop's short settings (3 harmonics, 4 periods of 5 s, 3 s of the exercise):
- the torque the identified model predicts on held-out motion (the exercise, on the recorded
  world) is within 10 % of the truth's of what the prior's error is (noise-free: both against the
  true model's torque);
- the identified file loads (the model reader checks every body's physical consistency);
- the controller regenerated from it tracks that world at least as well as the prior's, with
  both laws, in both cases, and N-SSOTSMC tracks the world at all (within a tenth
  of the exercise's smallest move: a joint friction holds still is not "lost", its error being
  the motion, not more).
Arms whose own numbers forbid an excitation are refused with one line naming the field; the arms
that fall short are listed in SHORT with what was measured."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from smcgen.derive.errors import ModelError
from smcgen.derive.model import load_model
from smcgen.identify.study import run_study
from smcgen.importers.urdf import import_urdf
from smcgen.simulate.scenario import load_scenario

from .hidden_world import write_hidden_world
from .support import FIGURES, controller_toml
from .test_import import ARMS, _erd

pytestmark = pytest.mark.slow  # about 30 s an arm

# Refused by the arm's own numbers, not by identification: the field the one line names.
REFUSED = {
    # <dynamics friction="1"> on a gripper whose <limit effort="1">: it cannot move
    "talos_left_arm": "joints.gripper_left_joint.friction",
}
# Where the goals are not met yet, as measured (on main at this test's commit); run with
# --all-arms (2 minutes more), strictly, so an arm that starts meeting them fails here until it
# is moved out of this list.
SHORT = {
    "finger_edu": "held-out torque error 2 % of the prior's, but Table 2's gains do not track "
                  "this world with either model (N-SSOTSMC 12.6 deg RMS of a 30 deg move, "
                  "SOSMC 14.7): its URDF's placeholder 1000 N m effort limit makes the world's "
                  "Coulomb friction (2 % of it) 20 N m on a finger whose gravity load is under "
                  "0.1 N m, and the distal flexion joint never leaves -15 deg: tuning, not "
                  "identification",
}
TRACKS = 0.1  # of the smallest move of the exercise: N-SSOTSMC's RMS error at most


def _arm(name: str, root: Path):
    rel, tip = ARMS[name]
    path = root / f"{name}.toml"
    imported = import_urdf(_erd(rel), tip=tip) if tip else import_urdf(_erd(rel))
    path.write_text(imported.text + "\n" + controller_toml(estimator="lowpass"))
    m = load_model(path)
    write_hidden_world(m, root)
    return m


@pytest.mark.parametrize("name", sorted(ARMS))
def test_identification_of_every_arm_meets_its_hidden_truth(name: str, tmp_path: Path,
                                                             request: pytest.FixtureRequest
                                                             ) -> None:
    if name in SHORT:
        if not request.config.getoption("--all-arms"):
            pytest.skip(f"known to fall short ({SHORT[name]}); run with --all-arms")
        request.node.add_marker(pytest.mark.xfail(reason=SHORT[name], strict=True,
                                                  raises=(AssertionError, ModelError)))
    m = _arm(name, tmp_path)
    if name in REFUSED:
        with pytest.raises(ModelError) as info:
            run_study(m, tmp_path / "study", harmonics=3, period=5.0, periods=4,
                      iterations=12, duration=3.0)
        assert info.value.field == REFUSED[name], str(info.value)
        FIGURES.append(f"identify {name}: refused, {info.value}")
        return
    s = run_study(m, tmp_path / "study", harmonics=3, period=5.0, periods=4, iterations=12,
                  duration=3.0)
    recorded = s.prediction[0]["model_error"]
    other = s.prediction[1]["model_error"]
    t3 = {(t["case"], t["controller"]): t for t in s.table3}
    err = {k: t["rms_error_deg"] for k, t in t3.items()}
    FIGURES.append(
        f"identify {name}: excitation condition {s.conditions[1]:.3g}, {len(s.ident.estimate.held)}"
        f" directions held; held-out torque vs the truth {recorded['prior']:.4g} -> "
        f"{recorded['identified']:.4g} N m ({recorded['identified'] / recorded['prior']:.1%}; "
        f"unseen payload {other['prior']:.4g} -> {other['identified']:.4g}); SOSMC "
        f"{err[(1, 'sosmc')]['prior']:.3f} -> {err[(1, 'sosmc')]['identified']:.3f} deg, "
        f"N-SSOTSMC {err[(1, 'nsotsmc')]['prior']:.3f} -> {err[(1, 'nsotsmc')]['identified']:.3f}"
        f" (case 2: SOSMC {err[(2, 'sosmc')]['prior']:.3f} -> {err[(2, 'sosmc')]['identified']:.3f},"
        f" N-SSOTSMC {err[(2, 'nsotsmc')]['prior']:.3f} -> "
        f"{err[(2, 'nsotsmc')]['identified']:.3f})")
    load_model(s.identified.path)
    assert recorded["identified"] <= 0.1 * recorded["prior"], recorded
    assert not any(t["lost"]["identified"] for t in s.table3), s.table3
    # The comparison means something only where the paper's law tracks this world at all: a
    # joint that friction holds still is not "lost" (its error is the motion, not more), so
    # N-SSOTSMC, which needs no model, must stay within a tenth of the smallest move.
    smallest = float(np.degrees(np.abs(load_scenario(m).exercise.amplitude).min()))
    for case in (1, 2):
        assert err[(case, "nsotsmc")]["prior"] <= TRACKS * smallest, (err, smallest)
    for case in (1, 2):
        assert err[(case, "sosmc")]["identified"] <= err[(case, "sosmc")]["prior"], err
        assert err[(case, "nsotsmc")]["identified"] <= err[(case, "nsotsmc")]["prior"], err
    assert np.isfinite(s.ident.estimate.condition)
