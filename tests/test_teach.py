"""The teach scenario: what the therapist's hand feels moving the arm through the exercise with
the teach law, a passive robot and a stiff position hold (simulate/teach.py)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from smcgen.derive.errors import ModelError
from smcgen.simulate.scenario import load_scenario
from smcgen.simulate.teach import _Hand, run_teach

from .support import ROOT, model, with_laws


@pytest.mark.slow
def test_the_teach_law_is_what_the_hand_feels_least() -> None:
    m = model("ets_marse")
    by = {o.mode: o for o in run_teach(m, duration=2.5)}  # the rest and most of the first stroke
    assert all(o.refused == 0 for o in by.values())
    # gravity compensated: less force than carrying a passive robot, far less than a robot
    # that holds its posture; and the cuff follows the hand more closely
    assert by["teach"].rms_force_n < 0.8 * by["passive"].rms_force_n
    assert by["passive"].rms_force_n < by["hold"].rms_force_n
    assert by["teach"].rms_lag_mm < by["passive"].rms_lag_mm < by["hold"].rms_lag_mm


def test_the_hand_pulls_the_cuff_towards_where_it_is() -> None:
    """The sign the plant needs: J^T F does work towards the hand (a spring, not a push)."""
    m = model("ets_marse")
    sc = load_scenario(m)
    hand = _Hand(m, sc.teach, sc.exercise)
    q_d = sc.exercise.reference(2.0)[0]
    q = q_d + 0.05
    f, tau = hand.force(2.0, q, np.zeros(m.n))
    p_d, _ = hand.target(2.0)
    p = hand.kin.fk(q, sc.teach.frame)[:3, 3]
    assert np.allclose(f, sc.teach.stiffness * (p_d - p) + sc.teach.damping * (
        hand.target(2.0)[1]))
    assert float(tau @ (q_d - q)) > 0  # the joint torque moves the arm towards the hand


def test_the_teach_scenario_names_what_it_lacks(tmp_path) -> None:
    m = with_laws("ets_marse", ("nsotsmc", "sosmc"), tmp_path)
    with pytest.raises(ModelError, match="needs computed_torque, teach"):
        run_teach(m, load_scenario(model("ets_marse")), duration=0.1)
    p = subprocess.run([sys.executable, "-m", "smcgen", "teach", "puma560"],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 2 and "no [teach] section" in p.stderr and "Traceback" not in p.stderr
