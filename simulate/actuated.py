"""Table 3 under the drives: the paper's comparison in worlds with actuators, element by element.

The rigid world with ideal torque sources reproduces the paper's error ranking but not its
torque saving. This runs the same comparison (every case, the proposed law against SOSMC, the
native loop) in worlds that add the scenario's drives (simulate/actuators.py) one element at a
time, then all of them, then variants beyond the sourced numbers (softer springs, a slower
current loop, longer delays, more ripple) to see whether any element moves the torque ratio
towards the paper's and the errors towards its figures. Each row states the integration's
accuracy in encoder counts, the drives' first resonance and the share of the commanded
torque's power above it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin
from smcgen.derive.robot import RobotModel
from smcgen.laws import paper_pair

from .actuators import ActuatorSpec
from .c_plant import CLoop
from .integration import TOLERANCE_COUNTS, driven_substeps
from .loop import Diverged, PlantDiverged
from .scenario import Scenario
from .world import World, build_world

MAX_SUBSTEPS = 40  # the finest step tried: the criterion's reference, td/80, is twice finer


@dataclass(frozen=True)
class Variant:
    name: str
    elements: tuple[str, ...]  # of the scenario's drives; () with `rigid` is the rigid world
    rigid: bool = False
    stiffness: float = 1.0  # scale of the springs
    bandwidth: float = 1.0  # scale of the current loop's bandwidth
    delay: int | None = None  # samples, instead of the scenario's
    ripple: float = 1.0  # scale of ripple and cogging
    backlash: float | None = None  # rad of lost motion in every drive, instead of the scenario's
    sourced: bool = True  # the scenario's own numbers

    def spec(self, drives: ActuatorSpec) -> ActuatorSpec:
        spec = drives.only(self.elements).scaled(self.stiffness, self.bandwidth, self.delay)
        if spec.elasticity is not None and self.backlash is not None:
            e = spec.elasticity
            spec = replace(spec, elasticity=replace(e, backlash=np.full_like(e.k1,
                                                                             self.backlash)))
        if spec.ripple is not None and self.ripple != 1.0:
            r = spec.ripple
            spec = replace(spec, ripple=replace(r, amplitude=r.amplitude * self.ripple,
                                                cogging=r.cogging * self.ripple))
        return spec


ALL = ("elasticity", "motor_encoder", "current_loop", "ripple", "delay")
VARIANTS = (
    Variant("rigid, ideal drives", (), rigid=True),
    Variant("elasticity", ("elasticity",)),
    Variant("elasticity, springs x2", ("elasticity",), stiffness=2.0, sourced=False),
    Variant("elasticity + motor encoder", ("elasticity", "motor_encoder")),
    Variant("current loop", ("current_loop",)),
    Variant("ripple + cogging", ("ripple",)),
    Variant("delay", ("delay",)),
    Variant("all drives", ALL),
    Variant("all, springs x0.25", ALL, stiffness=0.25, sourced=False),
    Variant("all, current loop x0.2", ALL, bandwidth=0.2, sourced=False),
    Variant("all, delay 3 samples", ALL, delay=3, sourced=False),
    Variant("all, ripple x4", ALL, ripple=4.0, sourced=False),
    Variant("all, backlash 0.1 deg", ALL, backlash=np.radians(0.1), sourced=False),
    Variant("all, backlash 0.5 deg", ALL, backlash=np.radians(0.5), sourced=False),
)
QUICK = ("rigid, ideal drives", "elasticity + motor encoder", "all drives")


@dataclass
class Row:
    variant: Variant
    case: int
    metrics: dict[str, dict[str, Any]]  # law -> Run.metrics() (+ "above_resonance")
    resonance_hz: float | None
    error_counts: float | None  # the integration's per-sample error, encoder counts
    substeps: int  # RK4 steps per sample

    def ratio(self, key: str) -> float:
        proposed, baseline = paper_pair()
        a, b = self.metrics[proposed], self.metrics[baseline]
        if a["lost"] or b["lost"]:
            return float("nan")
        return a[key] / b[key]

    def to_json(self) -> dict[str, Any]:
        return {"variant": self.variant.name, "sourced": self.variant.sourced,
                "case": self.case, "resonance_hz": self.resonance_hz,
                "integration_error_counts": self.error_counts, "substeps": self.substeps,
                "error_ratio": self.ratio("rms_error_deg"),
                "torque_ratio": self.ratio("rms_torque_nm"),
                "runs": {law: m for law, m in self.metrics.items()}}


def first_resonance_hz(world: World, q: np.ndarray) -> float:
    """The lowest two-inertia resonance of the drives at q: each joint's K1 against its rotor
    and the link side's inertia about the joint with the others locked (M's diagonal)."""
    assert world.drives is not None
    m = pin.crba(world.pin_model, world.data, q)
    return float(np.min(world.drives.resonance_hz(np.diag(m).copy())))


def run_variants(model: RobotModel, scenario: Scenario, names: tuple[str, ...] | None = None,
                 duration: float | None = None, loop: CLoop | None = None,
                 progress=None) -> list[Row]:
    """Every variant (or those named) on every case of the scenario, both laws."""
    drives = scenario.actuators
    if drives is None:
        scenario.actuated()  # raises: the scenario describes no drives
    assert drives is not None
    loop = loop or CLoop(model)
    td = model.controller.sample_time
    chosen = [v for v in VARIANTS if names is None or v.name in names]
    # One frequency per case for every row, rigid included: the first resonance of the
    # scenario's own springs (or the softer ones of a variant that has them).
    base = {}
    if drives.elasticity is not None:
        for case in scenario.cases:
            w = build_world(model, replace(scenario.world, actuators=drives),
                            scenario.case(case.number))
            base[case.number] = first_resonance_hz(w, scenario.exercise.start)
    rows = []
    for v in chosen:
        spec = None if v.rigid else v.spec(drives)
        for case in scenario.cases:
            world = build_world(model, replace(scenario.world, actuators=spec),
                                scenario.case(case.number))
            err = None
            if spec is not None and spec.elements:
                # The scenario's step, refined until one sample's error meets the criterion
                # (a backlash's impacts are not smooth: RK4 needs smaller steps across them;
                # a fast current loop or a stiff gear needs them to be stable at all).
                choice = driven_substeps(loop, [world], scenario.exercise, td, MAX_SUBSTEPS,
                                         duration=min(duration or 2.0, 2.0))
                world, err = replace(world, substeps=choice.substeps), choice.error_counts
            metrics: dict[str, dict[str, Any]] = {}
            res = (first_resonance_hz(world, scenario.exercise.start)
                   if world.drives is not None and world.drives.elastic
                   else base.get(case.number))
            for law in paper_pair():
                try:
                    run = loop.run(world, scenario.exercise, law, duration=duration)
                except PlantDiverged as exc:
                    metrics[law] = Diverged(case.number, law, exc.t).metrics()
                    continue
                metrics[law] = run.metrics()
                if res is not None:
                    metrics[law]["above_resonance"] = run.power_above(res)
            rows.append(Row(v, case.number, metrics, res, err, world.substeps))
            if progress:
                progress(f"{v.name}, case {case.number}")
    return rows


def print_rows(rows: list[Row], scenario: Scenario) -> None:
    paper = scenario.reference
    proposed, baseline = paper_pair()
    print("Table 3 under the drives (native loop): RMS over the exercised joints and all "
          "samples; ratios proposed/SOSMC")
    print(f"{'world':>28} {'case':>4} {'err N-S':>8} {'err SO':>8} {'tau N-S':>8} "
          f"{'tau SO':>8} {'err ratio':>9} {'tau ratio':>9} {'|dtau| N-S':>10} "
          f"{'f_res Hz':>8} {'>f_res':>7} {'RK4':>5} {'counts':>8}")
    for r in rows:
        a, b = r.metrics[proposed], r.metrics[baseline]
        res = f"{r.resonance_hz:>8.1f}" if r.resonance_hz else f"{'-':>8}"
        above = (f"{a['above_resonance']:>7.2%}" if "above_resonance" in a else f"{'-':>7}")
        cnt = (f"{'td/' + str(r.substeps):>5} "
               + (f"{r.error_counts:>8.1e}" if r.error_counts is not None else f"{'-':>8}")
               + ("!" if (r.error_counts or 0.0) > TOLERANCE_COUNTS else ""))
        mark = "" if r.variant.sourced else "*"
        lost = " LOST" if a["lost"] or b["lost"] else ""
        print(f"{r.variant.name + mark:>28} {r.case:>4} {a['rms_error_deg']:>8.4f} "
              f"{b['rms_error_deg']:>8.4f} {a['rms_torque_nm']:>8.4f} {b['rms_torque_nm']:>8.4f} "
              f"{r.ratio('rms_error_deg'):>9.3f} {r.ratio('rms_torque_nm'):>9.3f} "
              f"{a['chattering']['mean_abs_dtau_nm']:>10.2e} {res} {above} {cnt}{lost}")
    for case in sorted({r.case for r in rows}):
        if (case, proposed) in paper and (case, baseline) in paper:
            (ea, ta), (eb, tb) = paper[(case, proposed)], paper[(case, baseline)]
            print(f"paper, case {case}: error {ea:.4f} / {eb:.4f} deg (ratio {ea / eb:.3f}), "
                  f"torque {ta:.4f} / {tb:.4f} N m (ratio {ta / tb:.3f})")
    print("* beyond the scenario's sourced numbers (a sweep, not a claim about the robot). "
          f"RK4: the step (the scenario's, halved until the criterion is met) and its largest "
          f"per-sample error in encoder counts against td/80 (criterion <= "
          f"{TOLERANCE_COUNTS:g}; ! where td/{MAX_SUBSTEPS} does not meet it); >f_res: the "
          "proposed law's torque power above the drives' first resonance")
