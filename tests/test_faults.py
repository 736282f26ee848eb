"""Fault injection: the controller never outputs a non-finite torque or one beyond the limits,
reports what it can see, and recovers tracking (criteria in simulate/faults.py)."""

from __future__ import annotations

import pytest
from smcgen.simulate.faults import Outcome, run_faults

from .support import model

pytestmark = pytest.mark.slow  # make test-quick leaves this module out


# "long saturation" (the wearer holds the elbow for 1 s): on rho = 0 the sliding manifold is
# slow for a large error (dS/dt = -(|S|/phi)^(1/beta), about 2 deg/s from 30 deg), which kept
# this case failing until the approach re-anchored the reference at the arm after every
# saturated sample (docs/design.md, "Start and recovery"): nothing winds up in S.


@pytest.fixture(scope="module")
def outcomes() -> dict[str, Outcome]:
    return {o.scenario.name: o for o in run_faults(model("ets_marse"))}


def test_every_scenario_ran(outcomes: dict[str, Outcome]) -> None:
    assert set(outcomes) == {"sample lost (NaN)", "dropout burst", "stuck sensor",
                             "sampling jitter", "long saturation", "spastic jerk"}


@pytest.mark.parametrize("name", ["sample lost (NaN)", "dropout burst", "stuck sensor",
                                  "sampling jitter", "long saturation", "spastic jerk"])
def test_invariants_hold(outcomes: dict[str, Outcome], name: str) -> None:
    failures = [f for f in outcomes[name].failures if not f.startswith("no recovery")]
    assert not failures


@pytest.mark.parametrize("name", [
    "sample lost (NaN)", "dropout burst", "stuck sensor", "sampling jitter", "spastic jerk",
    "long saturation"])
def test_tracking_recovers(outcomes: dict[str, Outcome], name: str) -> None:
    assert outcomes[name].passed, outcomes[name].failures


def test_refused_samples_are_reported(outcomes: dict[str, Outcome]) -> None:
    assert outcomes["sample lost (NaN)"].figures["statuses_during_fault"][-1] == 1
    assert outcomes["dropout burst"].figures["statuses_during_fault"][-1] == 20
    assert outcomes["long saturation"].figures["statuses_during_fault"].get(1, 0) > 0
