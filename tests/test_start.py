"""A start the reference is away from (issue: the safe start): on ETS-MARSE, the PUMA 560 and an
imported UR5, N-SSOTSMC and SOSMC, double and float, with the reference 0.2 rad and 0.6 rad/s
off an arm at rest. The arm never travels away from the reference; the error never grows
when the reference moves toward the arm, and when it moves away only by what the approach
itself takes to bring the arm from rest to the reference's speed (computed, not measured);
N-SSOTSMC has settled within a degree after 0.5 s where the drives allow it.

Before the approach (main bf3e4c0) the same cases moved the arm away: ETS-MARSE's error grew
to 4.4 times its initial size, the UR5's to tens of degrees."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest
from smcgen.contract import ERR_TIMEOUT
from smcgen.derive.model import load_model
from smcgen.derive.robot import RobotModel
from smcgen.simulate import start_offset as so
from smcgen.simulate.world import World, scenario_world

from smcgen import api

from .support import FIGURES, controller_toml, model

pytestmark = pytest.mark.slow  # 14 closed loops of 1.5 s

DEG = np.pi / 180


@cache
def _ur5(folder: str) -> tuple[RobotModel, Path]:
    """The UR5 of example-robot-data, imported, with Table 2's gains and the low-pass estimator
    (backward differences of its encoders put ~100 rad/s^2 of noise into U: unusable)."""
    import cmeel
    from smcgen.importers.urdf import import_urdf

    urdf = (Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix" / "share"
            / "example-robot-data" / "robots" / "ur_description" / "urdf" / "ur5_robot.urdf")
    root = Path(folder)
    path = root / "ur5.toml"
    path.write_text(import_urdf(urdf).text + "\n" + controller_toml(estimator="lowpass"))
    m = load_model(path)
    return m, api.generate(m, root / "gen")


def _arm(name: str, tmp: Path) -> tuple[RobotModel, World, np.ndarray, Path | None]:
    """The model, the world it runs in, the arm's posture at init, its generated folder."""
    if name == "ur5":  # no scenario file: its own model as the plant, q = 0.3 rad everywhere
        m, gen = _ur5(str(tmp))
        return m, so.nominal_world(m), np.full(m.n, 0.3), gen
    m = model(name)
    world, exercise = scenario_world(m)
    return m, world, exercise.start, None


@pytest.fixture(scope="module")
def tmp_ur5(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("ur5")


CASES = [(arm, law, away, "double") for arm in ("ets_marse", "puma560", "ur5")
         for law in ("nsotsmc", "sosmc") for away in (False, True)]
CASES += [("ets_marse", "nsotsmc", away, "float") for away in (False, True)]


@pytest.mark.parametrize(("arm", "law", "away", "precision"), CASES,
                         ids=[f"{a}-{law}-{'away' if w else 'toward'}-{p}"
                              for a, law, w, p in CASES])
def test_a_start_off_the_reference_has_no_excursion(arm: str, law: str, away: bool,
                                                    precision: str, tmp_ur5: Path) -> None:
    m, world, start, gen = _arm(arm, tmp_ur5)
    case = so.case(m, start, size=0.2, speed=0.6, away=away)
    run, f = so.run_start_offset(m, world, case, so.controller(m, law, precision, gen), law)
    ideal = np.abs(so.approach_error(m, case, run.t)).max(axis=0) / 0.2
    FIGURES.append(f"start offset {arm} {law} {precision} {'away' if away else 'toward'}: "
                   f"max |e|/|e0| {f['max_error_ratio']:.3f} (approach alone "
                   f"{ideal.max():.3f}), moved away {f['moved_away_deg']:.3f} deg, after 0.5 s "
                   f"{f['settled_error_deg']:.2f} deg, saturated {f['saturated_share']:.1%}")
    assert np.all(np.isfinite(run.tau)) and np.all(run.status >= 0)
    # SOSMC has no time-delay estimate: on a scenario's world (the wearer, mass and centre-of-
    # mass errors) it sags by its own tracking error, which the start only exposes (figures
    # printed, docs/design.md); on the UR5's own model as the plant it has nothing to sag under
    sags = law == "sosmc" and arm != "ur5"
    if not sags:
        assert f["moved_away_deg"] < so.MOVED_AWAY_LIMIT_DEG, f  # never away from the reference
    if not away:
        assert f["max_error_ratio"] <= 1.0 + 1e-3, f
    elif not sags:  # the approach's own growth; ETS-MARSE's shoulder drives saturate on top
        bound = ideal + (0.12 if arm == "ets_marse" else 0.02)
        assert np.all(np.asarray(f["max_error_ratio_by_joint"]) <= bound), (f, ideal)
    else:
        assert f["max_error_ratio"] < 1.25, f
    if sags:
        assert f["settled_error_deg"] < 8.0, f
    elif not away:
        assert f["settled_error_deg"] < 1.0, f
    else:  # what the approach alone leaves at 0.5 s (1.01 deg), and the saturating shoulder
        late = np.degrees(np.abs(so.approach_error(m, case, run.t[run.t >= so.SETTLE])).max())
        assert f["settled_error_deg"] < (3.5 if arm == "ets_marse" else late + 0.25), (f, late)


def test_the_approach_alone_is_what_the_docs_say() -> None:
    """A position offset alone decays monotonically and moves no joint faster than
    approach_speed; 1 % of it is left after 8.4 / approach_rate."""
    m = model("ets_marse")
    rate = m.controller.gains["approach_rate"]
    for size in (0.01, 0.2, 1.0):
        case = so.StartOffset(start=np.zeros(m.n), offset=np.full(m.n, size),
                              velocity=np.zeros(m.n), joints=tuple(range(m.n)),
                              labels=tuple(range(m.n)))
        t = np.arange(0, 3.0, 1e-3)
        e = np.abs(so.approach_error(m, case, t))[:, 0]
        assert np.all(np.diff(e) <= 1e-15)
        speed = np.abs(np.diff(e)).max() / 1e-3
        assert speed <= m.controller.gains["approach_speed"][0] * (1 + 1e-3)
        if 0.2706705664732254 * rate * size <= 1.0:  # not slowed by approach_speed
            assert e[np.searchsorted(t, 8.4 / rate)] == pytest.approx(0.01 * size, rel=0.02)


def test_drawn_starts_under_every_tracking_law_stay_bounded() -> None:
    """Drawn postures and directions on ETS-MARSE's scenario world, every law that tracks: no
    run strays (computed torque re-anchored at its own acceleration on every saturated sample
    fed a fall forward, 296 deg, before the re-anchor was kept to rate laws); N-SSOTSMC never
    travels away from the reference. SOSMC and computed torque, without the TDE, may sag a few
    degrees under the world's model error (figures printed)."""
    m = model("ets_marse")
    laws = tuple(x for x in m.controller.laws if x != "teach")
    rows = so.run_cases(m, laws, 2, seed=1)
    for r in rows:
        FIGURES.append(f"start offset drawn case {r['case']} {r['law']}: max |e|/|e0| "
                       f"{r['max_error_ratio']:.3f}, moved away {r['moved_away_deg']:.3f} deg, "
                       f"after 0.5 s {r['settled_error_deg']:.2f} deg")
        assert r["max_error_ratio"] < 1.3 and r["settled_error_deg"] < 6.0, r
        if r["law"] == "nsotsmc":
            assert r["moved_away_deg"] < so.MOVED_AWAY_LIMIT_DEG, r


def test_simulate_start_offset_as_deployed(tmp_path: Path) -> None:
    """`smcgen simulate --start-offset` from another folder, a real process: the table, the JSON
    and the exit status of the verdict."""
    import json
    import subprocess
    import sys

    from .support import ROOT

    out = tmp_path / "so.json"
    p = subprocess.run([sys.executable, "-m", "smcgen", "simulate", "ets_marse",
                        "--start-offset", "1", "--controller", "nsotsmc", "--json", str(out),
                        "--generated", str(ROOT / "generated" / "ets_marse")],
                       capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "moved away" in p.stdout and "pass" in p.stdout
    rows = json.loads(out.read_text())["start_offset"]
    assert [r["law"] for r in rows] == ["nsotsmc"] and len(rows[0]["offset"]) == 7


@pytest.mark.parametrize("same_sample", [True, False], ids=["reset-then-step", "reset-next-step"])
def test_the_recovery_from_a_fault_while_the_arm_falls_holds_it(same_sample: bool) -> None:
    """The documented recovery: 50 ms of NaN samples fault the controller out (zero torque
    after max_missed), the arm falls, and firmware calls reset at the measured posture, then
    step with that very sample or with the next. Reset knows no earlier position: before the
    first two samples after it differenced nothing they could not, the falling elbow (0.45
    rad/s) read as a step of velocity, 900 rad/s^2, and N-SSOTSMC drove it 37 deg away (31 deg
    stepping the next sample), still 30 deg off a second later. Now the error grows only by
    what the approach from the arm's own speed costs, and has settled within 0.5 deg 1 s on."""
    import ctypes

    from smcgen.bindings.runtime import Controller, load
    from smcgen.oracle.reference import Approach
    from smcgen.simulate.loop import simulate

    m = model("ets_marse")
    lib = load(m)
    world, exercise = scenario_world(m)
    td = m.controller.sample_time
    fault, reset = 200, 300

    class Recovering:
        def __init__(self) -> None:
            self.c, self.k = Controller(lib, law="nsotsmc"), 0

        def init(self, q0: np.ndarray) -> int:
            return self.c.init(q0)

        def step(self, q: np.ndarray, ref: tuple) -> tuple[int, np.ndarray]:
            self.k += 1
            if self.k - 1 == reset:
                q0 = np.ascontiguousarray(q, dtype=np.float64)
                assert lib.fn("reset")(ctypes.byref(self.c.state), lib._ptr(q0)) >= 0
                if not same_sample:  # the torque of this sample: none, as while faulted
                    return 0, np.zeros(m.n)
            return self.c.step(q, ref)

    hold = so.case(m, exercise.start, size=0.0, speed=0.0, duration=reset * td + 1.2)
    run = simulate(m, world, hold, Recovering(), "nsotsmc",
                   fault=lambda k, q: np.full_like(q, np.nan) if fault <= k < reset else q)
    assert run.status[reset - 1] == ERR_TIMEOUT  # faulted out: zero torque until the reset
    e = run.q - run.q_d
    k = reset + (0 if same_sample else 1)
    growth = np.abs(e[k:]).max(axis=0) - np.abs(e[k])
    rate = float(m.controller.gains["approach_rate"])
    t = np.arange(1, 2000) * td
    cost = np.array([np.abs(Approach.advance(np.stack([np.zeros(m.n), run.v[k], np.zeros(m.n)]),
                                             rate, float(x))[0]) for x in t]).max(axis=0)
    later = np.degrees(np.abs(e[k + int(1.0 / td):]).max())
    FIGURES.append(f"recovery after a fault, ets_marse nsotsmc ({'same' if same_sample else 'next'}"
                   f" sample): falling at {np.abs(run.v[k]).max():.2f} rad/s, error grew "
                   f"{np.degrees(growth.max()):.2f} deg (the approach from that speed alone "
                   f"{np.degrees(cost.max()):.2f}), 1 s on {later:.2f} deg")
    assert np.abs(run.v[k]).max() > 0.3  # it did fall
    assert np.all(growth <= cost + np.radians(0.5)), (np.degrees(growth), np.degrees(cost))
    assert later < 0.5
